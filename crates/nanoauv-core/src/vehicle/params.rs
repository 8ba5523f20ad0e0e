//! Vehicle parameters: geometry, mass properties, damping time constants, actuators.
//!
//! The nanoAUV is modelled as a prolate spheroid (docs/models.md §2.2 "Mass, inertia and added
//! mass") with semi-axes `a = length / 2`, `b = diameter / 2`. Everything hydrodynamic is
//! *derived* from the geometry the way Fossen (2011, ch. 6.5 / 8.4.2, REMUS 100 example) does it:
//!
//! * rigid-body mass of the displaced water `m = 4/3 pi rho a b^2` (neutrally buoyant hull);
//! * inertia of a homogeneous spheroid about its centre (= CO = CB):
//!   `Ix = 2/5 m b^2`, `Iy = Iz = 1/5 m (a^2 + b^2)`;
//! * Lamb's k-factors (Fossen 2011 eq. 6.97-6.100 / Imlay 1961):
//!   `e = sqrt(1 - (b/a)^2)`, `alpha0 = 2 (1-e^2)/e^3 (1/2 ln((1+e)/(1-e)) - e)`,
//!   `beta0 = 1/e^2 - (1-e^2)/(2 e^3) ln((1+e)/(1-e))`, `k1 = alpha0 / (2 - alpha0)`,
//!   `k2 = beta0 / (2 - beta0)`, `k' = e^4 (beta0 - alpha0) / ((2 - e^2)(2 e^2 - (2 - e^2)(beta0 - alpha0)))`;
//! * diagonal added mass `M_A = diag(m k1, m k2, m k2, 0, k' Iy, k' Iy)` (roll added mass of a body
//!   of revolution is zero);
//! * linear damping `D_ii = (M_RB,ii + M_A,ii) / T_i` with the time constants `T_i` below.
//!
//! # Default numbers and why (our choice; the paper gives none)
//!
//! Derived (L = 0.5 m, D = 0.1 m): m = 2.686 kg, Ix = 0.002686, Iy = Iz = 0.03492 kg m^2,
//! k1 = 0.0591, k2 = 0.8943, k' = 0.6999, M_A = [0.159, 2.402, 2.402, 0, 0.0244, 0.0244].
//! Total diagonal mass M_ii = [2.845, 5.088, 5.088, 0.002686, 0.0594, 0.0594].
//!
//! Damping time constants `T = [4.0, 0.5, 0.5, 0.1, 0.1, 0.1]` s give
//! `D = [0.711, 10.18, 10.18, 0.0269, 0.594, 0.594]` (N s/m, N m s/rad):
//! * surge: cruise at 0.5 m/s needs `D_u u = 0.356 N` (0.178 N per horizontal thruster, 18 % of 1 N);
//!   steady speed with both thrusters saturated is `2 / 0.711 = 2.8 m/s` (the linear damping
//!   model is not meant for that regime, see below);
//! * sway/heave `T = 0.5 s` and yaw/pitch `T = 0.1 s`: with diagonal linear damping only, the Munk
//!   moment of the added mass (`(m k2 - m k1) u v`, from `C_A`) is destabilising; fins, which a
//!   diagonal damping matrix cannot represent, are emulated by strong rotational damping. The
//!   linearised sway-yaw subsystem at surge speed U is stable iff
//!   `D_v D_r > (m + m k1)(m k2 - m k1) U^2`, i.e. up to U = 0.97 m/s with these numbers
//!   (pitch has additionally the restoring moment). The steady turn moment is
//!   `N = r (D_r - (m + m k1)(m k2 - m k1) U^2 / D_v) = 0.0436 N m` at U = 0.5 m/s, r = 0.1 rad/s
//!   (5 m radius);
//! * roll `T = 0.1 s`: roll is passive (no roll actuator); with `z_g = 0.01 m` the restoring
//!   stiffness `W z_g = 0.264 N m/rad` gives omega_n = 9.9 rad/s and a damping ratio of 0.5.
//!
//! Actuators: horizontal thrusters at `y = -+0.07 m` (port/starboard), `x = -0.25 m`, +-1 N each;
//! the 5 m / 0.5 m/s turn needs a thrust difference of `0.0436 / 0.07 = 0.62 N`, i.e. port 0.49 N,
//! starboard -0.13 N: at most 49 % of one thruster and 36 % of the yaw-moment authority
//! `2 * 1 N * 0.07 m`. Vertical thruster at `x = -0.2 m`, +-0.6 N (pitch moment authority 0.12 N m).
//! Thruster lag 0.1 s.
//!
//! Depth changes: holding a pitch theta needs a pitch moment `W (z_g sin theta + x_g cos theta) = 0`,
//! i.e. a CG shift `x_g = -z_g tan theta`. The movable mass (0.2 kg, +-0.05 m, 0.01 m/s) shifts the
//! CG by `x_g = m_mm x_mm / m` up to +-3.7 mm, i.e. pitch trims up to +-20.4 deg; 12 deg needs
//! x_mm = -+0.028 m (57 % travel). Alternatively the vertical thruster holds 12 deg with
//! `0.0548 / 0.2 = 0.27 N` (46 % of its range). Buoyancy engine +-0.2 N (about 20 ml), 0.02 N/s.
//! All checked in the tests of this module.

