//! Run metrics and crash reasons, and the one list of the per-run table's columns
//! ([`RunSummary::COLUMNS`]: names, types and which belong to a single run's summary).

use std::fmt;

use crate::math::Vec3;
use crate::nav::consistency::{
    Nees, StepNis, NIS_AHRS, NIS_DEPTH, NIS_MAG, NIS_MODEL, NIS_SENSORS, NIS_USBL,
};

/// Why a run was stopped early. A crash is a *result*, not an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CrashReason {
    /// The filter state became NaN or infinite.
    NonFiniteState,
    /// The filter covariance lost positive definiteness (Cholesky failed).
    CovarianceNotPositiveDefinite,
    /// The estimate drifted farther than `sim.max_estimate_error` from the truth.
    EstimateDiverged,
    /// The vehicle rose above `sim.min_depth` (hit the ice).
    TooShallow,
    /// The vehicle sank below `sim.max_depth`.
    TooDeep,
    /// The goal was not reached within `sim.timeout_factor` times the nominal duration.
    Timeout,
    /// The truth model produced a non-finite state.
    NonFiniteTruth,
}

impl CrashReason {
    /// Stable snake-case name used in tables.
    pub fn as_str(&self) -> &'static str {
        match self {
            CrashReason::NonFiniteState => "non_finite_state",
            CrashReason::CovarianceNotPositiveDefinite => "covariance_not_positive_definite",
            CrashReason::EstimateDiverged => "estimate_diverged",
            CrashReason::TooShallow => "too_shallow",
            CrashReason::TooDeep => "too_deep",
            CrashReason::Timeout => "timeout",
            CrashReason::NonFiniteTruth => "non_finite_truth",
        }
    }
}

impl fmt::Display for CrashReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Scalar results of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSummary {
    /// The vehicle finished the mission within `planner.goal_radius` of the final waypoint.
    pub goal_reached: bool,
    /// Distance of the true position from the final waypoint at the end, m.
    pub final_distance_m: f64,
    /// Maximum distance of the true position from the reference path, m.
    pub max_tracking_error_m: f64,
    /// RMS distance of the true position from the reference path, m.
    pub rms_tracking_error_m: f64,
    /// RMS of |estimated - true position| over all steps, m (0 for truth navigation).
    pub rms_position_error_m: f64,
    /// RMS of the norm of the wrapped Euler-angle error vector over all steps, deg.
    pub rms_euler_error_deg: f64,
    /// The run was stopped by a crash.
    pub crashed: bool,
    /// Why, if it crashed.
    pub crash_reason: Option<CrashReason>,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Nominal mission duration (planned length / cruise speed), s.
    pub nominal_duration_s: f64,
    /// Number of metric samples (steps).
    pub samples: u64,
    /// Sum over steps of |position error|^2, m^2 (to aggregate RMS over several runs).
    pub sum_sq_position_error: f64,
    /// Sum over steps of |Euler error|^2, deg^2.
    pub sum_sq_euler_error: f64,
    /// Sums over steps of the squared roll, pitch and yaw errors, deg^2 (their sum is
    /// `sum_sq_euler_error`).
    pub sum_sq_euler_error_axes: [f64; 3],
    /// The largest of the three per-angle RMS errors (roll, pitch, yaw), deg: the paper's
    /// "maximum RMS Euler angle error" of one run.
    pub max_rms_euler_angle_error_deg: f64,
    /// Sums of the squared errors of the velocity, bias and current blocks (pooling; the RMS
    /// columns of the biases and the current are NaN where the filter has no such state).
    pub blocks: BlockSums,
    /// NIS and NEES sums of the run (filter consistency, [`crate::nav::consistency`]).
    pub consistency: ConsistencySums,
}

