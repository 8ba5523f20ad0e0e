//! Replay of logged measurements through a navigation filter, open loop: no vehicle, no
//! guidance, only the filter fed by the streams of a log (a real vehicle's, or a run's own
//! sensor tables), with its NIS at every update and, against a reference track, its errors,
//! metrics and NEES (docs/models.md §6.7, docs/architecture.md "Replay").
//!
//! ## Streams
//! Row-major tables with the columns of the run's tables ([`crate::sim::log`]): the IMU
//! (`t, fx, fy, fz, wx, wy, wz`; m/s^2, rad/s, body FRD), the magnetometer (`t, mx, my, mz`; T),
//! the pressure (`t, pressure`; Pa, absolute), the USBL fixes (`t, n, e, d`; NED m), for the
//! model-based filters the control (`t, tau_X, tau_Y, tau_Z, tau_K, tau_M, tau_N,
//! trim_buoyancy, trim_mass_x`: the generalised force the actuators apply, N and N m, and the
//! trim state; NaN trim = the neutral trim of the nominal vehicle), and optionally a reference
//! (the columns of the truth table). Times are in seconds on any common clock.
//!
//! ## Timing (the order of the simulation step, [`crate::sim::step`])
//! The filter runs at the IMU samples. At IMU sample `t_i`: the measurement updates of every
//! sample with `t <= t_i` not yet used (a sample between two IMU samples is applied at the next
//! one, a latency below one IMU period), in the simulator's order (AHRS or model aiding,
//! magnetometer, pressure, USBL); the estimate is recorded; then the time update over
//! `[t_i, t_{i+1}]` with the IMU sample and the control held. The filter's step is the IMU
//! period of the configuration (`imu.rate_hz`, exactly as in the simulator) when the log's
//! median IMU interval is within 1 % of it, else that median interval. An interval of `k`
//! periods (`k = round(dt_i / dt) > 1`: a gap in the IMU stream) is bridged by `k - 1` virtual
//! epochs `t_i + j dt`, each taking the measurements due there (and recorded like a sample),
//! whose time updates use the two samples around the gap interpolated linearly (for a vehicle's
//! smooth motion a far better input than the last sample held, which turns the gap's
//! unmodelled acceleration into a bias error); the jitter of a regular stream (`k = 1`) is not
//! modelled.
//! Times within `TIME_TOL` periods of an IMU sample count as at it (clock rounding).
//!
//! Replaying the sensor tables of an open-loop [`crate::sim::run()`] (`sim.log_every = 1`) with
//! its truth as the reference and its first truth row as the initial state reproduces the run's
//! estimate, covariance, NIS, per-block NEES and estimation metrics bit for bit (a test). The
//! full NEES of a replay covers only the coordinates its reference has (a truth table has no
//! IMU biases), so it differs from the simulator's, which also judges the biases.
//!
//! ## Validation
//! A stream with a non-finite value, times that do not increase (strictly for the IMU), an IMU
//! sample beyond the configured instrument ranges (`imu.accel.range`, `imu.gyro.range`), a
//! pressure outside [`PRESSURE_RANGE_PA`], a magnetometer whose median field is outside
//! [`MAG_FIELD_RANGE_T`], or an IMU whose median specific force is outside
//! [`SPECIFIC_FORCE_RANGE`] (gravity dominates: a log in g or in mg is caught) is an error that
//! names the stream and the row.

use crate::error::{NanoauvError, Result};
use crate::math::{quat_from_euler, Quat, Vec3, Vec6};
use crate::nav::estimate::unit_quat;
use crate::nav::{NavEstimate, NavTruth, StepNis, NIS_SENSORS};
use crate::scenario::{stream_rng, Stream};
use crate::sensors::UsblModel;
use crate::sim::crash::step_crash;
use crate::sim::log::{
    RunLog, DEPTH_COLUMNS, IMU_COLUMNS, MAG_COLUMNS, TRUTH_COLUMNS, USBL_COLUMNS,
};
use crate::sim::metrics::{MetricAccumulator, RunSummary, NEES_RATE_HZ};
use crate::sim::navigator::{Navigator, StepMeasurements};
use crate::sim::options::Navigation;
use crate::sim::prepared::Prepared;
use crate::sim::step::errors_against;
use crate::vehicle::{RigidBodyState, Trim};