use crate::error::{check_nonnegative, check_positive, check_range, NanoauvError, Result};
use serde::{Deserialize, Serialize};

/// The three thrusters: two horizontal stern thrusters (port at `y = -y_h`, starboard at
/// `y = +y_h`, both at `x = x_h`, thrust along +x_b) and one vertical thruster at `x = x_v`
/// on the centre line (thrust along +z_b, i.e. + = downward force).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ThrusterParams {
    /// Saturation of each horizontal thruster, N (symmetric, reversible thrusters).
    #[schemars(extend("x-unit" = "N"), transform = crate::error::schema_positive)]
    pub max_thrust_n: f64,
    /// Saturation of the vertical thruster, N (symmetric).
    #[schemars(extend("x-unit" = "N"), transform = crate::error::schema_positive)]
    pub max_vertical_thrust_n: f64,
    /// First-order lag time constant of all thrusters, s (0 = instantaneous).
    #[schemars(extend("x-unit" = "s"), transform = crate::error::schema_nonnegative)]
    pub time_constant_s: f64,
    /// Lateral offset of the horizontal pair, m (port at -y_h, starboard at +y_h).
    #[schemars(extend("x-unit" = "m"), range(min = 0.0, max = 10.0))]
    pub y_h_m: f64,
    /// Longitudinal position of the horizontal pair, m (no effect on tau: forces are along x).
    #[schemars(extend("x-unit" = "m"), range(min = -10.0, max = 10.0))]
    pub x_h_m: f64,
    /// Longitudinal position of the vertical thruster, m (negative = stern).
    #[schemars(extend("x-unit" = "m"), range(min = -10.0, max = 10.0))]
    pub x_v_m: f64,
}

impl Default for ThrusterParams {
    fn default() -> Self {
        Self {
            max_thrust_n: 1.0,
            max_vertical_thrust_n: 0.6,
            time_constant_s: 0.1,
            y_h_m: 0.07,
            x_h_m: -0.25,
            x_v_m: -0.2,
        }
    }
}

impl ThrusterParams {
    /// Validate; errors name `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_positive(&format!("{prefix}.max_thrust_n"), self.max_thrust_n)?;
        check_positive(
            &format!("{prefix}.max_vertical_thrust_n"),
            self.max_vertical_thrust_n,
        )?;
        check_nonnegative(&format!("{prefix}.time_constant_s"), self.time_constant_s)?;
        check_range(&format!("{prefix}.y_h_m"), self.y_h_m, 0.0, 10.0)?;
        check_range(&format!("{prefix}.x_h_m"), self.x_h_m, -10.0, 10.0)?;
        check_range(&format!("{prefix}.x_v_m"), self.x_v_m, -10.0, 10.0)?;
        Ok(())
    }

    /// Saturation limits `[port, starboard, vertical]`, N.
    pub fn limits(&self) -> [f64; 3] {
        [
            self.max_thrust_n,
            self.max_thrust_n,
            self.max_vertical_thrust_n,
        ]
    }
}