/// Running sums of the filter-consistency measures of one run: the NIS of every update per
/// sensor of [`NIS_SENSORS`], and the NEES samples (taken at [`NEES_RATE_HZ`]) over the full
/// error state with a truth and per block. The means are the summary's `anis_<sensor>` and
/// `anees*` columns; the sums and counts pool them over runs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ConsistencySums {
    /// Sum of the NIS of each sensor's updates.
    pub nis_sum: [f64; NIS_SENSORS.len()],
    /// Number of each sensor's updates.
    pub nis_count: [u64; NIS_SENSORS.len()],
    /// Sums of the NEES samples: full, position, velocity, attitude.
    pub nees_sum: [f64; 4],
    /// Number of NEES samples.
    pub nees_count: u64,
    /// Degrees of freedom of the full NEES (0 without NEES samples).
    pub nees_dim: u64,
}

/// Rate of the NEES samples, Hz (a time average over the run needs no more: the estimation
/// error is correlated over seconds; 1 Hz keeps its factorisation of P off the 100 Hz loop).
pub const NEES_RATE_HZ: f64 = 1.0;

impl ConsistencySums {
    /// Add the NIS of one step's updates (NaN: no update of that sensor).
    #[inline]
    pub fn add_nis(&mut self, nis: &StepNis) {
        for (i, v) in nis.iter().enumerate() {
            if !v.is_nan() {
                self.nis_sum[i] += v;
                self.nis_count[i] += 1;
            }
        }
    }

    /// Add one NEES sample.
    #[inline]
    pub fn add_nees(&mut self, e: &Nees) {
        for (s, v) in self.nees_sum.iter_mut().zip([e.full, e.pos, e.vel, e.att]) {
            *s += v;
        }
        self.nees_count += 1;
        self.nees_dim = e.dim as u64;
    }

    /// ANIS of sensor `i` (NaN without updates).
    pub fn anis(&self, i: usize) -> f64 {
        mean(self.nis_sum[i], self.nis_count[i])
    }

    /// ANEES: `k` = 0 full, 1 position, 2 velocity, 3 attitude (NaN without samples).
    pub fn anees(&self, k: usize) -> f64 {
        mean(self.nees_sum[k], self.nees_count)
    }
}

fn mean(sum: f64, n: u64) -> f64 {
    if n == 0 {
        f64::NAN
    } else {
        sum / n as f64
    }
}

/// How to read one column of the per-run table from a [`RunSummary`].
#[derive(Debug, Clone, Copy)]
pub enum SummaryField {
    /// A flag.
    Bool(fn(&RunSummary) -> bool),
    /// A real value.
    Float(fn(&RunSummary) -> f64),
    /// A count.
    Count(fn(&RunSummary) -> u64),
    /// The crash reason's name, if the run crashed.
    Reason,
}

/// One column of the per-run table.
#[derive(Debug, Clone, Copy)]
pub struct SummaryColumn {
    /// Column name (also the key of a single run's summary).
    pub name: &'static str,
    /// How to read it.
    pub field: SummaryField,
    /// Part of a single run's summary; the others (sample count and sums of squares) are only
    /// for pooling RMS errors over several runs.
    pub per_run: bool,
    /// Unit of the values (`-` for flags and names, `1` for counts).
    pub unit: &'static str,
}

/// The value of one column for one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SummaryValue {
    /// A flag.
    Bool(bool),
    /// A real value.
    Float(f64),
    /// A count.
    Count(u64),
    /// The crash reason's name, if the run crashed.
    Reason(Option<&'static str>),
}

impl SummaryColumn {
    /// The column's value for run `s`.
    pub fn value(&self, s: &RunSummary) -> SummaryValue {
        match self.field {
            SummaryField::Bool(f) => SummaryValue::Bool(f(s)),
            SummaryField::Float(f) => SummaryValue::Float(f(s)),
            SummaryField::Count(f) => SummaryValue::Count(f(s)),
            SummaryField::Reason => SummaryValue::Reason(s.crash_reason.map(|c| c.as_str())),
        }
    }
}

