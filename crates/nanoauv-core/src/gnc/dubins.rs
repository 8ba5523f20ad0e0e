//! Dubins shortest paths in the horizontal NED plane (Dubins 1957; closed forms of
//! Shkel & Lumelsky 2001, "Classification of the Dubins set").
//!
//! Conventions: a [`Pose2`] is (north, east, heading psi) with psi measured clockwise from north
//! (NED yaw). `L` is a turn to port (psi decreasing, curvature `-1/R`), `R` a turn to starboard
//! (psi increasing, curvature `+1/R`), `S` a straight segment. The closed forms are evaluated in a
//! right-handed mathematical frame `x = n, y = -e, theta = -psi` in which `L` is counter-clockwise.
//!
//! Cross-track sign: `+` = the point lies to the RIGHT (starboard side) of the path tangent.

use crate::error::{NanoauvError, Result};
use crate::math::wrap_pi;
use std::f64::consts::{PI, TAU};
use std::fmt;

/// Planar pose in NED: north `n` [m], east `e` [m], heading `psi` [rad] (clockwise from north).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pose2 {
    pub n: f64,
    pub e: f64,
    pub psi: f64,
}

impl Pose2 {
    pub fn new(n: f64, e: f64, psi: f64) -> Self {
        Pose2 { n, e, psi }
    }
    fn is_finite(&self) -> bool {
        self.n.is_finite() && self.e.is_finite() && self.psi.is_finite()
    }
}

/// The six Dubins words (L = port turn, R = starboard turn, S = straight).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum DubinsWord {
    LSL,
    LSR,
    RSL,
    RSR,
    RLR,
    LRL,
}

impl DubinsWord {
    /// All six words.
    pub const ALL: [DubinsWord; 6] = [
        DubinsWord::LSL,
        DubinsWord::LSR,
        DubinsWord::RSL,
        DubinsWord::RSR,
        DubinsWord::RLR,
        DubinsWord::LRL,
    ];

    /// Curvature sign of the three segments (-1 = L, 0 = S, +1 = R) in NED.
    fn signs(self) -> [f64; 3] {
        match self {
            DubinsWord::LSL => [-1.0, 0.0, -1.0],
            DubinsWord::LSR => [-1.0, 0.0, 1.0],
            DubinsWord::RSL => [1.0, 0.0, -1.0],
            DubinsWord::RSR => [1.0, 0.0, 1.0],
            DubinsWord::RLR => [1.0, -1.0, 1.0],
            DubinsWord::LRL => [-1.0, 1.0, -1.0],
        }
    }
}

impl fmt::Display for DubinsWord {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            DubinsWord::LSL => "LSL",
            DubinsWord::LSR => "LSR",
            DubinsWord::RSL => "RSL",
            DubinsWord::RSR => "RSR",
            DubinsWord::RLR => "RLR",
            DubinsWord::LRL => "LRL",
        };
        f.write_str(s)
    }
}

/// Result of projecting a point onto a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Along-path arc length of the closest point [m], in `[0, length]`.
    pub s: f64,
    /// Signed lateral offset of the point from the path tangent at `s` [m];
    /// `+` = point is to the right (starboard side) of the path.
    pub cross_track: f64,
    /// Path tangent angle at `s` (NED heading, wrapped to [-pi, pi)) [rad].
    pub path_angle: f64,
}

/// A Dubins path: three segments of curvature `sign_i / R` and length `len_i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DubinsPath {
    start: Pose2,
    goal: Pose2,
    radius: f64,
    word: DubinsWord,
    /// Curvatures of the three segments [1/m] (NED: + = starboard).
    kappa: [f64; 3],
    /// Segment lengths [m].
    seg_len: [f64; 3],
    /// Start poses of the three segments.
    seg_start: [Pose2; 3],
    /// Arc length at the start of each segment.
    seg_s0: [f64; 3],
    length: f64,
}

#[inline]
fn mod2pi(x: f64) -> f64 {
    let r = x.rem_euclid(TAU);
    // Snap round-off just below 2 pi to 0 (avoids spurious full loops).
    if TAU - r < 1e-10 {
        0.0
    } else {
        r
    }
}

