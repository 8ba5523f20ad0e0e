//! Recorded time series of a run (row-major tables with named columns).
//!
//! Each table's column list and the `RunLog::record_*` method that writes its rows sit together
//! here; a row is a fixed-size array of the column list's length, so a row that does not match
//! its columns does not compile.

use crate::math::{euler_from_quat, Vec3, Vec6};
use crate::nav::{NavEstimate, Nees, StepNis};
use crate::vehicle::{RigidBodyState, Trim};

/// A table of `f64` rows with named columns (each with its unit), stored row-major.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// Column names.
    pub columns: &'static [&'static str],
    /// The unit of each column, in column order.
    pub units: &'static [&'static str],
    /// Row-major data, `rows() * columns.len()` values.
    pub data: Vec<f64>,
}

impl Table {
    /// An empty table with the given columns and their units.
    pub fn new(columns: &'static [&'static str], units: &'static [&'static str]) -> Self {
        assert_eq!(columns.len(), units.len(), "one unit per column");
        Table {
            columns,
            units,
            data: Vec::new(),
        }
    }

    /// Append one row (must have `columns.len()` values).
    #[inline]
    pub fn push(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.columns.len());
        self.data.extend_from_slice(row);
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        if self.columns.is_empty() {
            0
        } else {
            self.data.len() / self.columns.len()
        }
    }
}

/// One column of a recorded table: its name and its unit (SI; angles in rad, `1` for a
/// dimensionless column). The tables' column lists below are the one owner of both: the binding
/// exports them (`_core.table_units()`), and the Python tables carry them as `df.attrs["units"]`.
pub type Column = (&'static str, &'static str);

/// The names of a column list, in order.
const fn names<const N: usize>(cols: &[Column; N]) -> [&'static str; N] {
    let mut out = [""; N];
    let mut i = 0;
    while i < N {
        out[i] = cols[i].0;
        i += 1;
    }
    out
}

/// The units of a column list, in order.
const fn units<const N: usize>(cols: &[Column; N]) -> [&'static str; N] {
    let mut out = [""; N];
    let mut i = 0;
    while i < N {
        out[i] = cols[i].1;
        i += 1;
    }
    out
}