const fn float(
    name: &'static str,
    unit: &'static str,
    f: fn(&RunSummary) -> f64,
    per_run: bool,
) -> SummaryColumn {
    SummaryColumn {
        name,
        field: SummaryField::Float(f),
        per_run,
        unit,
    }
}

const fn count(name: &'static str, f: fn(&RunSummary) -> u64, per_run: bool) -> SummaryColumn {
    SummaryColumn {
        name,
        field: SummaryField::Count(f),
        per_run,
        unit: "1",
    }
}

const fn flag(name: &'static str, f: fn(&RunSummary) -> bool) -> SummaryColumn {
    SummaryColumn {
        name,
        field: SummaryField::Bool(f),
        per_run: true,
        unit: "-",
    }
}

impl RunSummary {
    /// The columns of the per-run table (Python `evaluate`), in table order.
    pub const COLUMNS: &'static [SummaryColumn] = &[
        float(
            "rms_position_error_m",
            "m",
            |s| s.rms_position_error_m,
            true,
        ),
        float(
            "rms_euler_error_deg",
            "deg",
            |s| s.rms_euler_error_deg,
            true,
        ),
        float(
            "max_tracking_error_m",
            "m",
            |s| s.max_tracking_error_m,
            true,
        ),
        float(
            "rms_tracking_error_m",
            "m",
            |s| s.rms_tracking_error_m,
            true,
        ),
        float("final_distance_m", "m", |s| s.final_distance_m, true),
        flag("goal_reached", |s| s.goal_reached),
        flag("crashed", |s| s.crashed),
        SummaryColumn {
            name: "crash_reason",
            field: SummaryField::Reason,
            per_run: true,
            unit: "-",
        },
        float("sim_time_s", "s", |s| s.sim_time_s, true),
        float("nominal_duration_s", "s", |s| s.nominal_duration_s, true),
        SummaryColumn {
            name: "samples",
            field: SummaryField::Count(|s| s.samples),
            per_run: false,
            unit: "1",
        },
        float(
            "sum_sq_position_error",
            "m^2",
            |s| s.sum_sq_position_error,
            false,
        ),
        float(
            "sum_sq_euler_error",
            "deg^2",
            |s| s.sum_sq_euler_error,
            false,
        ),
        float(
            "sum_sq_roll_error",
            "deg^2",
            |s| s.sum_sq_euler_error_axes[0],
            false,
        ),
        float(
            "sum_sq_pitch_error",
            "deg^2",
            |s| s.sum_sq_euler_error_axes[1],
            false,
        ),
        float(
            "sum_sq_yaw_error",
            "deg^2",
            |s| s.sum_sq_euler_error_axes[2],
            false,
        ),
        float(
            "max_rms_euler_angle_error_deg",
            "deg",
            |s| s.max_rms_euler_angle_error_deg,
            true,
        ),
        float(
            "rms_roll_error_deg",
            "deg",
            |s| BlockSums::rms(s.sum_sq_euler_error_axes[0], s.samples),
            true,
        ),
        float(
            "rms_pitch_error_deg",
            "deg",
            |s| BlockSums::rms(s.sum_sq_euler_error_axes[1], s.samples),
            true,
        ),
        float(
            "rms_yaw_error_deg",
            "deg",
            |s| BlockSums::rms(s.sum_sq_euler_error_axes[2], s.samples),
            true,
        ),
        float(
            "rms_velocity_error_m_s",
            "m/s",
            |s| BlockSums::rms(s.blocks.velocity, s.samples),
            true,
        ),
        float(
            "rms_accel_bias_error_m_s2",
            "m/s^2",
            |s| BlockSums::rms(s.blocks.accel_bias, s.blocks.bias_samples),
            true,
        ),
        float(
            "rms_gyro_bias_error_deg_h",
            "deg/h",
            |s| BlockSums::rms(s.blocks.gyro_bias, s.blocks.bias_samples),
            true,
        ),
        float(
            "rms_current_error_m_s",
            "m/s",
            |s| BlockSums::rms(s.blocks.current, s.blocks.current_samples),
            true,
        ),
        float(
            "sum_sq_velocity_error",
            "m^2/s^2",
            |s| BlockSums::sum_or_nan(s.blocks.velocity, s.samples),
            false,
        ),
        float(
            "sum_sq_accel_bias_error",
            "m^2/s^4",
            |s| BlockSums::sum_or_nan(s.blocks.accel_bias, s.blocks.bias_samples),
            false,
        ),
        float(
            "sum_sq_gyro_bias_error",
            "deg^2/h^2",
            |s| BlockSums::sum_or_nan(s.blocks.gyro_bias, s.blocks.bias_samples),
            false,
        ),
        count("samples_bias", |s| s.blocks.bias_samples, false),
        float(
            "sum_sq_current_error",
            "m^2/s^2",
            |s| BlockSums::sum_or_nan(s.blocks.current, s.blocks.current_samples),
            false,
        ),
        count("samples_current", |s| s.blocks.current_samples, false),
        float("anees", "1", |s| s.consistency.anees(0), true),
        float("anees_pos", "1", |s| s.consistency.anees(1), true),
        float("anees_vel", "1", |s| s.consistency.anees(2), true),
        float("anees_att", "1", |s| s.consistency.anees(3), true),
        count("nees_dim", |s| s.consistency.nees_dim, true),
        float("anis_mag", "1", |s| s.consistency.anis(NIS_MAG), true),
        float("anis_depth", "1", |s| s.consistency.anis(NIS_DEPTH), true),
        float("anis_usbl", "1", |s| s.consistency.anis(NIS_USBL), true),
        float("anis_ahrs", "1", |s| s.consistency.anis(NIS_AHRS), true),
        float("anis_model", "1", |s| s.consistency.anis(NIS_MODEL), true),
        float("sum_nees", "1", |s| s.consistency.nees_sum[0], false),
        count("count_nees", |s| s.consistency.nees_count, false),
        float(
            "sum_nis_mag",
            "1",
            |s| s.consistency.nis_sum[NIS_MAG],
            false,
        ),
        count("count_nis_mag", |s| s.consistency.nis_count[NIS_MAG], false),
        float(
            "sum_nis_depth",
            "1",
            |s| s.consistency.nis_sum[NIS_DEPTH],
            false,
        ),
        count(
            "count_nis_depth",
            |s| s.consistency.nis_count[NIS_DEPTH],
            false,
        ),
        float(
            "sum_nis_usbl",
            "1",
            |s| s.consistency.nis_sum[NIS_USBL],
            false,
        ),
        count(
            "count_nis_usbl",
            |s| s.consistency.nis_count[NIS_USBL],
            false,
        ),
        float(
            "sum_nis_ahrs",
            "1",
            |s| s.consistency.nis_sum[NIS_AHRS],
            false,
        ),
        count(
            "count_nis_ahrs",
            |s| s.consistency.nis_count[NIS_AHRS],
            false,
        ),
        float(
            "sum_nis_model",
            "1",
            |s| s.consistency.nis_sum[NIS_MODEL],
            false,
        ),
        count(
            "count_nis_model",
            |s| s.consistency.nis_count[NIS_MODEL],
            false,
        ),
    ];

    /// The names of [`RunSummary::COLUMNS`], in table order.
    pub fn column_names() -> Vec<&'static str> {
        Self::COLUMNS.iter().map(|c| c.name).collect()
    }

    /// `(name, unit)` of every column of [`RunSummary::COLUMNS`], in table order.
    pub fn column_units() -> Vec<(&'static str, &'static str)> {
        Self::COLUMNS.iter().map(|c| (c.name, c.unit)).collect()
    }
}