/// Normalised segment parameters (t, p, q) of one word, Shkel & Lumelsky 2001 / Walker's
/// dubins.c, in the math frame (CCW = L) with d = D/R, alpha, beta relative to the line angle.
fn word_params(word: DubinsWord, d: f64, a: f64, b: f64) -> Option<[f64; 3]> {
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    let c_ab = (a - b).cos();
    match word {
        DubinsWord::LSL => {
            let tmp0 = d + sa - sb;
            let p_sq = 2.0 + d * d - 2.0 * c_ab + 2.0 * d * (sa - sb);
            if p_sq < 0.0 {
                return None;
            }
            let tmp1 = (cb - ca).atan2(tmp0);
            Some([mod2pi(tmp1 - a), p_sq.sqrt(), mod2pi(b - tmp1)])
        }
        DubinsWord::RSR => {
            let tmp0 = d - sa + sb;
            let p_sq = 2.0 + d * d - 2.0 * c_ab + 2.0 * d * (sb - sa);
            if p_sq < 0.0 {
                return None;
            }
            let tmp1 = (ca - cb).atan2(tmp0);
            Some([mod2pi(a - tmp1), p_sq.sqrt(), mod2pi(tmp1 - b)])
        }
        DubinsWord::LSR => {
            let p_sq = -2.0 + d * d + 2.0 * c_ab + 2.0 * d * (sa + sb);
            if p_sq < 0.0 {
                return None;
            }
            let p = p_sq.sqrt();
            let tmp0 = (-ca - cb).atan2(d + sa + sb) - (-2.0f64).atan2(p);
            Some([mod2pi(tmp0 - a), p, mod2pi(tmp0 - mod2pi(b))])
        }
        DubinsWord::RSL => {
            let p_sq = -2.0 + d * d + 2.0 * c_ab - 2.0 * d * (sa + sb);
            if p_sq < 0.0 {
                return None;
            }
            let p = p_sq.sqrt();
            let tmp0 = (ca + cb).atan2(d - sa - sb) - 2.0f64.atan2(p);
            Some([mod2pi(a - tmp0), p, mod2pi(b - tmp0)])
        }
        DubinsWord::RLR => {
            let tmp0 = (6.0 - d * d + 2.0 * c_ab + 2.0 * d * (sa - sb)) / 8.0;
            if tmp0.abs() > 1.0 {
                return None;
            }
            let phi = (ca - cb).atan2(d - sa + sb);
            let p = mod2pi(TAU - tmp0.acos());
            let t = mod2pi(a - phi + mod2pi(p / 2.0));
            Some([t, p, mod2pi(a - b - t + mod2pi(p))])
        }
        DubinsWord::LRL => {
            let tmp0 = (6.0 - d * d + 2.0 * c_ab + 2.0 * d * (sb - sa)) / 8.0;
            if tmp0.abs() > 1.0 {
                return None;
            }
            let phi = (ca - cb).atan2(d + sa - sb);
            let p = mod2pi(TAU - tmp0.acos());
            let t = mod2pi(-a - phi + p / 2.0);
            Some([t, p, mod2pi(mod2pi(b) - a - t + mod2pi(p))])
        }
    }
}

/// Propagate a pose along a constant-curvature segment of length `s` (exact; NED).
#[inline]
fn advance(p: &Pose2, kappa: f64, s: f64) -> Pose2 {
    let (s0, c0) = p.psi.sin_cos();
    if kappa == 0.0 {
        Pose2::new(p.n + c0 * s, p.e + s0 * s, p.psi)
    } else {
        let psi = p.psi + kappa * s;
        let (s1, c1) = psi.sin_cos();
        Pose2::new(p.n + (s1 - s0) / kappa, p.e - (c1 - c0) / kappa, psi)
    }
}

fn check_inputs(start: &Pose2, goal: &Pose2, radius: f64) -> Result<()> {
    if !radius.is_finite() || radius <= 0.0 {
        return Err(NanoauvError::param(
            "dubins.radius",
            format!("must be finite and > 0, got {radius}"),
        ));
    }
    if !start.is_finite() {
        return Err(NanoauvError::param("dubins.start", "pose must be finite"));
    }
    if !goal.is_finite() {
        return Err(NanoauvError::param("dubins.goal", "pose must be finite"));
    }
    Ok(())
}

