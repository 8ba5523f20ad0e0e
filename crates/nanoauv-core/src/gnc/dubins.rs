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

/// A pose on a segment with the sine and cosine of its heading, as [`advance_sc`] gives them.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PoseSc {
    pose: Pose2,
    sin: f64,
    cos: f64,
}

/// A candidate closest point of one segment: arc length `s`, squared distance `d2`, the segment
/// `seg` it was evaluated on and the pose there.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    s: f64,
    d2: f64,
    seg: usize,
    at: PoseSc,
}

/// Margin [m^2] by which a segment's lower bound on the squared distance must exceed a found
/// candidate for [`DubinsPath::project`] to skip the segment (far above the 1e-12 tie tolerance
/// of the comparisons, so a skipped segment could neither win nor tie).
const PRUNE_D2: f64 = 1e-9;

/// A Dubins path: three segments of curvature `sign_i / R` and length `len_i`.
///
/// Besides the segments it caches what every projection would otherwise recompute (the same
/// operations on the same values, so the results are bitwise those of the direct evaluation):
/// the sine and cosine of each segment's start heading, each segment's end pose, and each arc's
/// centre.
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
    /// sin and cos of the start heading of each segment.
    seg_sc: [(f64, f64); 3],
    /// Offset `(s0 + len) - s0` of each segment's end from its start (as a window end at the
    /// segment's end gives it) and the pose there.
    seg_end_ds: [f64; 3],
    seg_end: [PoseSc; 3],
    /// Centre (n, e) of each arc segment (unused for a straight segment).
    seg_centre: [(f64, f64); 3],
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
    advance_sc(p, p.psi.sin_cos(), kappa, s).pose
}