/// Degrees per hour in one radian per second (the gyro-bias metric's unit, deg/h).
pub const DEG_H_PER_RAD_S: f64 = 180.0 / std::f64::consts::PI * 3600.0;

/// The squared errors of one sample of the estimate's further blocks: body linear velocity
/// (m^2/s^2) and, where the filter estimates them and the truth is known, the IMU biases
/// (accelerometer (m/s^2)^2, gyroscope (deg/h)^2) and the horizontal NED water current
/// (m^2/s^2).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct BlockErrorsSq {
    pub vel: f64,
    pub bias: Option<(f64, f64)>,
    pub current: Option<f64>,
}

impl BlockErrorsSq {
    /// The squared accelerometer (m/s^2)^2 and gyroscope (deg/h)^2 bias errors of the
    /// estimates `b_a`, `b_g` (m/s^2, rad/s) against the truth `t_a`, `t_g`.
    #[inline]
    pub fn bias(b_a: &Vec3, b_g: &Vec3, t_a: &Vec3, t_g: &Vec3) -> (f64, f64) {
        (
            (b_a - t_a).norm_squared(),
            ((b_g - t_g) * DEG_H_PER_RAD_S).norm_squared(),
        )
    }
}

/// Sums of the squared errors of the blocks beyond position and attitude, with the number of
/// samples of the bias and current blocks (0: the filter has no such state, or no truth).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BlockSums {
    /// Sum of |velocity error|^2, m^2/s^2 (one sample per metric sample).
    pub velocity: f64,
    /// Sum of |accelerometer-bias error|^2, (m/s^2)^2.
    pub accel_bias: f64,
    /// Sum of |gyroscope-bias error|^2, (deg/h)^2.
    pub gyro_bias: f64,
    /// Samples of the bias sums.
    pub bias_samples: u64,
    /// Sum of |horizontal current error|^2, m^2/s^2.
    pub current: f64,
    /// Samples of the current sum.
    pub current_samples: u64,
}