/// Columns of the control stream of a replay: `t`, the generalised force (6), the trim (2).
pub const REPLAY_CONTROL_COLUMNS: &[&str] = &[
    "t",
    "tau_X",
    "tau_Y",
    "tau_Z",
    "tau_K",
    "tau_M",
    "tau_N",
    "trim_buoyancy",
    "trim_mass_x",
];
/// Absolute pressures a depth sensor in water can report, Pa (half an atmosphere to the
/// deepest ocean).
pub const PRESSURE_RANGE_PA: (f64, f64) = (5.0e4, 1.2e8);
/// Median magnitudes of the Earth's field a magnetometer log may have, T (the geomagnetic
/// field is 25-65 uT; a log in gauss, uT or nT is far outside).
pub const MAG_FIELD_RANGE_T: (f64, f64) = (5.0e-6, 2.0e-4);
/// Median magnitudes of the specific force an IMU log may have, m/s^2 (gravity dominates a
/// vehicle's specific force; a log in g is near 1).
pub const SPECIFIC_FORCE_RANGE: (f64, f64) = (5.0, 15.0);
/// Times within this fraction of the IMU period of an IMU sample count as at it.
pub const TIME_TOL: f64 = 1e-3;

/// The logged streams of a replay (row-major, columns as in the module docs).
#[derive(Debug, Clone, Copy, Default)]
pub struct ReplayStreams<'a> {
    /// IMU rows `[t, fx, fy, fz, wx, wy, wz]`.
    pub imu: &'a [f64],
    /// Magnetometer rows `[t, mx, my, mz]`.
    pub mag: &'a [f64],
    /// Pressure rows `[t, pressure]`.
    pub depth: &'a [f64],
    /// USBL rows `[t, n, e, d]`.
    pub usbl: &'a [f64],
    /// Control rows ([`REPLAY_CONTROL_COLUMNS`]); required by the model-based filters.
    pub control: Option<&'a [f64]>,
    /// Reference rows with the truth table's columns (NaN current: unknown; NaN quaternion:
    /// from the Euler angles).
    pub reference: Option<&'a [f64]>,
}

/// A validated stream: rows of `W` values.
struct Rows<'a, const W: usize> {
    data: &'a [f64],
}

impl<'a, const W: usize> Rows<'a, W> {
    fn new(name: &str, data: &'a [f64], strict: bool) -> Result<Self> {
        if !data.len().is_multiple_of(W) {
            return Err(NanoauvError::param(
                format!("sensors.{name}"),
                format!("must have {W} columns"),
            ));
        }
        let rows = Rows { data };
        let mut last = f64::NEG_INFINITY;
        for i in 0..rows.len() {
            let r = rows.row(i);
            let t = r[0];
            if !t.is_finite() {
                return Err(row_err(name, i, "time is not finite"));
            }
            if t < last || (strict && t == last) {
                let how = if strict { "increase" } else { "not decrease" };
                return Err(row_err(
                    name,
                    i,
                    &format!("times must {how} (t = {t} after {last})"),
                ));
            }
            last = t;
        }
        Ok(rows)
    }

    fn len(&self) -> usize {
        self.data.len() / W
    }

    fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    fn row(&self, i: usize) -> &'a [f64] {
        &self.data[i * W..(i + 1) * W]
    }

    fn t(&self, i: usize) -> f64 {
        self.data[i * W]
    }

    fn vec3(&self, i: usize, c: usize) -> Vec3 {
        let r = self.row(i);
        Vec3::new(r[c], r[c + 1], r[c + 2])
    }

    /// Every value of the listed columns finite.
    fn check_finite(&self, name: &str, cols: std::ops::Range<usize>) -> Result<()> {
        for i in 0..self.len() {
            if self.row(i)[cols.clone()].iter().any(|v| !v.is_finite()) {
                return Err(row_err(name, i, "has a non-finite value"));
            }
        }
        Ok(())
    }

    /// The median of `f(row)` over the rows (NaN without rows).
    fn median(&self, f: impl Fn(&[f64]) -> f64) -> f64 {
        let mut v: Vec<f64> = (0..self.len()).map(|i| f(self.row(i))).collect();
        if v.is_empty() {
            return f64::NAN;
        }
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    }
}

fn row_err(name: &str, i: usize, msg: &str) -> NanoauvError {
    NanoauvError::param(format!("sensors.{name} row {i}"), msg.to_string())
}

fn norm3(r: &[f64], c: usize) -> f64 {
    (r[c] * r[c] + r[c + 1] * r[c + 1] + r[c + 2] * r[c + 2]).sqrt()
}

/// Validate the streams against the configured instruments (module docs, "Validation").
struct Checked<'a> {
    imu: Rows<'a, { IMU_COLUMNS.len() }>,
    mag: Rows<'a, { MAG_COLUMNS.len() }>,
    depth: Rows<'a, { DEPTH_COLUMNS.len() }>,
    usbl: Rows<'a, { USBL_COLUMNS.len() }>,
    control: Option<Rows<'a, 9>>,
    reference: Option<Rows<'a, { TRUTH_COLUMNS.len() }>>,
}

fn check_streams<'a>(
    prep: &Prepared,
    navigation: Navigation,
    s: &ReplayStreams<'a>,
) -> Result<Checked<'a>> {
    let cfg = &prep.config;
    let imu = Rows::new("imu", s.imu, true)?;
    if imu.len() < 2 {
        return Err(NanoauvError::param(
            "sensors.imu",
            "must have at least 2 samples",
        ));
    }
    imu.check_finite("imu", 1..7)?;
    let (fr, wr) = (cfg.imu.accel.range, cfg.imu.gyro.range);
    for i in 0..imu.len() {
        let r = imu.row(i);
        if r[1..4].iter().any(|v| v.abs() > fr) {
            return Err(row_err("imu", i, &format!(
                "specific force beyond the accelerometer range imu.accel.range = {fr} m/s^2 (is it in m/s^2?)"
            )));
        }
        if r[4..7].iter().any(|v| v.abs() > wr) {
            return Err(row_err(
                "imu",
                i,
                &format!(
                "angular rate beyond the gyro range imu.gyro.range = {wr} rad/s (is it in rad/s?)"
            ),
            ));
        }
    }
    let f_med = imu.median(|r| norm3(r, 1));
    let (flo, fhi) = SPECIFIC_FORCE_RANGE;
    if !(flo..=fhi).contains(&f_med) {
        return Err(NanoauvError::param(
            "sensors.imu",
            format!("median |f| = {f_med:.4} m/s^2 is not gravity-dominated ({flo}..{fhi} m/s^2): specific force must be in m/s^2"),
        ));
    }
    let mag = Rows::new("mag", s.mag, false)?;
    mag.check_finite("mag", 1..4)?;
    let m_med = mag.median(|r| norm3(r, 1));
    let (mlo, mhi) = MAG_FIELD_RANGE_T;
    if !mag.is_empty() && !(mlo..=mhi).contains(&m_med) {
        return Err(NanoauvError::param(
            "sensors.mag",
            format!("median |m| = {m_med:.4e} is not an Earth field ({mlo:e}..{mhi:e} T): the field must be in tesla"),
        ));
    }
    let depth = Rows::new("depth", s.depth, false)?;
    depth.check_finite("depth", 1..2)?;
    let (plo, phi) = PRESSURE_RANGE_PA;
    for i in 0..depth.len() {
        let p = depth.row(i)[1];
        if !(plo..=phi).contains(&p) {
            return Err(row_err(
                "depth",
                i,
                &format!(
                    "pressure {p} is outside {plo:e}..{phi:e} Pa (absolute pressure in pascal)"
                ),
            ));
        }
    }
    let usbl = Rows::new("usbl", s.usbl, false)?;
    usbl.check_finite("usbl", 1..4)?;
    let needs_tau = matches!(navigation, Navigation::Hmm | Navigation::Mains);
    let control = match s.control {
        Some(c) => {
            let rows = Rows::<9>::new("control", c, false)?;
            rows.check_finite("control", 1..7)?;
            Some(rows)
        }
        None => None,
    };
    if needs_tau && control.as_ref().is_none_or(|c| c.is_empty()) {
        return Err(NanoauvError::param(
            "sensors.control",
            format!(
                "filter '{}' needs the control stream (the generalised force tau)",
                navigation.name()
            ),
        ));
    }
    let reference = match s.reference {
        Some(r) => {
            let rows = Rows::new("reference", r, false)?;
            rows.check_finite("reference", 1..13)?;
            Some(rows)
        }
        None => None,
    };
    Ok(Checked {
        imu,
        mag,
        depth,
        usbl,
        control,
        reference,
    })
}

