//! The navigator dispatch: which navigation solution runs ([`Navigation`]), its construction at
//! the truth, and the order of its measurement and time updates within a step.
//!
//! * Truth: the estimate is the truth.
//! * SINS UKF (paper `eq:strapdown`): magnetometer at its rate, then the shared pressure and
//!   USBL updates; the time update is driven by the IMU sample.
//! * HMM UKF (paper `eq:fossen`) with Mahony AHRS: the AHRS Euler angles at the IMU rate, then
//!   the shared pressure and USBL updates; the time update is driven by the generalised force the
//!   actuators apply, and the AHRS integrates the gyro over the same interval.
//! * MAINS UKF (the SINS filter aided by the hydrodynamic model): the model-aiding update when
//!   due (1 Hz nominal), the magnetometer at its rate, then the shared pressure and USBL
//!   updates; the time update is driven by the IMU sample and the generalised force the
//!   actuators apply (the model velocity).

use crate::error::Result;
use crate::math::{Vec3, Vec6};
use crate::nav::consistency::{NIS_AHRS, NIS_DEPTH, NIS_MAG, NIS_MODEL, NIS_USBL};
use crate::nav::params::{apply_tuning_hmm, apply_tuning_mains, apply_tuning_sins};
use crate::nav::{
    Divergence, HmmUkf, MahonyAhrs, MainsUkf, NavEstimate, NavTruth, Nees, SinsUkf, StepNis,
};
use crate::sensors::UsblModel;
use crate::sim::config::SimConfig;
use crate::sim::metrics::BlockErrorsSq;
use crate::sim::options::Navigation;
use crate::sim::prepared::Prepared;
use crate::vehicle::{RigidBodyState, Trim};

/// The running navigation solution of one run.
pub(crate) enum Navigator {
    Truth,
    Sins(Box<SinsUkf>),
    Hmm(Box<HmmUkf>, Box<MahonyAhrs>),
    Mains(Box<MainsUkf>),
}

/// The estimate of truth navigation.
#[inline]
pub(crate) fn truth_estimate(s: &RigidBodyState) -> NavEstimate {
    NavEstimate {
        pos_n: s.pos_n,
        q: s.q,
        nu: s.nu,
    }
}

/// The depth and USBL updates that every filter shares (the paper's unlabelled depth measurement
/// model, Sec. Navigation Filter, and `eq:usbl_simulation`).
trait PositionAided {
    fn nis(&self) -> f64;
    fn depth(&mut self, p_pa: f64) -> std::result::Result<(), Divergence>;
    fn usbl(&mut self, fix_n: &Vec3, accuracy_m: f64) -> std::result::Result<(), Divergence>;
}

impl PositionAided for SinsUkf {
    fn nis(&self) -> f64 {
        self.last_nis()
    }
    fn depth(&mut self, p_pa: f64) -> std::result::Result<(), Divergence> {
        self.update_depth(p_pa).map(|_| ())
    }
    fn usbl(&mut self, fix_n: &Vec3, accuracy_m: f64) -> std::result::Result<(), Divergence> {
        self.update_usbl(fix_n, accuracy_m).map(|_| ())
    }
}

impl PositionAided for MainsUkf {
    fn nis(&self) -> f64 {
        self.last_nis()
    }
    fn depth(&mut self, p_pa: f64) -> std::result::Result<(), Divergence> {
        self.update_depth(p_pa).map(|_| ())
    }
    fn usbl(&mut self, fix_n: &Vec3, accuracy_m: f64) -> std::result::Result<(), Divergence> {
        self.update_usbl(fix_n, accuracy_m).map(|_| ())
    }
}

impl PositionAided for HmmUkf {
    fn nis(&self) -> f64 {
        self.last_nis()
    }
    fn depth(&mut self, p_pa: f64) -> std::result::Result<(), Divergence> {
        self.update_depth(p_pa).map(|_| ())
    }
    fn usbl(&mut self, fix_n: &Vec3, accuracy_m: f64) -> std::result::Result<(), Divergence> {
        self.update_usbl(fix_n, accuracy_m).map(|_| ())
    }
}

/// Apply the pressure and USBL updates due at this step after the filter-specific update
/// result `prior`, recording each update's NIS in `nis`; the first divergence stops the chain. The USBL R is weighted by the fix
/// accuracy the USBL model predicts at the fix's range (home transponder at the origin).
#[inline]
fn position_updates<F: PositionAided>(
    f: &mut F,
    prior: std::result::Result<(), Divergence>,
    pressure: Option<f64>,
    fix: Option<Vec3>,
    usbl: &UsblModel,
    nis: &mut StepNis,
) -> std::result::Result<(), Divergence> {
    prior?;
    if let Some(p) = pressure {
        f.depth(p)?;
        nis[NIS_DEPTH] = f.nis();
    }
    if let Some(z) = fix {
        f.usbl(&z, usbl.predicted_fix_std(z.norm()))?;
        nis[NIS_USBL] = f.nis();
    }
    Ok(())
}