impl BlockSums {
    /// The RMS of `sum` over `n` samples; NaN without samples (the block does not exist).
    pub fn rms(sum: f64, n: u64) -> f64 {
        if n == 0 {
            f64::NAN
        } else {
            (sum / n as f64).sqrt()
        }
    }

    /// `sum`, or NaN without samples (so that pooling a block no run has gives NaN).
    pub fn sum_or_nan(sum: f64, n: u64) -> f64 {
        if n == 0 {
            f64::NAN
        } else {
            sum
        }
    }
}

/// Running sums of the metrics.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct MetricAccumulator {
    pub n: u64,
    pub sum_sq_track: f64,
    pub max_track: f64,
    pub sum_sq_pos: f64,
    pub sum_sq_euler_deg: [f64; 3],
    pub blocks: BlockSums,
    pub consistency: ConsistencySums,
}

impl MetricAccumulator {
    #[inline]
    pub fn add(&mut self, tracking_error: f64, pos_err_sq: f64, euler_err_sq_deg: Vec3) {
        self.n += 1;
        self.sum_sq_track += tracking_error * tracking_error;
        if tracking_error > self.max_track {
            self.max_track = tracking_error;
        }
        self.sum_sq_pos += pos_err_sq;
        for (s, e) in self
            .sum_sq_euler_deg
            .iter_mut()
            .zip(euler_err_sq_deg.iter())
        {
            *s += e;
        }
    }

    /// Add the further blocks' squared errors of the sample just added with [`Self::add`].
    #[inline]
    pub fn add_blocks(&mut self, e: &BlockErrorsSq) {
        let b = &mut self.blocks;
        b.velocity += e.vel;
        if let Some((a, g)) = e.bias {
            b.accel_bias += a;
            b.gyro_bias += g;
            b.bias_samples += 1;
        }
        if let Some(c) = e.current {
            b.current += c;
            b.current_samples += 1;
        }
    }