impl DubinsPath {
    /// Shortest of the six Dubins words from `start` to `goal` with minimum turning radius
    /// `radius` [m]. Errors for `radius <= 0` or non-finite input.
    pub fn shortest(start: Pose2, goal: Pose2, radius: f64) -> Result<DubinsPath> {
        check_inputs(&start, &goal, radius)?;
        let mut best: Option<DubinsPath> = None;
        for w in DubinsWord::ALL {
            if let Some(p) = Self::build(start, goal, radius, w) {
                if best.is_none_or(|b| p.length < b.length) {
                    best = Some(p);
                }
            }
        }
        // LSL/RSR always exist, so `best` is Some for finite input.
        best.ok_or_else(|| NanoauvError::param("dubins", "no Dubins word exists"))
    }

    /// Path of a given word, `None` if the word does not exist for this configuration (or the
    /// input is invalid).
    pub fn with_word(
        start: Pose2,
        goal: Pose2,
        radius: f64,
        word: DubinsWord,
    ) -> Option<DubinsPath> {
        check_inputs(&start, &goal, radius).ok()?;
        Self::build(start, goal, radius, word)
    }

    fn build(start: Pose2, goal: Pose2, radius: f64, word: DubinsWord) -> Option<DubinsPath> {
        // Math frame: x = n, y = -e, theta = -psi.
        let dx = goal.n - start.n;
        let dy = -(goal.e - start.e);
        let d = (dx * dx + dy * dy).sqrt() / radius;
        let th = if d > 0.0 { mod2pi(dy.atan2(dx)) } else { 0.0 };
        let a = mod2pi(-start.psi - th);
        let b = mod2pi(-goal.psi - th);
        let tpq = word_params(word, d, a, b)?;
        let signs = word.signs();
        let mut kappa = [0.0; 3];
        let mut seg_len = [0.0; 3];
        let mut seg_start = [start; 3];
        let mut seg_s0 = [0.0; 3];
        let mut pose = start;
        let mut s = 0.0;
        for i in 0..3 {
            kappa[i] = signs[i] / radius;
            seg_len[i] = tpq[i] * radius;
            seg_start[i] = pose;
            seg_s0[i] = s;
            pose = advance(&pose, kappa[i], seg_len[i]);
            s += seg_len[i];
        }
        if !s.is_finite() {
            return None;
        }
        Some(DubinsPath {
            start,
            goal,
            radius,
            word,
            kappa,
            seg_len,
            seg_start,
            seg_s0,
            length: s,
        })
    }

    /// Total length [m].
    pub fn length(&self) -> f64 {
        self.length
    }
    /// The word of this path.
    pub fn word(&self) -> DubinsWord {
        self.word
    }
    /// Turning radius [m].
    pub fn radius(&self) -> f64 {
        self.radius
    }
    /// Start pose.
    pub fn start(&self) -> Pose2 {
        self.start
    }
    /// Goal pose (as requested).
    pub fn goal(&self) -> Pose2 {
        self.goal
    }
    /// Segment lengths [m].
    pub fn segment_lengths(&self) -> [f64; 3] {
        self.seg_len
    }

    #[inline]
    fn segment_of(&self, s: f64) -> usize {
        if s < self.seg_s0[1] {
            0
        } else if s < self.seg_s0[2] {
            1
        } else {
            2
        }
    }

    /// Pose at arc length `s` (clamped to `[0, length]`); heading is not wrapped (continuous).
    pub fn pose_at(&self, s: f64) -> Pose2 {
        let s = s.clamp(0.0, self.length);
        let i = self.segment_of(s);
        advance(&self.seg_start[i], self.kappa[i], s - self.seg_s0[i])
    }

    /// Curvature at arc length `s` [1/m] (+ = starboard turn, NED heading rate per metre).
    pub fn curvature_at(&self, s: f64) -> f64 {
        self.kappa[self.segment_of(s.clamp(0.0, self.length))]
    }