/// The measurements of one step that the navigator may use.
pub(crate) struct StepMeasurements<'a> {
    /// An IMU sample was taken at this step.
    pub imu_now: bool,
    /// A magnetometer sample was taken at this step.
    pub mag_now: bool,
    /// The latest magnetometer sample, T.
    pub mag: &'a Vec3,
    /// The pressure sample of this step, Pa.
    pub pressure: Option<f64>,
    /// The USBL fix that arrived at this step, NED m.
    pub fix: Option<Vec3>,
    /// The USBL model (predicted fix accuracy).
    pub usbl: &'a UsblModel,
}

impl Navigator {
    /// The navigator of `navigation`, initialised at the truth `init` (biases and current at
    /// zero, paper section "Results"), with the tuning vector `params` applied. `dt_imu` is the
    /// IMU sample period (the filters' time step).
    pub(crate) fn new(
        navigation: Navigation,
        prep: &Prepared,
        params: &[f64; 5],
        init: &NavEstimate,
        field_n: Vec3,
        dt_imu: f64,
    ) -> Result<Self> {
        let cfg: &SimConfig = &prep.config;
        Ok(match navigation {
            Navigation::Truth => Navigator::Truth,
            Navigation::Sins => {
                let p = apply_tuning_sins(&cfg.sins, params)?;
                Navigator::Sins(Box::new(SinsUkf::new(
                    &p,
                    init,
                    field_n,
                    cfg.depth.k_p,
                    cfg.depth.p0,
                    dt_imu,
                )?))
            }
            Navigation::Hmm => {
                let p = apply_tuning_hmm(&cfg.hmm, params)?;
                let ahrs = MahonyAhrs::new(&p.mahony, init.q, field_n)?;
                let f = HmmUkf::new(
                    &p,
                    prep.nominal.clone(),
                    init,
                    cfg.depth.k_p,
                    cfg.depth.p0,
                    dt_imu,
                )?;
                Navigator::Hmm(Box::new(f), Box::new(ahrs))
            }
            Navigation::Mains => {
                let p = apply_tuning_mains(&cfg.mains, params)?;
                Navigator::Mains(Box::new(MainsUkf::new(
                    &cfg.sins,
                    &p,
                    prep.nominal.clone(),
                    init,
                    field_n,
                    cfg.depth.k_p,
                    cfg.depth.p0,
                    dt_imu,
                )?))
            }
        })
    }

    /// True for truth navigation (no estimate error, nothing to diverge).
    #[inline]
    pub(crate) fn is_truth(&self) -> bool {
        matches!(self, Navigator::Truth)
    }

    /// Measurement updates at t (the filter state has been predicted to t), each update's NIS
    /// written into `nis` (entries of the sensors not updated are left as they are); the first
    /// divergence stops the chain.
    #[inline]
    pub(crate) fn update(
        &mut self,
        m: &StepMeasurements<'_>,
        nis: &mut StepNis,
    ) -> Option<Divergence> {
        match self {
            Navigator::Truth => None,
            Navigator::Sins(f) => {
                // MAG at its rate, then the shared depth and USBL updates.
                let r = if m.mag_now {
                    f.update_mag(m.mag).map(|_| nis[NIS_MAG] = f.last_nis())
                } else {
                    Ok(())
                };
                position_updates(f.as_mut(), r, m.pressure, m.fix, m.usbl, nis).err()
            }
            Navigator::Hmm(f, ahrs) => {
                // The AHRS output was integrated to t in the previous step.
                let r = if m.imu_now {
                    f.update_ahrs(&ahrs.euler())
                        .map(|_| nis[NIS_AHRS] = f.last_nis())
                } else {
                    Ok(())
                };
                position_updates(f.as_mut(), r, m.pressure, m.fix, m.usbl, nis).err()
            }
            Navigator::Mains(f) => {
                // model aiding when due, MAG at its rate, then depth and USBL.
                let mut r = if f.model_update_due() {
                    f.update_model().map(|_| nis[NIS_MODEL] = f.last_nis())
                } else {
                    Ok(())
                };
                if r.is_ok() && m.mag_now {
                    r = f.update_mag(m.mag).map(|_| nis[NIS_MAG] = f.last_nis());
                }
                position_updates(f.as_mut(), r, m.pressure, m.fix, m.usbl, nis).err()
            }
        }
    }