    pub fn rms(sum: f64, n: u64) -> f64 {
        if n == 0 {
            0.0
        } else {
            (sum / n as f64).sqrt()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_read_their_fields() {
        let s = RunSummary {
            goal_reached: true,
            final_distance_m: 1.5,
            max_tracking_error_m: 2.0,
            rms_tracking_error_m: 0.5,
            rms_position_error_m: 0.25,
            rms_euler_error_deg: 3.0,
            crashed: true,
            crash_reason: Some(CrashReason::TooDeep),
            sim_time_s: 100.0,
            nominal_duration_s: 90.0,
            samples: 7,
            sum_sq_position_error: 4.0,
            sum_sq_euler_error: 6.0,
            sum_sq_euler_error_axes: [1.0, 2.0, 3.0],
            max_rms_euler_angle_error_deg: 0.75,
            blocks: BlockSums {
                velocity: 28.0,
                accel_bias: 0.0,
                gyro_bias: 0.0,
                bias_samples: 0,
                current: 7.0,
                current_samples: 7,
            },
            consistency: ConsistencySums {
                nis_sum: [6.0, 0.0, 9.0, 0.0, 0.0],
                nis_count: [2, 0, 3, 0, 0],
                nees_sum: [30.0, 6.0, 3.0, 9.0],
                nees_count: 2,
                nees_dim: 15,
            },
        };
        let names = RunSummary::column_names();
        assert_eq!(names.len(), 52);
        let mut sorted = names.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), names.len(), "unique names");
        let value = |n: &str| {
            RunSummary::COLUMNS
                .iter()
                .find(|c| c.name == n)
                .unwrap()
                .value(&s)
        };
        assert_eq!(value("goal_reached"), SummaryValue::Bool(true));
        assert_eq!(
            value("crash_reason"),
            SummaryValue::Reason(Some("too_deep"))
        );
        assert_eq!(value("samples"), SummaryValue::Count(7));
        assert_eq!(value("sum_sq_pitch_error"), SummaryValue::Float(2.0));
        assert_eq!(value("final_distance_m"), SummaryValue::Float(1.5));
        assert_eq!(value("anis_mag"), SummaryValue::Float(3.0));
        assert_eq!(value("anis_usbl"), SummaryValue::Float(3.0));
        assert!(matches!(value("anis_depth"), SummaryValue::Float(v) if v.is_nan()));
        assert_eq!(value("anees"), SummaryValue::Float(15.0));
        assert_eq!(value("anees_att"), SummaryValue::Float(4.5));
        assert_eq!(value("nees_dim"), SummaryValue::Count(15));
        assert_eq!(value("count_nis_usbl"), SummaryValue::Count(3));
        assert_eq!(value("rms_velocity_error_m_s"), SummaryValue::Float(2.0));
        assert_eq!(
            value("rms_pitch_error_deg"),
            SummaryValue::Float((2.0f64 / 7.0).sqrt())
        );
        assert_eq!(value("rms_current_error_m_s"), SummaryValue::Float(1.0));
        assert_eq!(value("samples_bias"), SummaryValue::Count(0));
        for name in [
            "rms_accel_bias_error_m_s2",
            "rms_gyro_bias_error_deg_h",
            "sum_sq_gyro_bias_error",
        ] {
            assert!(
                matches!(value(name), SummaryValue::Float(v) if v.is_nan()),
                "{name}: no bias state"
            );
        }
        for (name, unit) in RunSummary::column_units() {
            assert!(!unit.is_empty(), "{name}");
            // the longest matching suffix names the unit
            let suffixes = [
                ("_m_s2", "m/s^2"),
                ("_m_s", "m/s"),
                ("_deg_h", "deg/h"),
                ("_m", "m"),
                ("_s", "s"),
                ("_deg", "deg"),
            ];
            if let Some((_, u)) = suffixes.iter().find(|(sfx, _)| name.ends_with(sfx)) {
                assert_eq!(unit, *u, "{name}: the name's unit suffix");
            }
        }
        let per_run = RunSummary::COLUMNS.iter().filter(|c| c.per_run).count();
        assert_eq!(per_run, 28);
    }
}
