//! Strapdown IMU (Sensonor STIM300) simulation (paper `eq:imu_model`, Farrell 2022 error model;
//! docs/models.md §4.2 "IMU: Sensonor STIM300, 100 Hz").
//!
//! `f_meas = f_b + b_on,a + z_N,a + z_B,a + z_K,a`, `w_meas = w_b + b_on,g + z_N,g + z_B,g + z_K,g`,
//! followed by saturation and quantisation ([`crate::sensors::StochasticError`]).
//!
//! The true specific force is supplied by the caller. The physically correct form is
//! `f_b = nu1_dot + nu2 x nu1 - C_n^b g_n` (acceleration of the body origin relative to the
//! (flat, non-rotating) NED frame, expressed in body axes, minus gravity; Fossen 2011 eq. 14.10 /
//! Farrell 2008). The paper's `eq:imu_model` omits the transport term `nu2 x nu1`; see
//! [`specific_force_b`].

use super::stochastic::{StochasticError, StochasticErrorParams, TurnOnBiasDistribution};
use crate::error::{check_positive, Result};
use crate::math::{c_b_n, Quat, Vec3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// IMU parameters: sample rate and the accelerometer and gyroscope error models (STIM300
/// defaults, identified by the paper's first author; docs/models.md §4.2 "IMU: Sensonor STIM300,
/// 100 Hz").
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ImuParams {
    /// Output rate (Hz), default 100.
    #[schemars(extend("x-unit" = "Hz", "x-constraint" = "1 / `sim.dt` must be a whole multiple of it"), transform = crate::error::schema_positive)]
    pub rate_hz: f64,
    /// Accelerometer error model (m/s^2). A partial object overrides the STIM300 values.
    #[serde(deserialize_with = "super::stochastic::de_stim300_accel")]
    #[schemars(extend("x-units" = {"u": "m/s^2", "resolution": "m/s^2"}))]
    pub accel: StochasticErrorParams,
    /// Gyroscope error model (rad/s). Its `resolution` is the datasheet's angle increment per
    /// sample (rad); the rate quantum used is `resolution * rate_hz`.
    #[serde(deserialize_with = "super::stochastic::de_stim300_gyro")]
    #[schemars(extend("x-units" = {"u": "rad/s", "resolution": "rad"}))]
    pub gyro: StochasticErrorParams,
    /// How both instruments' turn-on bias is drawn (`"uniform"` in +-`turn_on_bias`, the first
    /// author's STIM300 simulator and the paper profile; `"gaussian"` with 1 sigma =
    /// `turn_on_bias`, our former reading).
    pub turn_on_bias_distribution: TurnOnBiasDistribution,
}

impl Default for ImuParams {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            accel: StochasticErrorParams::stim300_accel(),
            gyro: StochasticErrorParams::stim300_gyro(),
            turn_on_bias_distribution: TurnOnBiasDistribution::Uniform,
        }
    }
}

impl ImuParams {
    /// Check every field; errors name the field as `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_positive(&format!("{prefix}.rate_hz"), self.rate_hz)?;
        self.accel.validate(&format!("{prefix}.accel"))?;
        self.gyro.validate(&format!("{prefix}.gyro"))?;
        Ok(())
    }
}

/// True specific force in body axes, `f_b = nu1_dot + nu2 x nu1 - C_n^b g_n`, with
/// `g_n = [0, 0, g]` (NED, flat non-rotating Earth). `nu1 = [u, v, w]`, `nu2 = [p, q, r]`,
/// `nu1_dot` the body-frame derivative of `nu1` (Fossen's nu_dot, first three components).
/// This is the physically correct form; the paper's `eq:imu_model` omits `nu2 x nu1`.
#[inline]
pub fn specific_force_b(nu1_dot: &Vec3, nu2: &Vec3, nu1: &Vec3, q: &Quat, g: f64) -> Vec3 {
    let g_b = c_b_n(q).transpose() * Vec3::new(0.0, 0.0, g);
    nu1_dot + nu2.cross(nu1) - g_b
}

/// Simulated STIM300 IMU. Owns one random number generator per instrument (derived from the one
/// passed in, so the whole IMU is reproducible from that seed).
#[derive(Debug, Clone)]
pub struct Imu {
    params: ImuParams,
    accel: StochasticError,
    gyro: StochasticError,
}

impl Imu {
    /// Build the IMU. With `noise = false` the IMU is ideal (outputs equal the truth up to
    /// saturation) and draws no random numbers. Parameters are expected to be validated
    /// ([`ImuParams::validate`]).
    pub fn new(p: &ImuParams, mut rng: ChaCha8Rng, noise: bool) -> Self {
        let accel_rng = ChaCha8Rng::from_rng(&mut rng);
        let gyro_rng = ChaCha8Rng::from_rng(&mut rng);
        let mut gyro_p = p.gyro.clone();
        gyro_p.resolution = p.gyro.resolution * p.rate_hz;
        Self {
            params: p.clone(),
            accel: StochasticError::new(&p.accel, p.turn_on_bias_distribution, accel_rng, noise),
            gyro: StochasticError::new(&gyro_p, p.turn_on_bias_distribution, gyro_rng, noise),
        }
    }

    /// The parameters this IMU was built with.
    pub fn params(&self) -> &ImuParams {
        &self.params
    }