    /// Closest point on segment `i`, restricted to the arc-length window `[lo, hi]`:
    /// returns (s, squared distance), or None if the window misses the segment.
    fn closest_on_segment(
        &self,
        i: usize,
        n: f64,
        e: f64,
        lo: f64,
        hi: f64,
        hint: f64,
    ) -> Option<(f64, f64)> {
        let a = self.seg_s0[i].max(lo);
        let b = (self.seg_s0[i] + self.seg_len[i]).min(hi);
        if a > b {
            return None;
        }
        let p0 = &self.seg_start[i];
        let k = self.kappa[i];
        let s0 = self.seg_s0[i];
        let d2 = |s: f64| {
            let p = advance(p0, k, s - s0);
            (p.n - n).powi(2) + (p.e - e).powi(2)
        };
        let mut best = (a, d2(a));
        let consider = |s: f64, best: &mut (f64, f64)| {
            let d = d2(s);
            if d < best.1 - 1e-12
                || (d <= best.1 + 1e-12 && (s - hint).abs() < (best.0 - hint).abs())
            {
                *best = (s, d);
            }
        };
        consider(b, &mut best);
        if k == 0.0 {
            let (sp, cp) = p0.psi.sin_cos();
            let t = (n - p0.n) * cp + (e - p0.e) * sp;
            let s = (s0 + t).clamp(a, b);
            consider(s, &mut best);
        } else {
            let r = 1.0 / k.abs();
            let (sp, cp) = p0.psi.sin_cos();
            // Centre: to starboard for k > 0, to port for k < 0; right normal = (-sin, cos).
            let sg = k.signum();
            let cn = p0.n - sg * r * sp;
            let ce = p0.e + sg * r * cp;
            let wn = n - cn;
            let we = e - ce;
            if wn * wn + we * we > 1e-18 {
                // Radial direction from the centre: starboard turn (sin psi, -cos psi),
                // port turn (-sin psi, cos psi).
                let psi = if sg > 0.0 {
                    wn.atan2(-we)
                } else {
                    (-wn).atan2(we)
                };
                let dpsi = (sg * (psi - p0.psi)).rem_euclid(TAU);
                // Candidates sigma + 2 pi k r inside [a, b].
                let mut s = s0 + dpsi * r;
                let period = TAU * r;
                while s > b {
                    s -= period;
                }
                while s + period <= b {
                    s += period;
                }
                let mut c = s;
                while c >= a - 1e-12 {
                    if c <= b {
                        consider(c.clamp(a, b), &mut best);
                    }
                    c -= period;
                }
            }
        }
        Some(best)
    }

    fn projection_at(&self, n: f64, e: f64, s: f64) -> Projection {
        let p = self.pose_at(s);
        let (sp, cp) = p.psi.sin_cos();
        let cross = -(n - p.n) * sp + (e - p.e) * cp;
        Projection {
            s,
            cross_track: cross,
            path_angle: wrap_pi(p.psi),
        }
    }

    /// Project the point (n, e) onto the path, searching the arc-length window
    /// `[s_hint - pi R / 2, s_hint + pi R / 2]` (analytic per segment, O(1), continuous while the
    /// point moves less than the window per call). Cross-track `+` = right of the path.
    pub fn project(&self, n: f64, e: f64, s_hint: f64) -> Projection {
        let w = 0.5 * PI * self.radius;
        let hint = if s_hint.is_finite() {
            s_hint.clamp(0.0, self.length)
        } else {
            0.0
        };
        self.project_window(n, e, hint, hint - w, hint + w)
    }

    /// Global projection (closest point over the whole path, ties broken towards `s_hint`).
    pub fn project_global(&self, n: f64, e: f64, s_hint: f64) -> Projection {
        let hint = if s_hint.is_finite() {
            s_hint.clamp(0.0, self.length)
        } else {
            0.0
        };
        self.project_window(n, e, hint, f64::NEG_INFINITY, f64::INFINITY)
    }

    fn project_window(&self, n: f64, e: f64, hint: f64, lo: f64, hi: f64) -> Projection {
        let lo = lo.max(0.0);
        let hi = hi.min(self.length);
        let mut best: Option<(f64, f64)> = None;
        for i in 0..3 {
            if let Some(c) = self.closest_on_segment(i, n, e, lo, hi, hint) {
                let better = match best {
                    None => true,
                    Some(b) => {
                        c.1 < b.1 - 1e-12
                            || (c.1 <= b.1 + 1e-12 && (c.0 - hint).abs() < (b.0 - hint).abs())
                    }
                };
                if better {
                    best = Some(c);
                }
            }
        }
        let s = best.map_or(hint, |b| b.0);
        self.projection_at(n, e, s)
    }

    /// [`DubinsPath::sample`] with `step` checked (finite and > 0 m; the error names `step`).
    pub fn sample_checked(&self, step: f64) -> Result<Vec<Pose2>> {
        crate::error::check_positive("step", step)?;
        Ok(self.sample(step))
    }