/// The truth table: time, NED position, ZYX Euler angles, body linear and angular velocity, the
/// water current's NED velocity and the attitude quaternion q_b^n (scalar first; the exact
/// attitude the Euler angles were computed from, e.g. to start a replay bitwise at the truth).
pub const TRUTH_TABLE: [Column; 20] = [
    ("t", "s"),
    ("n", "m"),
    ("e", "m"),
    ("d", "m"),
    ("phi", "rad"),
    ("theta", "rad"),
    ("psi", "rad"),
    ("u", "m/s"),
    ("v", "m/s"),
    ("w", "m/s"),
    ("p", "rad/s"),
    ("q", "rad/s"),
    ("r", "rad/s"),
    ("current_n", "m/s"),
    ("current_e", "m/s"),
    ("current_d", "m/s"),
    ("qw", "1"),
    ("qx", "1"),
    ("qy", "1"),
    ("qz", "1"),
];
/// Column names of the truth table.
pub const TRUTH_COLUMNS: &[&str] = &names(&TRUTH_TABLE);
/// Units of the truth table's columns.
pub const TRUTH_UNITS: &[&str] = &units(&TRUTH_TABLE);
/// The estimate table (the truth table's first ten columns).
pub const ESTIMATE_TABLE: [Column; 10] = [
    ("t", "s"),
    ("n", "m"),
    ("e", "m"),
    ("d", "m"),
    ("phi", "rad"),
    ("theta", "rad"),
    ("psi", "rad"),
    ("u", "m/s"),
    ("v", "m/s"),
    ("w", "m/s"),
];
/// Column names of the estimate table.
pub const ESTIMATE_COLUMNS: &[&str] = &names(&ESTIMATE_TABLE);
/// Units of the estimate table's columns.
pub const ESTIMATE_UNITS: &[&str] = &units(&ESTIMATE_TABLE);
/// The reference table: closest point of the planned path to the true position, and its heading.
pub const REFERENCE_TABLE: [Column; 5] = [
    ("t", "s"),
    ("n", "m"),
    ("e", "m"),
    ("d", "m"),
    ("psi", "rad"),
];
/// Column names of the reference table.
pub const REFERENCE_COLUMNS: &[&str] = &names(&REFERENCE_TABLE);
/// Units of the reference table's columns.
pub const REFERENCE_UNITS: &[&str] = &units(&REFERENCE_TABLE);
/// The IMU table: specific force and angular rate, body frame.
pub const IMU_TABLE: [Column; 7] = [
    ("t", "s"),
    ("fx", "m/s^2"),
    ("fy", "m/s^2"),
    ("fz", "m/s^2"),
    ("wx", "rad/s"),
    ("wy", "rad/s"),
    ("wz", "rad/s"),
];
/// Column names of the IMU table.
pub const IMU_COLUMNS: &[&str] = &names(&IMU_TABLE);
/// Units of the imu table's columns.
pub const IMU_UNITS: &[&str] = &units(&IMU_TABLE);
/// The magnetometer table: magnetic flux density, body frame.
pub const MAG_TABLE: [Column; 4] = [("t", "s"), ("mx", "T"), ("my", "T"), ("mz", "T")];
/// Column names of the magnetometer table.
pub const MAG_COLUMNS: &[&str] = &names(&MAG_TABLE);
/// Units of the mag table's columns.
pub const MAG_UNITS: &[&str] = &units(&MAG_TABLE);
/// The pressure table.
pub const DEPTH_TABLE: [Column; 2] = [("t", "s"), ("pressure", "Pa")];
/// Column names of the pressure table.
pub const DEPTH_COLUMNS: &[&str] = &names(&DEPTH_TABLE);
/// Units of the depth table's columns.
pub const DEPTH_UNITS: &[&str] = &units(&DEPTH_TABLE);
/// The USBL table: the fixes that arrived, NED position.
pub const USBL_TABLE: [Column; 4] = [("t", "s"), ("n", "m"), ("e", "m"), ("d", "m")];
/// Column names of the USBL table.
pub const USBL_COLUMNS: &[&str] = &names(&USBL_TABLE);
/// Units of the usbl table's columns.
pub const USBL_UNITS: &[&str] = &units(&USBL_TABLE);
/// The control table: actuator commands and the guidance references ([`ControlRecord`]), and
/// what the actuators apply: the generalised force `tau` (body FRD: surge, sway, heave force;
/// roll, pitch, yaw moment) and the trim state (buoyancy change, movable-mass position) that
/// the model-based filters' time update is driven by.
pub const CONTROL_TABLE: [Column; 19] = [
    ("t", "s"),
    ("thrust_port", "N"),
    ("thrust_starboard", "N"),
    ("thrust_vertical", "N"),
    ("buoyancy", "N"),
    ("mass_x", "m"),
    ("u_d", "m/s"),
    ("theta_d", "rad"),
    ("psi_d", "rad"),
    ("cross_track", "m"),
    ("vertical_error", "m"),
    ("tau_X", "N"),
    ("tau_Y", "N"),
    ("tau_Z", "N"),
    ("tau_K", "N m"),
    ("tau_M", "N m"),
    ("tau_N", "N m"),
    ("trim_buoyancy", "N"),
    ("trim_mass_x", "m"),
];
/// Column names of the control table.
pub const CONTROL_COLUMNS: &[&str] = &names(&CONTROL_TABLE);
/// Units of the control table's columns.
pub const CONTROL_UNITS: &[&str] = &units(&CONTROL_TABLE);
/// The covariance table: the standard deviation of every estimated state.
pub const COVARIANCE_TABLE: [Column; 13] = [
    ("t", "s"),
    ("std_n", "m"),
    ("std_e", "m"),
    ("std_d", "m"),
    ("std_phi", "rad"),
    ("std_theta", "rad"),
    ("std_psi", "rad"),
    ("std_u", "m/s"),
    ("std_v", "m/s"),
    ("std_w", "m/s"),
    ("std_p", "rad/s"),
    ("std_q", "rad/s"),
    ("std_r", "rad/s"),
];
/// Column names of the covariance table.
pub const COVARIANCE_COLUMNS: &[&str] = &names(&COVARIANCE_TABLE);
/// Units of the covariance table's columns.
pub const COVARIANCE_UNITS: &[&str] = &units(&COVARIANCE_TABLE);
/// The NIS table: one row per step with a measurement update, the NIS of each sensor's update
/// ([`crate::nav::NIS_SENSORS`]; NaN where that sensor had none).
pub const NIS_TABLE: [Column; 6] = [
    ("t", "s"),
    ("mag", "1"),
    ("depth", "1"),
    ("usbl", "1"),
    ("ahrs", "1"),
    ("model", "1"),
];
/// Column names of the NIS table.
pub const NIS_COLUMNS: &[&str] = &names(&NIS_TABLE);
/// Units of the NIS table's columns.
pub const NIS_UNITS: &[&str] = &units(&NIS_TABLE);
/// The NEES table (at [`crate::sim::metrics::NEES_RATE_HZ`], where a truth exists): over the
/// coordinates with a truth (`nees`, `dim` degrees of freedom) and per 3-dimensional block.
pub const NEES_TABLE: [Column; 6] = [
    ("t", "s"),
    ("nees", "1"),
    ("dim", "1"),
    ("pos", "1"),
    ("vel", "1"),
    ("att", "1"),
];
/// Column names of the NEES table.
pub const NEES_COLUMNS: &[&str] = &names(&NEES_TABLE);
/// Units of the NEES table's columns.
pub const NEES_UNITS: &[&str] = &units(&NEES_TABLE);