/// The attitude of a reference row: its quaternion when finite, else its Euler angles.
fn reference_q(r: &[f64]) -> Quat {
    let qc = &r[16..20];
    if qc.iter().all(|v| v.is_finite()) {
        unit_quat(nalgebra::Quaternion::new(qc[0], qc[1], qc[2], qc[3]))
    } else {
        quat_from_euler(&Vec3::new(r[4], r[5], r[6]))
    }
}

/// The truth of a reference row (no IMU biases; the current when finite).
fn reference_truth(r: &[f64]) -> NavTruth {
    let cur = Vec3::new(r[13], r[14], r[15]);
    NavTruth {
        pos_n: Vec3::new(r[1], r[2], r[3]),
        q: reference_q(r),
        nu: Vec6::new(r[7], r[8], r[9], r[10], r[11], r[12]),
        current_n: (cur.x.is_finite() && cur.y.is_finite()).then_some(cur),
        accel_bias: None,
        gyro_bias: None,
    }
}

/// The filter step of a replay: the configured IMU period if the median interval is within
/// 1 % of it, else the median interval.
fn filter_step(prep: &Prepared, imu: &Rows<'_, 7>) -> Result<f64> {
    let cfg = &prep.config;
    let nominal = cfg.sim.dt * cfg.steps_every(cfg.imu.rate_hz) as f64;
    let mut d: Vec<f64> = (1..imu.len()).map(|i| imu.t(i) - imu.t(i - 1)).collect();
    d.sort_by(f64::total_cmp);
    let median = d[d.len() / 2];
    let dt = if (median - nominal).abs() <= 0.01 * nominal {
        nominal
    } else {
        median
    };
    crate::error::check_range("sensors.imu median sample interval", dt, 1e-4, 1.0)?;
    Ok(dt)
}