    /// Poses sampled every `step` metres from 0 to `length` (end included). Allocates.
    pub fn sample(&self, step: f64) -> Vec<Pose2> {
        let step = if step.is_finite() && step > 0.0 {
            step
        } else {
            self.length.max(1e-9)
        };
        let k = (self.length / step).ceil() as usize;
        let mut v = Vec::with_capacity(k + 1);
        for i in 0..k {
            v.push(self.pose_at(i as f64 * step));
        }
        v.push(self.pose_at(self.length));
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn pose_strategy() -> impl Strategy<Value = Pose2> {
        (-50.0f64..50.0, -50.0f64..50.0, -PI..PI).prop_map(|(n, e, p)| Pose2::new(n, e, p))
    }

    #[test]
    fn errors_on_bad_input() {
        let a = Pose2::new(0.0, 0.0, 0.0);
        assert!(DubinsPath::shortest(a, a, 0.0).is_err());
        assert!(DubinsPath::shortest(a, a, -1.0).is_err());
        assert!(DubinsPath::shortest(a, Pose2::new(f64::NAN, 0.0, 0.0), 1.0).is_err());
        assert!(DubinsPath::shortest(a, a, f64::INFINITY).is_err());
    }

    #[test]
    fn straight_line_and_display() {
        let p = DubinsPath::shortest(Pose2::new(0.0, 0.0, 0.0), Pose2::new(10.0, 0.0, 0.0), 2.0)
            .unwrap();
        assert!((p.length() - 10.0).abs() < 1e-9);
        assert!(
            p.word() == DubinsWord::LSL
                || p.word() == DubinsWord::RSR
                || p.word() == DubinsWord::LSR
                || p.word() == DubinsWord::RSL
        );
        assert_eq!(format!("{}", DubinsWord::LSR), "LSR");
        // Heading east: starboard turn of 90 deg then straight.
        let q = DubinsPath::shortest(
            Pose2::new(0.0, 0.0, 0.0),
            Pose2::new(5.0, 10.0, PI / 2.0),
            5.0,
        )
        .unwrap();
        assert_eq!(q.word().to_string().chars().next(), Some('R'));
        assert!(
            (q.length() - (PI / 2.0 * 5.0 + 5.0)).abs() < 1e-9,
            "{}",
            q.length()
        );
        assert!((q.curvature_at(1.0) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn projection_unique_case() {
        // Straight north 20 m then starboard quarter circle R = 5.
        let p = DubinsPath::shortest(
            Pose2::new(0.0, 0.0, 0.0),
            Pose2::new(25.0, 5.0, PI / 2.0),
            5.0,
        )
        .unwrap();
        assert!((p.length() - (20.0 + 2.5 * PI)).abs() < 1e-9);
        let pr = p.project(10.0, 1.5, 9.0);
        assert!((pr.s - 10.0).abs() < 1e-9 && (pr.cross_track - 1.5).abs() < 1e-9);
        let pr = p.project(10.0, -2.0, 11.0);
        assert!((pr.s - 10.0).abs() < 1e-9 && (pr.cross_track + 2.0).abs() < 1e-9);
        // Inside the arc: centre (20, 5), point at 45 deg, radius 3 -> 2 m to starboard.
        let a = PI / 4.0;
        let (n, e) = (20.0 + 3.0 * a.sin(), 5.0 - 3.0 * a.cos());
        let pr = p.project(n, e, 23.0);
        assert!((pr.s - (20.0 + 5.0 * a)).abs() < 1e-9, "{pr:?}");
        assert!((pr.cross_track - 2.0).abs() < 1e-9, "{pr:?}");
        assert!((pr.path_angle - a).abs() < 1e-9);
    }

    #[test]
    fn sample_includes_ends() {
        let p = DubinsPath::shortest(Pose2::new(0.0, 0.0, 0.3), Pose2::new(-7.0, 3.0, 2.0), 2.0)
            .unwrap();
        let v = p.sample(0.1);
        assert_eq!(v.first().copied(), Some(p.pose_at(0.0)));
        let last = v.last().unwrap();
        assert!((last.n + 7.0).abs() < 1e-6 && (last.e - 3.0).abs() < 1e-6);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]

        #[test]
        fn shortest_is_min_and_words_reach_goal(a in pose_strategy(), b in pose_strategy(), r in 0.5f64..20.0) {
            let best = DubinsPath::shortest(a, b, r).unwrap();
            let mut min = f64::INFINITY;
            let mut n_exist = 0;
            for w in DubinsWord::ALL {
                if let Some(p) = DubinsPath::with_word(a, b, r, w) {
                    n_exist += 1;
                    min = min.min(p.length());
                    let end = p.pose_at(p.length());
                    prop_assert!((end.n - b.n).abs() < 1e-6 && (end.e - b.e).abs() < 1e-6,
                        "{w}: end {end:?} goal {b:?}");
                    prop_assert!(wrap_pi(end.psi - b.psi).abs() < 1e-6, "{w}: heading {} vs {}", end.psi, b.psi);
                    let st = p.pose_at(0.0);
                    prop_assert!(st == a);
                    let sl = p.segment_lengths();
                    for (i, l) in sl.iter().enumerate() {
                        prop_assert!(*l >= 0.0);
                        if i != 1 || matches!(w, DubinsWord::RLR | DubinsWord::LRL) {
                            prop_assert!(*l <= TAU * r + 1e-9);
                        }
                    }
                }
            }
            prop_assert!(n_exist >= 2);
            prop_assert!((best.length() - min).abs() < 1e-12);
            // A Dubins path is never shorter than the Euclidean distance.
            let dist = ((a.n - b.n).powi(2) + (a.e - b.e).powi(2)).sqrt();
            prop_assert!(best.length() >= dist - 1e-9);
        }

        #[test]
        fn pose_at_continuous(a in pose_strategy(), b in pose_strategy(), r in 0.5f64..10.0) {
            let p = DubinsPath::shortest(a, b, r).unwrap();
            let step = 0.01;
            let mut prev = p.pose_at(0.0);
            let mut s = step;
            while s <= p.length() {
                let q = p.pose_at(s);
                let jump = ((q.n - prev.n).powi(2) + (q.e - prev.e).powi(2)).sqrt();
                prop_assert!(jump < step * 1.0001, "jump {jump} at {s}");
                prop_assert!((q.psi - prev.psi).abs() <= step / r * 1.0001 + 1e-12);
                prev = q;
                s += step;
            }
        }

        #[test]
        fn projection_lateral_offset(a in pose_strategy(), b in pose_strategy(), r in 1.0f64..10.0,
                                     frac in 0.0f64..1.0, hfrac in -0.9f64..0.9) {
            let p = DubinsPath::shortest(a, b, r).unwrap();
            prop_assume!(p.length() > 1e-3);
            let s = frac * p.length();
            let h = hfrac * r;
            let q = p.pose_at(s);
            let (n, e) = (q.n - h * q.psi.sin(), q.e + h * q.psi.cos());
            let pr = p.project(n, e, s);
            let c = p.pose_at(pr.s);
            let d = ((c.n - n).powi(2) + (c.e - e).powi(2)).sqrt();
            if (pr.s - s).abs() < 1e-7 {
                prop_assert!((pr.cross_track - h).abs() < 1e-7, "{pr:?} h {h}");
                prop_assert!(wrap_pi(pr.path_angle - q.psi).abs() < 1e-7);
            } else {
                // Only allowed if another part of the path is genuinely closer.
                prop_assert!(d < h.abs() - 1e-9, "s {s} -> {pr:?}, d {d}, h {h}");
            }
            prop_assert!(pr.cross_track.abs() <= d + 1e-9);
        }

        #[test]
        fn projection_continuous_along_offset_track(a in pose_strategy(), b in pose_strategy(), hfrac in -0.5f64..0.5) {
            let r = 5.0;
            let p = DubinsPath::shortest(a, b, r).unwrap();
            let h = hfrac * r;
            let mut hint = 0.0;
            let mut s = 0.0;
            while s <= p.length() {
                let q = p.pose_at(s);
                let pr = p.project(q.n - h * q.psi.sin(), q.e + h * q.psi.cos(), hint);
                prop_assert!((pr.s - hint).abs() < 0.5, "jump {} -> {}", hint, pr.s);
                hint = pr.s;
                s += 0.05;
            }
        }
    }

    #[test]
    fn sample_checked_names_the_step() {
        let p = DubinsPath::shortest(
            Pose2 {
                n: 0.0,
                e: 0.0,
                psi: 0.0,
            },
            Pose2 {
                n: 20.0,
                e: 0.0,
                psi: 0.0,
            },
            5.0,
        )
        .unwrap();
        assert_eq!(p.sample_checked(1.0).unwrap(), p.sample(1.0));
        for bad in [0.0, -1.0, f64::NAN] {
            assert!(p
                .sample_checked(bad)
                .unwrap_err()
                .to_string()
                .contains("`step`"));
        }
    }
}