    /// The NEES of the estimate against `truth` (`None` for truth navigation).
    pub(crate) fn nees(&self, truth: &NavTruth) -> Option<Nees> {
        match self {
            Navigator::Truth => None,
            Navigator::Sins(f) => Some(f.nees(truth)),
            Navigator::Hmm(f, _) => Some(f.nees(truth)),
            Navigator::Mains(f) => Some(f.nees(truth)),
        }
    }

    /// The squared errors of the estimate's body linear velocity and, where the filter has them
    /// and `truth` knows them, of its IMU biases and horizontal current (per-block metrics).
    #[inline]
    pub(crate) fn block_errors(&self, est: &NavEstimate, truth: &NavTruth) -> BlockErrorsSq {
        let dv = Vec3::new(est.nu[0], est.nu[1], est.nu[2]) - truth.nu1();
        let bias = |b_a: &Vec3, b_g: &Vec3| match (truth.accel_bias, truth.gyro_bias) {
            (Some(ta), Some(tg)) => Some(BlockErrorsSq::bias(b_a, b_g, &ta, &tg)),
            _ => None,
        };
        let current = |c: [f64; 2]| {
            truth
                .current_n
                .map(|t| (c[0] - t.x).powi(2) + (c[1] - t.y).powi(2))
        };
        let (bias, current) = match self {
            Navigator::Truth => (None, None),
            Navigator::Sins(f) => (bias(&f.state().b_a, &f.state().b_g), None),
            Navigator::Hmm(f, _) => (None, current(f.current_n())),
            Navigator::Mains(f) => {
                let x = &f.state().ins;
                (bias(&x.b_a, &x.b_g), current(f.current_n()))
            }
        };
        BlockErrorsSq {
            vel: dv.norm_squared(),
            bias,
            current,
        }
    }

    /// The current estimate (the truth `truth` for truth navigation).
    #[inline]
    pub(crate) fn estimate(&self, truth: &RigidBodyState) -> NavEstimate {
        match self {
            Navigator::Truth => truth_estimate(truth),
            Navigator::Sins(f) => f.estimate(),
            Navigator::Hmm(f, _) => f.estimate(),
            Navigator::Mains(f) => f.estimate(),
        }
    }

    /// The filter's standard deviations of the estimated states (`None` for truth navigation).
    #[inline]
    pub(crate) fn std_devs(&self) -> Option<[f64; 12]> {
        match self {
            Navigator::Truth => None,
            Navigator::Sins(f) => Some(f.std_devs()),
            Navigator::Hmm(f, _) => Some(f.std_devs()),
            Navigator::Mains(f) => Some(f.std_devs()),
        }
    }

    /// Time update over [t, t + dt_imu] with the inputs held over the interval: the IMU sample
    /// `imu_f`, `imu_w` at t (SINS, MAINS), the generalised force `tau` and trim the actuators
    /// now apply (HMM, MAINS), and
    /// the AHRS integrating the gyro from t to t + dt_imu. `est` is the estimate of this step
    /// (its velocity aids the AHRS when `ahrs_motion_compensation`).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn predict(
        &mut self,
        imu_f: &Vec3,
        imu_w: &Vec3,
        mag: &Vec3,
        dt_imu: f64,
        est: &NavEstimate,
        tau: &Vec6,
        trim: &Trim,
        ahrs_motion_compensation: bool,
    ) -> std::result::Result<(), Divergence> {
        match self {
            Navigator::Truth => Ok(()),
            Navigator::Sins(f) => f.predict(imu_f, imu_w),
            Navigator::Hmm(f, ahrs) => {
                // Velocity-aided AHRS (our improvement over the paper's decoupled AHRS,
                // switchable by `sim.ahrs_motion_compensation`): remove the transport
                // acceleration omega x nu1 of the filter's velocity estimate from the
                // specific force, so that Mahony's gravity reference is not pulled by the
                // centripetal acceleration in turns (f_b = nu1_dot + omega x nu1 - C_n^b g_n).
                let f_ahrs = if ahrs_motion_compensation {
                    let v_est = Vec3::new(est.nu[0], est.nu[1], est.nu[2]);
                    imu_f - imu_w.cross(&v_est)
                } else {
                    *imu_f
                };
                ahrs.update(imu_w, &f_ahrs, mag, dt_imu);
                f.predict(tau, trim)
            }
            Navigator::Mains(f) => f.predict(imu_f, imu_w, tau, trim),
        }
    }
}
