//! SINS measurement updates: the magnetometer (paper `eq:magnetometer_meas_model`,
//! `h = C_n^b m_n`, tesla) on the attitude block, and the depth and USBL updates shared with
//! every filter ([`crate::nav::aiding`]).

use super::state::I_ATT;
use super::SinsUkf;
use crate::math::Vec3;
use crate::nav::estimate::Divergence;
use crate::nav::ukf::sub_residual;

impl SinsUkf {
    /// Magnetometer update (paper `eq:magnetometer_meas_model`): `m_b` in tesla, body frame.
    /// Returns the innovation.
    pub fn update_mag(&mut self, m_b: &Vec3) -> std::result::Result<Vec3, Divergence> {
        let field = self.field_n;
        // h depends only on the attitude block (tangent rows 3..6)
        self.ukf.update_block::<3, 3>(
            I_ATT,
            |x| x.q.inverse_transform_vector(&field),
            m_b,
            &self.r_mag,
            sub_residual,
        )
    }

    /// Depth update (the paper's unlabelled depth measurement model, Sec. Navigation Filter):
    /// absolute pressure `p_pa` (Pa), `h = k_p d + p0` with `d` the NED down position. Returns
    /// the innovation (Pa). Shared with every filter: [`PositionAiding::update_depth`](crate::nav::PositionAiding::update_depth).
    pub fn update_depth(&mut self, p_pa: f64) -> std::result::Result<f64, Divergence> {
        self.aiding.update_depth(&mut self.ukf, p_pa)
    }

    /// USBL update (paper `eq:usbl_simulation`): NED fix `fix_n` (m), `h = eta1`,
    /// `R = (usbl_std_m * accuracy_m)^2 I` where `accuracy_m` is the range-dependent fix
    /// accuracy (e.g. `UsblModel::predicted_fix_std(range)`). Returns the innovation (m).
    /// Shared with every filter: [`PositionAiding::update_usbl`](crate::nav::PositionAiding::update_usbl) (this filter accepts an
    /// accuracy `<= 0`, see `PositionAiding::usbl_refuses_nonpositive_accuracy`).
    pub fn update_usbl(
        &mut self,
        fix_n: &Vec3,
        accuracy_m: f64,
    ) -> std::result::Result<Vec3, Divergence> {
        self.aiding.update_usbl(&mut self.ukf, fix_n, accuracy_m)
    }
}
