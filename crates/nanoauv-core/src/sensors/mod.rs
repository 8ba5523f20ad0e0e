//! Sensor simulation models (paper subsection "Sensor Noise Simulations": `eq:imu_model`,
//! `eq:magnetometer_simulation`, `eq:depth_sensor_simulation`, the USBL's RTT, `eq:tdoa_model`,
//! least squares and `eq:usbl_simulation_model`; docs/models.md §4 "Sensors").
//!
//! * [`stochastic`]: per-axis Farrell 2022 error model (white noise, bias instability as a
//!   Gauss-Markov process, rate random walk, turn-on bias, saturation, quantisation);
//! * [`imu`]: STIM300 IMU; [`magnetometer`]: RM3100; [`depth`]: RBRoem pressure sensor;
//! * [`usbl`]: inverted USBL (RTT + TDOA least squares + AHRS rotation) with a linearised
//!   fix-covariance prediction;
//! * [`allan`]: overlapping Allan deviation.
//!
//! Every sensor owns its `ChaCha8Rng`. With `noise = false` a sensor is an ideal transducer: no
//! random error and no quantisation (saturation / maximum range still apply), and it draws no
//! random numbers.

pub mod allan;
pub mod depth;
pub mod imu;
pub mod magnetometer;
pub mod stochastic;
pub mod usbl;

pub use allan::{allan_deviation, allan_deviation_curve, allan_deviation_table};
pub use depth::{DepthParams, DepthSensor};
pub use imu::{specific_force_b, Imu, ImuParams};
pub use magnetometer::{Magnetometer, MagnetometerParams};
pub use stochastic::{StochasticError, StochasticErrorParams, TurnOnBiasDistribution};
pub use usbl::{UsblModel, UsblParams};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_serde_defaults_and_unknown_fields() {
        let imu: ImuParams =
            serde_json::from_str(r#"{"rate_hz": 200, "gyro": {"n": [1e-4, 1e-4, 1e-4]}}"#).unwrap();
        assert_eq!(imu.rate_hz, 200.0);
        assert_eq!(imu.accel, StochasticErrorParams::stim300_accel());
        assert_eq!(imu.gyro.n, [1e-4; 3]);
        let mut expected = StochasticErrorParams::stim300_gyro();
        expected.n = [1e-4; 3];
        assert_eq!(
            imu.gyro, expected,
            "partial nested model fills from the gyro defaults"
        );
        let m: MagnetometerParams = serde_json::from_str(r#"{"error": {"range": 1e-3}}"#).unwrap();
        assert_eq!(m.error.n, StochasticErrorParams::rm3100().n);
        assert_eq!(m.error.range, 1e-3);
        assert!(serde_json::from_str::<ImuParams>(r#"{"gyro": {"bogus": 1}}"#).is_err());
        let text = serde_json::to_string(&ImuParams::default()).unwrap();
        assert_eq!(
            serde_json::from_str::<ImuParams>(&text).unwrap(),
            ImuParams::default()
        );
        assert!(serde_json::from_str::<UsblParams>(r#"{"speed": 1}"#).is_err());
        assert!(serde_json::from_str::<DepthParams>(r#"{"k_p": 1, "bogus": 2}"#).is_err());
        let text = serde_json::to_string(&UsblParams::default()).unwrap();
        let back: UsblParams = serde_json::from_str(&text).unwrap();
        assert_eq!(back, UsblParams::default());
        let m: MagnetometerParams = serde_json::from_str("{}").unwrap();
        assert_eq!(m, MagnetometerParams::default());
    }

    #[test]
    fn validate_names_the_bad_field() {
        let mut p = ImuParams::default();
        p.gyro.n[2] = -1.0;
        let e = format!("{}", p.validate("sensors.imu").unwrap_err());
        assert!(e.contains("sensors.imu.gyro.n[2]"), "{e}");
        let p = DepthParams {
            full_scale: 0.0,
            ..DepthParams::default()
        };
        let e = format!("{}", p.validate("sensors.depth").unwrap_err());
        assert!(e.contains("sensors.depth.full_scale"), "{e}");
        let mut p = UsblParams::default();
        p.ahrs_std[1] = f64::NAN;
        let e = format!("{}", p.validate("sensors.usbl").unwrap_err());
        assert!(e.contains("sensors.usbl.ahrs_std[1]"), "{e}");
        assert!(ImuParams::default().validate("imu").is_ok());
        assert!(MagnetometerParams::default().validate("mag").is_ok());
        assert!(DepthParams::default().validate("depth").is_ok());
        assert!(UsblParams::default().validate("usbl").is_ok());
    }
}
