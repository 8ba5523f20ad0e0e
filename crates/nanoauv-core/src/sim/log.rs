//! Recorded time series of a run (row-major tables with named columns).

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