/// Replay `streams` through the filter `navigation` with the tuning vector `params`, started
/// at `init` (biases and current zero, as in the simulator). The estimate, covariance, NIS and
/// (with a reference) NEES rows go into `log`; the summary has the estimation metrics against
/// the reference (NaN without one), the consistency means, and the crash, if the filter
/// diverged (or drifted beyond `sim.max_estimate_error` from the reference). The tracking
/// metrics of a mission do not apply (NaN; `goal_reached` false). `cancel`, when set, stops
/// the replay with [`NanoauvError::Cancelled`].
pub fn replay(
    prep: &Prepared,
    navigation: Navigation,
    params: &[f64; 5],
    init: &NavEstimate,
    streams: &ReplayStreams<'_>,
    log: &mut RunLog,
    cancel: Option<&std::sync::atomic::AtomicBool>,
) -> Result<RunSummary> {
    if navigation == Navigation::Truth {
        return Err(NanoauvError::param(
            "filter",
            format!(
                "must be a filter, one of {}",
                Navigation::FILTER_NAMES.join(", ")
            ),
        ));
    }
    let cfg = &prep.config;
    let s = check_streams(prep, navigation, streams)?;
    let dt = filter_step(prep, &s.imu)?;
    let field_n = Vec3::from(cfg.magnetic_field.field_n);
    let mut nav = Navigator::new(navigation, prep, params, init, field_n, dt)?;
    let usbl = UsblModel::new(&cfg.usbl, stream_rng(0, 0, Stream::Usbl), false)?;
    let nominal = &prep.nominal;
    let neutral = Trim {
        delta_buoyancy_n: nominal.weight() - nominal.buoyancy(),
        mass_x_m: nominal.mass_x_for_pitch(0.0),
    };
    let tol = TIME_TOL * dt;
    let every_nees = 1.0 / NEES_RATE_HZ;
    let (mut im, mut id, mut iu, mut ic, mut ir) = (0usize, 0usize, 0usize, 0usize, 0usize);
    let mut mag_latest = init.q.inverse_transform_vector(&field_n);
    let mut tau = Vec6::zeros();
    let mut trim = neutral;
    let mut acc = MetricAccumulator::default();
    let mut crash;
    let mut next_nees = f64::NEG_INFINITY;
    let dummy = RigidBodyState {
        pos_n: init.pos_n,
        q: init.q,
        nu: init.nu,
    };
    let n = s.imu.len();
    let t0 = s.imu.t(0);
    let mut t_end;
    // Filter epochs: every IMU sample, and within a gap of k periods after sample i the k - 1
    // virtual epochs t_i + j dt, which predict with sample i held and take the measurements
    // that fall due there.
    let (mut i, mut j) = (0usize, 0u64);
    let mut epoch = 0usize;
    loop {
        if let Some(c) = cancel {
            if epoch.is_multiple_of(1024) && c.load(std::sync::atomic::Ordering::Relaxed) {
                return Err(NanoauvError::Cancelled);
            }
        }
        epoch += 1;
        let t_i = s.imu.t(i);
        let last = i + 1 == n;
        let k = if last {
            1
        } else {
            ((s.imu.t(i + 1) - t_i) / dt).round().max(1.0) as u64
        };
        let t = if j == 0 { t_i } else { t_i + j as f64 * dt };
        t_end = t;
        // control held from its latest row
        if let Some(c) = &s.control {
            while ic < c.len() && c.t(ic) <= t + tol {
                let r = c.row(ic);
                tau = Vec6::new(r[1], r[2], r[3], r[4], r[5], r[6]);
                let held = |v: f64, default: f64| if v.is_finite() { v } else { default };
                trim = Trim {
                    delta_buoyancy_n: held(r[7], neutral.delta_buoyancy_n),
                    mass_x_m: held(r[8], neutral.mass_x_m),
                };
                ic += 1;
            }
        }
        // measurement updates of every sample up to t, in the simulator's order
        let mut first = true;
        let mut divergence = None;
        loop {
            let mag_now = im < s.mag.len() && s.mag.t(im) <= t + tol;
            if mag_now {
                mag_latest = s.mag.vec3(im, 1);
                im += 1;
            }
            let pressure = (id < s.depth.len() && s.depth.t(id) <= t + tol).then(|| {
                id += 1;
                s.depth.row(id - 1)[1]
            });
            let fix = (iu < s.usbl.len() && s.usbl.t(iu) <= t + tol).then(|| {
                iu += 1;
                s.usbl.vec3(iu - 1, 1)
            });
            if !first && !mag_now && pressure.is_none() && fix.is_none() {
                break;
            }
            let mut nis: StepNis = [f64::NAN; NIS_SENSORS.len()];
            divergence = nav.update(
                &StepMeasurements {
                    imu_now: first,
                    mag_now,
                    mag: &mag_latest,
                    pressure,
                    fix,
                    usbl: &usbl,
                },
                &mut nis,
            );
            acc.consistency.add_nis(&nis);
            log.record_nis(t, &nis);
            first = false;
            if divergence.is_some() {
                break;
            }
        }
        let est = nav.estimate(&dummy);
        log.record_estimate(t, &est);
        if let Some(std) = nav.std_devs() {
            log.record_covariance(t, &std);
        }
        // against the reference row at t, if there is one
        let mut truth_pos = None;
        if let Some(r) = &s.reference {
            while ir < r.len() && r.t(ir) < t - tol {
                ir += 1;
            }
            if ir < r.len() && r.t(ir) <= t + tol {
                let truth = reference_truth(r.row(ir));
                let (_, pos_sq, euler_sq) = errors_against(&est, &truth.pos_n, &truth.q);
                acc.add(0.0, pos_sq, euler_sq);
                acc.add_blocks(&nav.block_errors(&est, &truth));
                truth_pos = Some(truth.pos_n);
                if divergence.is_none() && t >= next_nees - tol {
                    if let Some(e) = nav.nees(&truth) {
                        acc.consistency.add_nees(&e);
                        log.record_nees(t, &e);
                    }
                    next_nees = if next_nees.is_finite() {
                        next_nees + every_nees
                    } else {
                        t + every_nees
                    };
                }
            }
        }
        // the simulator's crash test without its depth limits (no vehicle here)
        let estimate_n = truth_pos.as_ref().map(|_| &est.pos_n);
        let truth_n = truth_pos.unwrap_or(est.pos_n);
        crash = step_crash(divergence, estimate_n, &truth_n, &cfg.sim, true);
        if crash.is_some() || last {
            break;
        }
        // time update over one filter step: sample i, or inside a gap the samples on either
        // side interpolated linearly to the epoch
        let (mut f, mut w) = (s.imu.vec3(i, 1), s.imu.vec3(i, 4));
        if k > 1 {
            let a = j as f64 / k as f64;
            f += (s.imu.vec3(i + 1, 1) - f) * a;
            w += (s.imu.vec3(i + 1, 4) - w) * a;
        }
        let motion = cfg.sim.ahrs_motion_compensation;
        if let Err(d) = nav.predict(&f, &w, &mag_latest, dt, &est, &tau, &trim, motion) {
            crash = step_crash(Some(d), None, &est.pos_n, &cfg.sim, true);
            t_end = t + dt;
            break;
        }
        j += 1;
        if j == k {
            i += 1;
            j = 0;
        }
    }
    Ok(replay_summary(
        &acc,
        crash,
        t_end - t0,
        s.reference.is_some(),
    ))
}