/// [`advance`] with `sc0 = p.psi.sin_cos()` given, also returning the sine and cosine of the
/// end heading (`psi.sin_cos()` of the returned pose).
#[inline]
fn advance_sc(p: &Pose2, sc0: (f64, f64), kappa: f64, s: f64) -> PoseSc {
    let (s0, c0) = sc0;
    if kappa == 0.0 {
        PoseSc {
            pose: Pose2::new(p.n + c0 * s, p.e + s0 * s, p.psi),
            sin: s0,
            cos: c0,
        }
    } else {
        let psi = p.psi + kappa * s;
        let (s1, c1) = if psi.to_bits() == p.psi.to_bits() {
            sc0
        } else {
            psi.sin_cos()
        };
        PoseSc {
            pose: Pose2::new(p.n + (s1 - s0) / kappa, p.e - (c1 - c0) / kappa, psi),
            sin: s1,
            cos: c1,
        }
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
        let seg_sc = seg_start.map(|p| p.psi.sin_cos());
        let seg_end_ds: [f64; 3] = std::array::from_fn(|i| (seg_s0[i] + seg_len[i]) - seg_s0[i]);
        let seg_end =
            std::array::from_fn(|i| advance_sc(&seg_start[i], seg_sc[i], kappa[i], seg_end_ds[i]));
        let seg_centre = std::array::from_fn(|i| {
            if kappa[i] == 0.0 {
                return (0.0, 0.0);
            }
            // Centre: to starboard for k > 0, to port for k < 0; right normal = (-sin, cos).
            let (sp, cp) = seg_sc[i];
            let r = 1.0 / kappa[i].abs();
            let sg = kappa[i].signum();
            (seg_start[i].n - sg * r * sp, seg_start[i].e + sg * r * cp)
        });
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
            seg_sc,
            seg_end_ds,
            seg_end,
            seg_centre,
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

    /// The pose `ds` along segment `i` from its start (`advance` from the segment's start pose,
    /// with the cached sine and cosine and end pose).
    #[inline]
    fn pose_on(&self, i: usize, ds: f64) -> PoseSc {
        if ds.to_bits() == self.seg_end_ds[i].to_bits() {
            return self.seg_end[i];
        }
        advance_sc(&self.seg_start[i], self.seg_sc[i], self.kappa[i], ds)
    }

    /// [`DubinsPath::pose_at`] with the sine and cosine of the heading.
    #[inline]
    fn pose_sc_at(&self, s: f64) -> PoseSc {
        let s = s.clamp(0.0, self.length);
        let i = self.segment_of(s);
        self.pose_on(i, s - self.seg_s0[i])
    }

    /// Pose at arc length `s` (clamped to `[0, length]`); heading is not wrapped (continuous).
    pub fn pose_at(&self, s: f64) -> Pose2 {
        self.pose_sc_at(s).pose
    }

    /// Curvature at arc length `s` [1/m] (+ = starboard turn, NED heading rate per metre).
    pub fn curvature_at(&self, s: f64) -> f64 {
        self.kappa[self.segment_of(s.clamp(0.0, self.length))]
    }

    /// Closest point on segment `i`, restricted to the arc-length window `[lo, hi]`:
    /// the candidate with its squared distance, or None if the window misses the segment.
    fn closest_on_segment(
        &self,
        i: usize,
        n: f64,
        e: f64,
        lo: f64,
        hi: f64,
        hint: f64,
    ) -> Option<Candidate> {
        let a = self.seg_s0[i].max(lo);
        let b = (self.seg_s0[i] + self.seg_len[i]).min(hi);
        if a > b {
            return None;
        }
        let p0 = &self.seg_start[i];
        let k = self.kappa[i];
        let s0 = self.seg_s0[i];
        let candidate = |s: f64| {
            let at = self.pose_on(i, s - s0);
            let d2 = (at.pose.n - n).powi(2) + (at.pose.e - e).powi(2);
            Candidate { s, d2, seg: i, at }
        };
        let mut best = candidate(a);
        let consider = |c: Candidate, best: &mut Candidate| {
            if c.d2 < best.d2 - 1e-12
                || (c.d2 <= best.d2 + 1e-12 && (c.s - hint).abs() < (best.s - hint).abs())
            {
                *best = c;
            }
        };
        consider(candidate(b), &mut best);
        let (sp, cp) = self.seg_sc[i];
        if k == 0.0 {
            let t = (n - p0.n) * cp + (e - p0.e) * sp;
            let s = (s0 + t).clamp(a, b);
            consider(candidate(s), &mut best);
        } else {
            let r = 1.0 / k.abs();
            let sg = k.signum();
            let (cn, ce) = self.seg_centre[i];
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
                        consider(candidate(c.clamp(a, b)), &mut best);
                    }
                    c -= period;
                }
            }
        }
        Some(best)
    }

    /// Whether every point of segment `i` is certainly farther from (n, e) than `d2_bound`
    /// (squared): the distance to the segment's line or circle, less a margin far above the
    /// rounding of the evaluated points, still exceeds it. False for non-finite input.
    #[inline]
    fn certainly_farther(&self, i: usize, n: f64, e: f64, d2_bound: f64) -> bool {
        let p0 = &self.seg_start[i];
        let dist = if self.kappa[i] == 0.0 {
            let (sp, cp) = self.seg_sc[i];
            (-(n - p0.n) * sp + (e - p0.e) * cp).abs()
        } else {
            let (cn, ce) = self.seg_centre[i];
            let (wn, we) = (n - cn, e - ce);
            ((wn * wn + we * we).sqrt() - 1.0 / self.kappa[i].abs()).abs()
        };
        let margin = 1e-6 + 1e-9 * (n.abs() + e.abs() + p0.n.abs() + p0.e.abs() + self.radius);
        let lb = dist - margin;
        lb > 0.0 && lb * lb > d2_bound
    }

    fn projection_at(&self, n: f64, e: f64, s: f64, at: &PoseSc) -> Projection {
        let p = &at.pose;
        let (sp, cp) = (at.sin, at.cos);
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
        self.project_pose(n, e, s_hint).0
    }

    /// [`DubinsPath::project`] and the path pose at the projection ([`DubinsPath::pose_at`] of
    /// its `s`).
    pub(crate) fn project_pose(&self, n: f64, e: f64, s_hint: f64) -> (Projection, Pose2) {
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
        self.project_global_pose(n, e, s_hint).0
    }

    /// [`DubinsPath::project_global`] and the path pose at the projection.
    pub(crate) fn project_global_pose(&self, n: f64, e: f64, s_hint: f64) -> (Projection, Pose2) {
        let hint = if s_hint.is_finite() {
            s_hint.clamp(0.0, self.length)
        } else {
            0.0
        };
        self.project_window(n, e, hint, f64::NEG_INFINITY, f64::INFINITY)
    }

    /// The closest point of the segments in the window `[lo, hi]`, ties (within 1e-12 m^2)
    /// broken towards `hint`, taken over the segments in order. The hint's segment is evaluated
    /// first; a segment whose line or circle is certainly farther than that candidate
    /// ([`DubinsPath::certainly_farther`], by more than [`PRUNE_D2`]) can neither win nor tie
    /// in that comparison and is skipped, which leaves the result bitwise unchanged.
    fn project_window(&self, n: f64, e: f64, hint: f64, lo: f64, hi: f64) -> (Projection, Pose2) {
        let lo = lo.max(0.0);
        let hi = hi.min(self.length);
        let h = self.segment_of(hint);
        let first = self.closest_on_segment(h, n, e, lo, hi, hint);
        let bound = first.map(|c| c.d2 + PRUNE_D2);
        let mut best: Option<Candidate> = None;
        for i in 0..3 {
            let cand = if i == h {
                first
            } else if bound.is_some_and(|u| self.certainly_farther(i, n, e, u)) {
                continue;
            } else {
                self.closest_on_segment(i, n, e, lo, hi, hint)
            };
            if let Some(c) = cand {
                let better = match best {
                    None => true,
                    Some(b) => {
                        c.d2 < b.d2 - 1e-12
                            || (c.d2 <= b.d2 + 1e-12 && (c.s - hint).abs() < (b.s - hint).abs())
                    }
                };
                if better {
                    best = Some(c);
                }
            }
        }
        let s = best.map_or(hint, |b| b.s);
        // The pose at s as `pose_at` evaluates it: the candidate's when it was evaluated on the
        // segment `pose_at` picks.
        let sc = s.clamp(0.0, self.length);
        let j = self.segment_of(sc);
        let at = match best {
            Some(b) if b.seg == j && b.s.to_bits() == sc.to_bits() => b.at,
            _ => self.pose_on(j, sc - self.seg_s0[j]),
        };
        (self.projection_at(n, e, s, &at), at.pose)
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

    /// The projection as it was before the caches and the pruning: every segment evaluated
    /// with fresh trigonometry (`advance`), then `pose_at` of the result.
    fn direct_projection(
        p: &DubinsPath,
        n: f64,
        e: f64,
        hint: f64,
        lo: f64,
        hi: f64,
    ) -> Projection {
        let (lo, hi) = (lo.max(0.0), hi.min(p.length));
        let closest = |i: usize| -> Option<(f64, f64)> {
            let a = p.seg_s0[i].max(lo);
            let b = (p.seg_s0[i] + p.seg_len[i]).min(hi);
            if a > b {
                return None;
            }
            let (p0, k, s0) = (&p.seg_start[i], p.kappa[i], p.seg_s0[i]);
            let d2 = |s: f64| {
                let q = advance(p0, k, s - s0);
                (q.n - n).powi(2) + (q.e - e).powi(2)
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
            let (sp, cp) = p0.psi.sin_cos();
            if k == 0.0 {
                let t = (n - p0.n) * cp + (e - p0.e) * sp;
                consider((s0 + t).clamp(a, b), &mut best);
            } else {
                let (r, sg) = (1.0 / k.abs(), k.signum());
                let (wn, we) = (n - (p0.n - sg * r * sp), e - (p0.e + sg * r * cp));
                if wn * wn + we * we > 1e-18 {
                    let psi = if sg > 0.0 {
                        wn.atan2(-we)
                    } else {
                        (-wn).atan2(we)
                    };
                    let mut s = s0 + (sg * (psi - p0.psi)).rem_euclid(TAU) * r;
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
        };
        let mut best: Option<(f64, f64)> = None;
        for i in 0..3 {
            if let Some(c) = closest(i) {
                let better = best.is_none_or(|b| {
                    c.1 < b.1 - 1e-12
                        || (c.1 <= b.1 + 1e-12 && (c.0 - hint).abs() < (b.0 - hint).abs())
                });
                if better {
                    best = Some(c);
                }
            }
        }
        let s = best.map_or(hint, |b| b.0);
        let q = {
            let sc = s.clamp(0.0, p.length);
            let i = p.segment_of(sc);
            advance(&p.seg_start[i], p.kappa[i], sc - p.seg_s0[i])
        };
        let (sp, cp) = q.psi.sin_cos();
        Projection {
            s,
            cross_track: -(n - q.n) * sp + (e - q.e) * cp,
            path_angle: wrap_pi(q.psi),
        }
    }

    fn same_bits(a: &Projection, b: &Projection) -> bool {
        a.s.to_bits() == b.s.to_bits()
            && a.cross_track.to_bits() == b.cross_track.to_bits()
            && a.path_angle.to_bits() == b.path_angle.to_bits()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        /// The cached, pruned projection is bitwise the direct one, at points near the path
        /// (where segments compete) and far from it, with hints anywhere along it, including the
        /// segment ends; `pose_at` agrees with `advance` from the segment start.
        #[test]
        fn cached_projection_is_the_direct_projection_bitwise(
            a in pose_strategy(), b in pose_strategy(), r in 0.5f64..10.0,
            fracs in proptest::collection::vec((0.0f64..1.0, -3.0f64..3.0, -1.2f64..1.2), 8),
        ) {
            let p = DubinsPath::shortest(a, b, r).unwrap();
            let ends = [p.seg_s0[1], p.seg_s0[2], p.length, 0.0];
            for (k, (fs, off, fh)) in fracs.iter().enumerate() {
                let q = p.pose_at(fs * p.length);
                let (n, e) = (q.n - off * r * q.psi.sin(), q.e + off * r * q.psi.cos());
                let hint = if k < 4 { ends[k] } else { (fs + 0.3 * fh) * p.length };
                let w = 0.5 * PI * r;
                let h = hint.clamp(0.0, p.length);
                let (loc, pl) = p.project_pose(n, e, hint);
                prop_assert!(same_bits(&loc, &direct_projection(&p, n, e, h, h - w, h + w)));
                prop_assert_eq!(pl, p.pose_at(loc.s));
                let (glo, pg) = p.project_global_pose(n, e, hint);
                let direct = direct_projection(&p, n, e, h, f64::NEG_INFINITY, f64::INFINITY);
                prop_assert!(same_bits(&glo, &direct), "{glo:?} vs {direct:?}");
                prop_assert_eq!(pg, p.pose_at(glo.s));
                let sc = (fs * 1.2 - 0.1) * p.length;
                let sc_c = sc.clamp(0.0, p.length);
                let i = p.segment_of(sc_c);
                prop_assert_eq!(p.pose_at(sc), advance(&p.seg_start[i], p.kappa[i], sc_c - p.seg_s0[i]));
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