/// One row of the control table ([`CONTROL_COLUMNS`]): the actuator commands and the guidance
/// references of the step at `t`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct ControlRecord {
    /// Time the command was computed, s (0 until the first command).
    pub t: f64,
    /// Port, starboard and vertical thrust commands, N.
    pub thrust: [f64; 3],
    /// Buoyancy-engine command, N.
    pub buoyancy: f64,
    /// Movable-mass position command, m.
    pub mass_x: f64,
    /// Surge-speed reference, m/s.
    pub u_d: f64,
    /// Pitch reference, rad.
    pub theta_d: f64,
    /// Heading reference, rad.
    pub psi_d: f64,
    /// Cross-track error, m.
    pub cross_track: f64,
    /// Vertical error, m.
    pub vertical_error: f64,
}

/// Every recorded table of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunLog {
    /// Ground truth.
    pub truth: Table,
    /// Reference path point closest to the truth.
    pub reference: Table,
    /// IMU output.
    pub imu: Table,
    /// Magnetometer output.
    pub mag: Table,
    /// Pressure output.
    pub depth: Table,
    /// USBL fixes that arrived.
    pub usbl: Table,
    /// Actuator commands.
    pub control: Table,
    /// Navigation estimate.
    pub estimate: Table,
    /// Estimated standard deviations.
    pub covariance: Table,
    /// NIS of the measurement updates.
    pub nis: Table,
    /// NEES against the truth.
    pub nees: Table,
}

impl Default for RunLog {
    fn default() -> Self {
        RunLog {
            truth: Table::new(TRUTH_COLUMNS, TRUTH_UNITS),
            reference: Table::new(REFERENCE_COLUMNS, REFERENCE_UNITS),
            imu: Table::new(IMU_COLUMNS, IMU_UNITS),
            mag: Table::new(MAG_COLUMNS, MAG_UNITS),
            depth: Table::new(DEPTH_COLUMNS, DEPTH_UNITS),
            usbl: Table::new(USBL_COLUMNS, USBL_UNITS),
            control: Table::new(CONTROL_COLUMNS, CONTROL_UNITS),
            estimate: Table::new(ESTIMATE_COLUMNS, ESTIMATE_UNITS),
            covariance: Table::new(COVARIANCE_COLUMNS, COVARIANCE_UNITS),
            nis: Table::new(NIS_COLUMNS, NIS_UNITS),
            nees: Table::new(NEES_COLUMNS, NEES_UNITS),
        }
    }
}

