//! Geomagnetic field at Neumayer III (70.67 S, 8.27 W), the paper's first mission site, from the
//! World Magnetic Model, NED (the paper gives no numbers; docs/models.md §3.2 "Magnetic field"):
//! [17983.6, -4755.4, -32898.3] nT, |B| = 37.8 uT, inclination -60.5 deg, declination -14.8 deg.
//! Assumed constant over the mission area.

use crate::error::{check_range, Result};
use crate::math::Vec3;
use serde::{Deserialize, Serialize};

/// Earth magnetic field in NED, tesla.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct MagneticFieldParams {
    /// Field vector m_n (north, east, down), T.
    #[schemars(extend("x-unit" = "T", "x-constraint" = "not all zero"), inner(range(min = -1e-3, max = 1e-3)))]
    pub field_n: [f64; 3],
}

impl Default for MagneticFieldParams {
    fn default() -> Self {
        Self {
            field_n: [17983.6e-9, -4755.4e-9, -32898.3e-9],
        }
    }
}

impl MagneticFieldParams {
    /// Validate: finite components within +-1 mT, non-zero magnitude.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        for (i, c) in self.field_n.iter().enumerate() {
            check_range(&format!("{prefix}.field_n[{i}]"), *c, -1e-3, 1e-3)?;
        }
        if self.field().norm() == 0.0 {
            return Err(crate::error::NanoauvError::param(
                format!("{prefix}.field_n"),
                "must be non-zero",
            ));
        }
        Ok(())
    }

    /// Field as a vector, T.
    pub fn field(&self) -> Vec3 {
        Vec3::new(self.field_n[0], self.field_n[1], self.field_n[2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neumayer_field_geometry() {
        let p = MagneticFieldParams::default();
        p.validate("mag").unwrap();
        let b = p.field();
        assert!((b.norm() - 37.8e-6).abs() < 0.05e-6);
        let incl = (b.z / (b.x * b.x + b.y * b.y).sqrt()).atan().to_degrees();
        let decl = b.y.atan2(b.x).to_degrees();
        assert!((incl + 60.5).abs() < 0.1, "{incl}");
        assert!((decl + 14.8).abs() < 0.1, "{decl}");
    }
}
