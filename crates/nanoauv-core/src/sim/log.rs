//! Recorded time series of a run (row-major tables with named columns).
//!
//! Each table's column list and the `RunLog::record_*` method that writes its rows sit together
//! here; a row is a fixed-size array of the column list's length, so a row that does not match
//! its columns does not compile.

use crate::math::{euler_from_quat, Vec3};
use crate::nav::NavEstimate;
use crate::vehicle::RigidBodyState;

/// A table of `f64` rows with named columns, stored row-major.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// Column names.
    pub columns: &'static [&'static str],
    /// Row-major data, `rows() * columns.len()` values.
    pub data: Vec<f64>,
}

impl Table {
    /// An empty table with the given columns.
    pub fn new(columns: &'static [&'static str]) -> Self {
        Table {
            columns,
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

/// Column names of the truth table.
pub const TRUTH_COLUMNS: &[&str] = &[
    "t",
    "n",
    "e",
    "d",
    "phi",
    "theta",
    "psi",
    "u",
    "v",
    "w",
    "p",
    "q",
    "r",
    "current_n",
    "current_e",
    "current_d",
];
/// Column names of the estimate table (the truth table's first ten).
pub const ESTIMATE_COLUMNS: &[&str] = &["t", "n", "e", "d", "phi", "theta", "psi", "u", "v", "w"];
/// Column names of the reference table: closest point of the planned path to the true position.
pub const REFERENCE_COLUMNS: &[&str] = &["t", "n", "e", "d", "psi"];
/// Column names of the IMU table.
pub const IMU_COLUMNS: &[&str] = &["t", "fx", "fy", "fz", "wx", "wy", "wz"];
/// Column names of the magnetometer table (tesla).
pub const MAG_COLUMNS: &[&str] = &["t", "mx", "my", "mz"];
/// Column names of the pressure table (Pa).
pub const DEPTH_COLUMNS: &[&str] = &["t", "pressure"];
/// Column names of the USBL table (fixes that arrived, NED m).
pub const USBL_COLUMNS: &[&str] = &["t", "n", "e", "d"];
/// Column names of the control table: actuator commands and the guidance references.
pub const CONTROL_COLUMNS: &[&str] = &[
    "t",
    "thrust_port",
    "thrust_starboard",
    "thrust_vertical",
    "buoyancy",
    "mass_x",
    "u_d",
    "theta_d",
    "psi_d",
    "cross_track",
    "vertical_error",
];
/// Column names of the covariance table: standard deviation of every estimated state.
pub const COVARIANCE_COLUMNS: &[&str] = &[
    "t",
    "std_n",
    "std_e",
    "std_d",
    "std_phi",
    "std_theta",
    "std_psi",
    "std_u",
    "std_v",
    "std_w",
    "std_p",
    "std_q",
    "std_r",
];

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
}

impl Default for RunLog {
    fn default() -> Self {
        RunLog {
            truth: Table::new(TRUTH_COLUMNS),
            reference: Table::new(REFERENCE_COLUMNS),
            imu: Table::new(IMU_COLUMNS),
            mag: Table::new(MAG_COLUMNS),
            depth: Table::new(DEPTH_COLUMNS),
            usbl: Table::new(USBL_COLUMNS),
            control: Table::new(CONTROL_COLUMNS),
            estimate: Table::new(ESTIMATE_COLUMNS),
            covariance: Table::new(COVARIANCE_COLUMNS),
        }
    }
}

impl RunLog {
    /// Every table with its name, in the order the Python package lists them.
    pub fn tables(&self) -> [(&'static str, &Table); 9] {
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

    /// A control row.
    #[inline]
    pub(crate) fn record_control(&mut self, c: &ControlRecord) {
        let row: [f64; CONTROL_COLUMNS.len()] = [
            c.t,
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

    /// A USBL fix (NED, m) that arrived at `t`.
    #[inline]
    pub(crate) fn record_usbl(&mut self, t: f64, fix: &Vec3) {
        let row: [f64; USBL_COLUMNS.len()] = [t, fix.x, fix.y, fix.z];
        self.usbl.push(&row);
    }
}