impl RunLog {
    /// Every table with its name, in the order the Python package lists them.
    pub fn tables(&self) -> [(&'static str, &Table); 11] {
        [
            ("truth", &self.truth),
            ("reference", &self.reference),
            ("imu", &self.imu),
            ("mag", &self.mag),
            ("depth", &self.depth),
            ("usbl", &self.usbl),
            ("control", &self.control),
            ("estimate", &self.estimate),
            ("covariance", &self.covariance),
            ("nis", &self.nis),
            ("nees", &self.nees),
        ]
    }

    /// A truth row: position, Euler angles, body velocities and the water current at `t`.
    #[inline]
    pub(crate) fn record_truth(
        &mut self,
        t: f64,
        s: &RigidBodyState,
        euler: &Vec3,
        current_n: &Vec3,
    ) {
        let q = s.q.quaternion();
        let row: [f64; TRUTH_COLUMNS.len()] = [
            t,
            s.pos_n.x,
            s.pos_n.y,
            s.pos_n.z,
            euler.x,
            euler.y,
            euler.z,
            s.nu[0],
            s.nu[1],
            s.nu[2],
            s.nu[3],
            s.nu[4],
            s.nu[5],
            current_n.x,
            current_n.y,
            current_n.z,
            q.w,
            q.i,
            q.j,
            q.k,
        ];
        self.truth.push(&row);
    }

    /// An estimate row: position, Euler angles and linear body velocity of the estimate at `t`.
    #[inline]
    pub(crate) fn record_estimate(&mut self, t: f64, est: &NavEstimate) {
        let e = euler_from_quat(&est.q);
        let row: [f64; ESTIMATE_COLUMNS.len()] = [
            t,
            est.pos_n.x,
            est.pos_n.y,
            est.pos_n.z,
            e.x,
            e.y,
            e.z,
            est.nu[0],
            est.nu[1],
            est.nu[2],
        ];
        self.estimate.push(&row);
    }

    /// A covariance row: the standard deviations of the estimated states at `t`.
    #[inline]
    pub(crate) fn record_covariance(&mut self, t: f64, std: &[f64; COVARIANCE_COLUMNS.len() - 1]) {
        let mut row = [0.0f64; COVARIANCE_COLUMNS.len()];
        row[0] = t;
        row[1..].copy_from_slice(std);
        self.covariance.push(&row);
    }

    /// A reference row: the reference point `point` and heading `psi` at `t`.
    #[inline]
    pub(crate) fn record_reference(&mut self, t: f64, point: &Vec3, psi: f64) {
        let row: [f64; REFERENCE_COLUMNS.len()] = [t, point.x, point.y, point.z, psi];
        self.reference.push(&row);
    }

    /// A control row at `t`: the latest command `c`, and the generalised force `tau` and `trim`
    /// the actuators apply at `t` (the row's time is the step's, also without a planner, whose
    /// command stays the zero command of t = 0).
    #[inline]
    pub(crate) fn record_control(&mut self, t: f64, c: &ControlRecord, tau: &Vec6, trim: &Trim) {
        let row: [f64; CONTROL_COLUMNS.len()] = [
            t,
            c.thrust[0],
            c.thrust[1],
            c.thrust[2],
            c.buoyancy,
            c.mass_x,
            c.u_d,
            c.theta_d,
            c.psi_d,
            c.cross_track,
            c.vertical_error,
            tau[0],
            tau[1],
            tau[2],
            tau[3],
            tau[4],
            tau[5],
            trim.delta_buoyancy_n,
            trim.mass_x_m,
        ];
        self.control.push(&row);
    }

    /// An IMU sample: specific force `f` (m/s^2) and angular rate `w` (rad/s) at `t`.
    #[inline]
    pub(crate) fn record_imu(&mut self, t: f64, f: &Vec3, w: &Vec3) {
        let row: [f64; IMU_COLUMNS.len()] = [t, f.x, f.y, f.z, w.x, w.y, w.z];
        self.imu.push(&row);
    }

    /// A magnetometer sample (T) at `t`.
    #[inline]
    pub(crate) fn record_mag(&mut self, t: f64, m: &Vec3) {
        let row: [f64; MAG_COLUMNS.len()] = [t, m.x, m.y, m.z];
        self.mag.push(&row);
    }

    /// A pressure sample (Pa) at `t`.
    #[inline]
    pub(crate) fn record_depth(&mut self, t: f64, pressure: f64) {
        let row: [f64; DEPTH_COLUMNS.len()] = [t, pressure];
        self.depth.push(&row);
    }

    /// The NIS of the updates at `t` (a row only if there was one).
    #[inline]
    pub(crate) fn record_nis(&mut self, t: f64, nis: &StepNis) {
        if nis.iter().all(|v| v.is_nan()) {
            return;
        }
        let mut row = [t; NIS_COLUMNS.len()];
        row[1..].copy_from_slice(nis);
        self.nis.push(&row);
    }

    /// A NEES sample at `t`.
    #[inline]
    pub(crate) fn record_nees(&mut self, t: f64, e: &Nees) {
        let row: [f64; NEES_COLUMNS.len()] = [t, e.full, e.dim as f64, e.pos, e.vel, e.att];
        self.nees.push(&row);
    }

    /// A USBL fix (NED, m) that arrived at `t`.
    #[inline]
    pub(crate) fn record_usbl(&mut self, t: f64, fix: &Vec3) {
        let row: [f64; USBL_COLUMNS.len()] = [t, fix.x, fix.y, fix.z];
        self.usbl.push(&row);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_column_has_a_unit() {
        let log = RunLog::default();
        for (name, t) in log.tables() {
            assert_eq!(t.columns.len(), t.units.len(), "{name}");
            assert_eq!(t.columns[0], "t", "{name}");
            assert_eq!(t.units[0], "s", "{name}");
            assert!(t.units.iter().all(|u| !u.is_empty()), "{name}");
        }
        // The estimate table is the truth table's first ten columns, units included.
        assert_eq!(&TRUTH_TABLE[..ESTIMATE_TABLE.len()], &ESTIMATE_TABLE[..]);
        assert_eq!(TRUTH_COLUMNS[TRUTH_COLUMNS.len() - 5], "current_d");
        assert_eq!(
            &TRUTH_COLUMNS[TRUTH_COLUMNS.len() - 4..],
            ["qw", "qx", "qy", "qz"]
        );
        // one NIS column per sensor, in the order of NIS_SENSORS
        let sensors: Vec<&str> = crate::nav::NIS_SENSORS.iter().map(|s| s.0).collect();
        assert_eq!(&NIS_COLUMNS[1..], &sensors[..]);
    }
}