    /// One IMU sample over the interval `dt` (s) (normally `1 / rate_hz`): returns
    /// `(f_meas, w_meas)` from the true specific force `f_true_b` (m/s^2) and body rate
    /// `w_true_b` (rad/s) (saturated and quantised).
    pub fn measure(&mut self, f_true_b: &Vec3, w_true_b: &Vec3, dt: f64) -> (Vec3, Vec3) {
        (
            self.accel.apply(f_true_b, dt),
            self.gyro.apply(w_true_b, dt),
        )
    }

    /// Current accelerometer bias `b_on + z_B + z_K` (m/s^2) (for evaluating bias estimates).
    pub fn accel_bias(&self) -> Vec3 {
        self.accel.bias()
    }

    /// Current gyroscope bias `b_on + z_B + z_K` (rad/s).
    pub fn gyro_bias(&self) -> Vec3 {
        self.gyro.bias()
    }

    /// The accelerometer error model.
    pub fn accel_error(&self) -> &StochasticError {
        &self.accel
    }

    /// The gyroscope error model.
    pub fn gyro_error(&self) -> &StochasticError {
        &self.gyro
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::quat_from_euler;
    use crate::sensors::allan_deviation;

    /// One simulated hour, static and level, at 100 Hz: the overlapping Allan deviation at
    /// tau = 1 s is within 10 % of N for every axis of both instruments.
    #[test]
    fn allan_deviation_at_one_second_matches_n() {
        let p = ImuParams::default();
        let mut imu = Imu::new(&p, ChaCha8Rng::seed_from_u64(2023), true);
        let dt = 1.0 / p.rate_hz;
        let steps = 3600 * 100;
        let q = Quat::identity();
        let f = specific_force_b(&Vec3::zeros(), &Vec3::zeros(), &Vec3::zeros(), &q, 9.81);
        assert_eq!(f, Vec3::new(0.0, 0.0, -9.81));
        let mut a: [Vec<f64>; 3] = Default::default();
        let mut g: [Vec<f64>; 3] = Default::default();
        for _ in 0..steps {
            let (fm, wm) = imu.measure(&f, &Vec3::zeros(), dt);
            for i in 0..3 {
                a[i].push(fm[i]);
                g[i].push(wm[i]);
            }
        }
        for i in 0..3 {
            let ra = allan_deviation(&a[i], dt, 1.0).unwrap() / p.accel.n[i];
            let rg = allan_deviation(&g[i], dt, 1.0).unwrap() / p.gyro.n[i];
            println!("axis {i}: accel ADEV(1s)/N = {ra:.4}, gyro ADEV(1s)/N = {rg:.4}");
            assert!((ra - 1.0).abs() < 0.1, "accel axis {i}: {ra}");
            assert!((rg - 1.0).abs() < 0.1, "gyro axis {i}: {rg}");
        }
    }

    #[test]
    fn noise_off_gives_zero_error_and_saturates() {
        let p = ImuParams::default();
        let mut imu = Imu::new(&p, ChaCha8Rng::seed_from_u64(1), false);
        let f = Vec3::new(0.3, -0.1, -9.7);
        let w = Vec3::new(0.01, -0.02, 0.5);
        for _ in 0..1000 {
            let (fm, wm) = imu.measure(&f, &w, 0.01);
            assert_eq!(fm, f);
            assert_eq!(wm, w);
        }
        assert_eq!(imu.accel_bias(), Vec3::zeros());
        let (fm, wm) = imu.measure(
            &Vec3::new(100.0, 0.0, 0.0),
            &Vec3::new(0.0, -10.0, 0.0),
            0.01,
        );
        assert_eq!(fm.x, 49.03);
        assert_eq!(wm.y, -6.981);
    }

    #[test]
    fn gyro_output_is_quantised_to_angle_increment_rate() {
        let p = ImuParams::default();
        let mut imu = Imu::new(&p, ChaCha8Rng::seed_from_u64(5), true);
        let quantum = p.gyro.resolution * p.rate_hz;
        for _ in 0..100 {
            let (_, wm) = imu.measure(&Vec3::zeros(), &Vec3::new(0.1, 0.2, 0.3), 0.01);
            for i in 0..3 {
                let k = wm[i] / quantum;
                assert!((k - k.round()).abs() < 1e-6, "{k}");
            }
        }
    }

    #[test]
    fn deterministic_for_a_seed() {
        let p = ImuParams::default();
        let mut a = Imu::new(&p, ChaCha8Rng::seed_from_u64(9), true);
        let mut b = Imu::new(&p, ChaCha8Rng::seed_from_u64(9), true);
        let mut c = Imu::new(&p, ChaCha8Rng::seed_from_u64(10), true);
        let mut differs = false;
        for _ in 0..100 {
            let f = Vec3::new(0.0, 0.0, -9.81);
            let ma = a.measure(&f, &Vec3::zeros(), 0.01);
            assert_eq!(ma, b.measure(&f, &Vec3::zeros(), 0.01));
            differs |= ma != c.measure(&f, &Vec3::zeros(), 0.01);
        }
        assert!(differs);
    }

    #[test]
    fn specific_force_includes_transport_term() {
        let q = quat_from_euler(&Vec3::new(0.0, 0.0, 1.0)); // yaw only: gravity stays on z
        let f = specific_force_b(
            &Vec3::zeros(),
            &Vec3::new(0.0, 0.0, 0.2),
            &Vec3::new(1.0, 0.0, 0.0),
            &q,
            9.81,
        );
        // Turning at r = 0.2 rad/s with u = 1 m/s: centripetal 0.2 m/s^2 to starboard (+y).
        assert!((f - Vec3::new(0.0, 0.2, -9.81)).norm() < 1e-12, "{f}");
    }
}