fn replay_summary(
    acc: &MetricAccumulator,
    crash: Option<crate::sim::CrashReason>,
    duration: f64,
    has_reference: bool,
) -> RunSummary {
    let rms = |sum: f64| {
        if has_reference && acc.n > 0 {
            MetricAccumulator::rms(sum, acc.n)
        } else {
            f64::NAN
        }
    };
    let euler: f64 = acc.sum_sq_euler_deg.iter().sum();
    RunSummary {
        goal_reached: false,
        final_distance_m: f64::NAN,
        max_tracking_error_m: f64::NAN,
        rms_tracking_error_m: f64::NAN,
        rms_position_error_m: rms(acc.sum_sq_pos),
        rms_euler_error_deg: rms(euler),
        crashed: crash.is_some(),
        crash_reason: crash,
        sim_time_s: duration,
        nominal_duration_s: f64::NAN,
        samples: acc.n,
        sum_sq_position_error: acc.sum_sq_pos,
        sum_sq_euler_error: euler,
        sum_sq_euler_error_axes: acc.sum_sq_euler_deg,
        max_rms_euler_angle_error_deg: acc
            .sum_sq_euler_deg
            .iter()
            .map(|s| rms(*s))
            .fold(f64::NAN, f64::max),
        blocks: acc.blocks,
        consistency: acc.consistency,
    }
}