/// Buoyancy engine: net buoyancy change `delta B` (+ = more buoyant), rate limited and saturated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct BuoyancyEngineParams {
    /// Saturation `|delta B| <= max_delta_n`, N.
    #[schemars(extend("x-unit" = "N"), transform = crate::error::schema_nonnegative)]
    pub max_delta_n: f64,
    /// Rate limit, N/s.
    #[schemars(extend("x-unit" = "N/s"), transform = crate::error::schema_positive)]
    pub rate_n_per_s: f64,
}

impl Default for BuoyancyEngineParams {
    fn default() -> Self {
        Self {
            max_delta_n: 0.2,
            rate_n_per_s: 0.02,
        }
    }
}

impl BuoyancyEngineParams {
    /// Validate; errors name `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_nonnegative(&format!("{prefix}.max_delta_n"), self.max_delta_n)?;
        check_positive(&format!("{prefix}.rate_n_per_s"), self.rate_n_per_s)?;
        Ok(())
    }
}

/// Movable (trim) mass along the body x axis. It is part of the vehicle mass `m`; at `x = 0` the
/// CG is at `(0, 0, z_g)`, at `x` the CG moves by `mass_kg * x / m` along x.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct MovableMassParams {
    /// Mass of the movable part, kg (must be below the vehicle mass).
    #[schemars(extend("x-unit" = "kg", "x-constraint" = "below the vehicle mass 4/3 pi rho (length/2) (diameter/2)^2"), transform = crate::error::schema_nonnegative)]
    pub mass_kg: f64,
    /// Saturation `|x| <= max_x_m`, m.
    #[schemars(extend("x-unit" = "m"), transform = crate::error::schema_nonnegative)]
    pub max_x_m: f64,
    /// Rate limit, m/s.
    #[schemars(extend("x-unit" = "m/s"), transform = crate::error::schema_positive)]
    pub rate_m_per_s: f64,
}

impl Default for MovableMassParams {
    fn default() -> Self {
        Self {
            mass_kg: 0.2,
            max_x_m: 0.05,
            rate_m_per_s: 0.01,
        }
    }
}

impl MovableMassParams {
    /// Validate; errors name `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_nonnegative(&format!("{prefix}.mass_kg"), self.mass_kg)?;
        check_nonnegative(&format!("{prefix}.max_x_m"), self.max_x_m)?;
        check_positive(&format!("{prefix}.rate_m_per_s"), self.rate_m_per_s)?;
        Ok(())
    }
}

/// Parameters of the nanoAUV truth model (and of the HMM filter model). See the module docs for
/// the derivation and the reasoning behind each default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleParams {
    /// Hull length L, m (spheroid major axis 2a).
    #[schemars(extend("x-unit" = "m"), range(min = 1e-3, max = 100.0))]
    pub length: f64,
    /// Hull diameter D, m (spheroid minor axis 2b), must be below `length`.
    #[schemars(extend("x-unit" = "m", "x-constraint" = "below `vehicle.length`"), transform = crate::error::schema_positive)]
    pub diameter: f64,
    /// Water density, kg/m^3.
    #[schemars(extend("x-unit" = "kg/m^3"), range(min = 1.0, max = 2000.0))]
    pub rho: f64,
    /// Gravity, m/s^2.
    #[schemars(extend("x-unit" = "m/s^2"), range(min = 0.1, max = 100.0))]
    pub g: f64,
    /// CG below the CB (= CO), m (gives roll/pitch restoring).
    #[schemars(extend("x-unit" = "m", "x-constraint" = "at most `vehicle.diameter` / 2"), transform = crate::error::schema_nonnegative)]
    pub z_g: f64,
    /// Damping time constants T_i [u, v, w, p, q, r], s: `D_ii = M_ii / T_i`.
    #[schemars(extend("x-unit" = "s"), inner(range(min = 1e-3, max = 1e4)))]
    pub damping_time_constants: [f64; 6],
    /// Include the Froude-Krylov force `rho V a_c` of an accelerating current (pressure gradient
    /// of the accelerating water on the displaced volume). The paper's `eq:fossen_model` omits
    /// it (default false, the paper profile); with it (the extended profile) a neutrally
    /// buoyant vehicle follows a uniformly accelerating current exactly.
    pub froude_krylov: bool,
    /// Thrusters.
    pub thrusters: ThrusterParams,
    /// Buoyancy engine.
    pub buoyancy: BuoyancyEngineParams,
    /// Movable mass.
    pub movable_mass: MovableMassParams,
    /// Truth-model mismatch range: factors uniform in `[1 - r, 1 + r]` (0 = off).
    #[schemars(extend("x-unit" = "1"), range(min = 0.0, max = 0.9))]
    pub mismatch_range: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            length: 0.5,
            diameter: 0.1,
            rho: 1026.0,
            g: 9.81,
            z_g: 0.01,
            damping_time_constants: [4.0, 0.5, 0.5, 0.1, 0.1, 0.1],
            froude_krylov: false,
            thrusters: ThrusterParams::default(),
            buoyancy: BuoyancyEngineParams::default(),
            movable_mass: MovableMassParams::default(),
            mismatch_range: 0.2,
        }
    }
}

