//! What a run needs that depends only on the configuration ([`Prepared`]): the validated
//! configuration, the nominal vehicle model and the LQR designed on it. Built once, shared by
//! every run of a batch.
//!
//! The LQR is designed on the 9-state model x = [nu (6); Euler angles (3)], u = thrusts (N), of
//! the nominal Fossen model (paper `eq:fossen_model`), linearised at cruise speed about the trim
//! thrust (paper subsection "Control").

use nalgebra::SVector;

use crate::error::{NanoauvError, Result};
use crate::gnc::LqrController;
use crate::math::{euler_rate_matrix, quat_from_euler, Vec3, Vec6};
use crate::sim::config::SimConfig;
use crate::vehicle::{thrust_to_tau, Hydrodynamics, Mismatch, Trim};

/// Everything that depends only on the configuration: built once, shared by many runs.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The validated configuration.
    pub config: SimConfig,
    /// The nominal vehicle model (HMM filter, LQR design).
    pub nominal: Hydrodynamics,
    /// The LQR controller designed on the nominal model at cruise speed.
    pub lqr: LqrController,
}

/// The 9-state model used for LQR design: x = [nu (6); Euler angles (3)], u = thrusts (N).
fn lqr_model(
    h: &Hydrodynamics,
    cfg: &SimConfig,
    x: &SVector<f64, 9>,
    u: &SVector<f64, 3>,
) -> SVector<f64, 9> {
    let nu = Vec6::new(x[0], x[1], x[2], x[3], x[4], x[5]);
    let e = Vec3::new(x[6], x[7], x[8]);
    let q = quat_from_euler(&e);
    let tau = thrust_to_tau(&cfg.vehicle, &[u[0], u[1], u[2]]);
    let nu_dot = h.nu_dot(
        &nu,
        &q,
        &tau,
        &Trim::default(),
        &Vec3::zeros(),
        &Vec3::zeros(),
    );
    let e_dot = euler_rate_matrix(&e).unwrap_or_else(crate::math::Mat3::identity)
        * Vec3::new(nu[3], nu[4], nu[5]);
    let mut out = SVector::<f64, 9>::zeros();
    out.fixed_rows_mut::<6>(0).copy_from(&nu_dot);
    out.fixed_rows_mut::<3>(6).copy_from(&e_dot);
    out
}

impl Prepared {
    /// Validate the configuration and design the controller.
    pub fn new(config: SimConfig) -> Result<Self> {
        config.validate()?;
        let nominal = Hydrodynamics::new(&config.vehicle, &Mismatch::nominal())?;
        let mut x0 = SVector::<f64, 9>::zeros();
        x0[0] = config.planner.cruise_speed;
        // Trim thrust: f is affine in u, so one least-squares step solves f(x0, u0) = 0.
        let f0 = lqr_model(&nominal, &config, &x0, &SVector::zeros());
        let mut b = nalgebra::SMatrix::<f64, 9, 3>::zeros();
        for j in 0..3 {
            let mut du = SVector::<f64, 3>::zeros();
            du[j] = 1.0;
            b.set_column(j, &(lqr_model(&nominal, &config, &x0, &du) - f0));
        }
        let u0 = -(b.transpose() * b).try_inverse().ok_or_else(|| {
            NanoauvError::param("vehicle.thrusters", "thrusters cannot produce surge force")
        })? * b.transpose()
            * f0;
        // The controller may saturate below the vehicle's thruster limits, never above them.
        let mut lqr_params = config.lqr.clone();
        let hw = config.vehicle.thrusters.limits();
        for (m, h) in lqr_params.max_thrust_n.iter_mut().zip(hw) {
            *m = m.min(h);
        }
        let lqr = LqrController::design(
            &lqr_params,
            |x, u| lqr_model(&nominal, &config, x, u),
            &x0,
            &u0,
        )?;
        Ok(Prepared {
            config,
            nominal,
            lqr,
        })
    }
}