/// Lamb's k-factors of a prolate spheroid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LambFactors {
    /// Eccentricity e.
    pub e: f64,
    /// Surge k1.
    pub k1: f64,
    /// Sway/heave k2.
    pub k2: f64,
    /// Pitch/yaw k'.
    pub k_prime: f64,
}

impl VehicleParams {
    /// Validate; errors name `{prefix}.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_range(&format!("{prefix}.length"), self.length, 1e-3, 100.0)?;
        check_positive(&format!("{prefix}.diameter"), self.diameter)?;
        if self.diameter >= self.length {
            return Err(NanoauvError::param(
                format!("{prefix}.diameter"),
                format!(
                    "must be below length (prolate spheroid), got {}",
                    self.diameter
                ),
            ));
        }
        check_range(&format!("{prefix}.rho"), self.rho, 1.0, 2000.0)?;
        check_range(&format!("{prefix}.g"), self.g, 0.1, 100.0)?;
        check_range(&format!("{prefix}.z_g"), self.z_g, 0.0, 0.5 * self.diameter)?;
        for (i, t) in self.damping_time_constants.iter().enumerate() {
            check_range(
                &format!("{prefix}.damping_time_constants[{i}]"),
                *t,
                1e-3,
                1e4,
            )?;
        }
        self.thrusters.validate(&format!("{prefix}.thrusters"))?;
        self.buoyancy.validate(&format!("{prefix}.buoyancy"))?;
        self.movable_mass
            .validate(&format!("{prefix}.movable_mass"))?;
        if self.movable_mass.mass_kg >= self.mass() {
            return Err(NanoauvError::param(
                format!("{prefix}.movable_mass.mass_kg"),
                format!("must be below the vehicle mass {}", self.mass()),
            ));
        }
        check_range(
            &format!("{prefix}.mismatch_range"),
            self.mismatch_range,
            0.0,
            0.9,
        )?;
        Ok(())
    }

    /// Semi-axes (a, b) of the spheroid, m.
    pub fn semi_axes(&self) -> (f64, f64) {
        (0.5 * self.length, 0.5 * self.diameter)
    }

    /// Mass of the displaced water = vehicle mass (neutral hull), `4/3 pi rho a b^2`, kg.
    pub fn mass(&self) -> f64 {
        let (a, b) = self.semi_axes();
        4.0 / 3.0 * std::f64::consts::PI * self.rho * a * b * b
    }

    /// Principal moments of inertia about the CO (homogeneous spheroid) `[Ix, Iy, Iz]`, kg m^2.
    pub fn inertia(&self) -> [f64; 3] {
        let (a, b) = self.semi_axes();
        let m = self.mass();
        let iy = 0.2 * m * (a * a + b * b);
        [0.4 * m * b * b, iy, iy]
    }

    /// Lamb's k-factors from alpha0, beta0 (Fossen 2011 ch. 6.5, Imlay 1961).
    pub fn lamb_factors(&self) -> LambFactors {
        let (a, b) = self.semi_axes();
        let e = (1.0 - (b / a) * (b / a)).sqrt();
        let e2 = e * e;
        let e3 = e2 * e;
        let ln = ((1.0 + e) / (1.0 - e)).ln();
        let alpha0 = 2.0 * (1.0 - e2) / e3 * (0.5 * ln - e);
        let beta0 = 1.0 / e2 - (1.0 - e2) / (2.0 * e3) * ln;
        let k1 = alpha0 / (2.0 - alpha0);
        let k2 = beta0 / (2.0 - beta0);
        let d = beta0 - alpha0;
        let k_prime = e2 * e2 * d / ((2.0 - e2) * (2.0 * e2 - (2.0 - e2) * d));
        LambFactors { e, k1, k2, k_prime }
    }

    /// Nominal diagonal added mass `[m k1, m k2, m k2, 0, k' Iy, k' Iy]` (= -X_udot, -Y_vdot, ...).
    pub fn added_mass(&self) -> [f64; 6] {
        let m = self.mass();
        let LambFactors {
            k1, k2, k_prime, ..
        } = self.lamb_factors();
        let i = self.inertia();
        [m * k1, m * k2, m * k2, 0.0, k_prime * i[1], k_prime * i[2]]
    }

    /// Nominal linear damping `D_ii = (M_RB,ii + M_A,ii) / T_i`.
    pub fn damping(&self) -> [f64; 6] {
        let m = self.mass();
        let i = self.inertia();
        let ma = self.added_mass();
        let mrb = [m, m, m, i[0], i[1], i[2]];
        let mut d = [0.0; 6];
        for k in 0..6 {
            d[k] = (mrb[k] + ma[k]) / self.damping_time_constants[k];
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Equal when rounded to three significant digits.
    fn close3(x: f64, want: f64) -> bool {
        format!("{x:.2e}") == format!("{want:.2e}")
    }

    #[test]
    fn mass_inertia_added_mass_match_models_md() {
        let p = VehicleParams::default();
        p.validate("vehicle").unwrap();
        assert!(close3(p.mass(), 2.686), "m {}", p.mass());
        let i = p.inertia();
        assert!(close3(i[0], 0.00269), "Ix {}", i[0]);
        assert!(close3(i[1], 0.0349), "Iy {}", i[1]);
        let l = p.lamb_factors();
        assert!(close3(l.e, 0.9798), "e {}", l.e);
        assert!(close3(l.k1, 0.0591), "k1 {}", l.k1);
        assert!(close3(l.k2, 0.8943), "k2 {}", l.k2);
        assert!(close3(l.k_prime, 0.6999), "k' {}", l.k_prime);
        let ma = p.added_mass();
        let want = [0.159, 2.402, 2.402, 0.0, 0.0244, 0.0244];
        for k in 0..6 {
            if want[k] == 0.0 {
                assert!(ma[k].abs() < 1e-12);
            } else {
                assert!(
                    close3(ma[k], want[k]),
                    "M_A[{k}] = {} vs {}",
                    ma[k],
                    want[k]
                );
            }
        }
    }

    #[test]
    fn validation_names_fields() {
        let mut p = VehicleParams::default();
        p.damping_time_constants[3] = -1.0;
        let e = p.validate("veh").unwrap_err();
        assert!(
            e.to_string().contains("veh.damping_time_constants[3]"),
            "{e}"
        );
        let mut p = VehicleParams::default();
        p.thrusters.max_thrust_n = 0.0;
        assert!(p
            .validate("veh")
            .unwrap_err()
            .to_string()
            .contains("veh.thrusters.max_thrust_n"));
        let p = VehicleParams {
            diameter: 0.6,
            ..VehicleParams::default()
        };
        assert!(p
            .validate("veh")
            .unwrap_err()
            .to_string()
            .contains("veh.diameter"));
        let mut p = VehicleParams::default();
        p.movable_mass.mass_kg = 5.0;
        assert!(p.validate("veh").is_err());
    }

    #[test]
    fn serde_round_trip_and_unknown_fields() {
        let p = VehicleParams::default();
        let s = serde_json::to_string(&p).unwrap();
        let back: VehicleParams = serde_json::from_str(&s).unwrap();
        assert_eq!(p, back);
        let partial: VehicleParams = serde_json::from_str(r#"{"z_g": 0.02}"#).unwrap();
        assert_eq!(partial.z_g, 0.02);
        assert_eq!(partial.length, 0.5);
        assert!(serde_json::from_str::<VehicleParams>(r#"{"zg": 0.02}"#).is_err());
    }
}
