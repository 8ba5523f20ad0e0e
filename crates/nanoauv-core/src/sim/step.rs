//! One simulation step of length `sim.dt` ([`RunState::step`]; docs/architecture.md §2 "One
//! simulation step": Scenario -> World -> Sensors -> Navigation -> Planner -> Guidance ->
//! Control -> Actuators -> World; metrics watch, never steer):
//! 1. truth accelerations at t (the Fossen model, paper `eq:fossen_model`) give the IMU's
//!    specific force f_b = nu1_dot + nu2 x nu1 - C_n^b g_n (physically correct form; the paper's
//!    `eq:imu_model` omits nu2 x nu1);
//! 2. sensors sample the truth at their rates (USBL skipped inside outages);
//! 3. navigation (truth, SINS UKF, or Mahony AHRS + HMM UKF) updates its estimate
//!    ([`crate::sim::navigator`]);
//! 4. the planner, ALOS guidance and LQR act on the estimate (closed loop) or on the truth (open loop);
//! 5. actuators respond (lag, rate limits) and the truth is integrated with RK4 over dt.
//!
//! The crash tests ([`crate::sim::crash`]) run after the filter's time update and after the
//! truth integration.

use nalgebra::SVector;

use crate::gnc::SideslipMode;
use crate::math::{c_b_n, euler_from_quat, wrap_pi, Quat, Vec3, Vec6};
use crate::nav::{Divergence, NavEstimate, NavTruth, StepNis, NIS_SENSORS};
use crate::scenario::in_outage;
use crate::sim::crash::{step_crash, time_limit_crash, truth_is_finite};
use crate::sim::log::{ControlRecord, RunLog};
use crate::sim::navigator::{truth_estimate, StepMeasurements};
use crate::sim::options::LoopMode;
use crate::sim::state::{RunState, Sensors};
use crate::vehicle::{step_rk4, RigidBodyState};

/// Whether the run goes on after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Flow {
    /// Take another step.
    Continue,
    /// The run is over (finished, crashed or out of time).
    Stop,
}

/// What the sensors delivered at this step.
struct Samples {
    imu_now: bool,
    mag_now: bool,
    pressure: Option<f64>,
    fix: Option<Vec3>,
}

impl Sensors {
    /// Sample the truth `s` at the step's time `t` with truth accelerations `nu_dot` (called
    /// once per step: the sample periods count the steps); USBL fixes are skipped inside
    /// `outages`.
    #[inline]
    fn sample(
        &mut self,
        t: f64,
        dt: f64,
        s: &RigidBodyState,
        nu_dot: &Vec6,
        g_n: &Vec3,
        outages: &[crate::scenario::Outage],
    ) -> Samples {
        let v_b = Vec3::new(s.nu[0], s.nu[1], s.nu[2]);
        let w_b = Vec3::new(s.nu[3], s.nu[4], s.nu[5]);
        let c_nb = c_b_n(&s.q).transpose();
        let imu_now = self.every_imu.due();
        if imu_now {
            let f_b = Vec3::new(nu_dot[0], nu_dot[1], nu_dot[2]) + w_b.cross(&v_b) - c_nb * g_n;
            let (f, w) = self.imu.measure(&f_b, &w_b, self.dt_imu);
            self.imu_f = f;
            self.imu_w = w;
        }
        let mag_now = self.every_mag.due();
        if mag_now {
            self.mag_m = self.mag.measure(&s.q, dt * self.every_mag.every() as f64);
        }
        let pressure = if self.every_depth.due() {
            Some(self.depth.measure(s.pos_n.z))
        } else {
            None
        };
        let fix = if self.every_usbl.due() && !in_outage(outages, t) {
            self.usbl.measure(&s.pos_n, &s.q)
        } else {
            None
        };
        Samples {
            imu_now,
            mag_now,
            pressure,
            fix,
        }
    }
}

/// The Euler angles of a step and the estimate's errors against the truth.
struct StepErrors {
    /// Euler angles of the truth (rad).
    true_euler: Vec3,
    /// Euler angles of the estimate (rad); the truth's for truth navigation.
    est_euler: Vec3,
    /// |position error|^2 (m^2).
    pos_err_sq: f64,
    /// Squared wrapped Euler-angle errors (deg^2).
    euler_err_sq_deg: Vec3,
}

/// The step's Euler angles (each computed once) and the estimate's errors against the truth;
/// zero errors for truth navigation, whose estimate is the truth.
#[inline]
fn estimate_errors(truth_nav: bool, est: &NavEstimate, s: &RigidBodyState) -> StepErrors {
    let true_euler = euler_from_quat(&s.q);
    if truth_nav {
        return StepErrors {
            true_euler,
            est_euler: true_euler,
            pos_err_sq: 0.0,
            euler_err_sq_deg: Vec3::zeros(),
        };
    }
    let est_euler = euler_from_quat(&est.q);
    let (pos_err_sq, euler_err_sq_deg) = errors_of(est, &est_euler, &s.pos_n, &true_euler);
    StepErrors {
        true_euler,
        est_euler,
        pos_err_sq,
        euler_err_sq_deg,
    }
}

/// The true Euler angles of `q_true`, |position error|^2 (m^2) and the squared wrapped
/// Euler-angle errors (deg^2) of `est` against the true position and attitude (the metrics of
/// a run and of a replay).
#[inline]
pub(crate) fn errors_against(
    est: &NavEstimate,
    pos_true: &Vec3,
    q_true: &Quat,
) -> (Vec3, f64, Vec3) {
    let true_euler = euler_from_quat(q_true);
    let est_euler = euler_from_quat(&est.q);
    let (pos_sq, euler_sq) = errors_of(est, &est_euler, pos_true, &true_euler);
    (true_euler, pos_sq, euler_sq)
}

/// |position error|^2 (m^2) and the squared wrapped Euler-angle errors (deg^2) of `est`, whose
/// Euler angles are `est_euler`, against the true position and Euler angles.
#[inline]
fn errors_of(
    est: &NavEstimate,
    est_euler: &Vec3,
    pos_true: &Vec3,
    true_euler: &Vec3,
) -> (f64, Vec3) {
    let de = Vec3::new(
        wrap_pi(est_euler.x - true_euler.x),
        wrap_pi(est_euler.y - true_euler.y),
        wrap_pi(est_euler.z - true_euler.z),
    ) * (180.0 / std::f64::consts::PI);
    ((est.pos_n - pos_true).norm_squared(), de.component_mul(&de))
}

impl RunState<'_> {
    /// The step counter k (the step's time is k dt).
    #[inline]
    pub(crate) fn steps(&self) -> u64 {
        self.k
    }

    /// One step: sense, navigate, plan, guide, control, record, predict, test for a crash,
    /// integrate the truth. `log`, when given, receives the step's rows.
    pub(crate) fn step(&mut self, log: Option<&mut RunLog>) -> Flow {
        let cfg = self.cfg();
        let dt = cfg.sim.dt;
        let t = self.t;
        let logging = log.is_some() && self.k.is_multiple_of(cfg.sim.log_every as u64);
        let cur_n = self.current.velocity_n();
        let cur_dot_n = self.current.derivative_n();
        let tau = self.actuators.tau();
        let trim = self.actuators.trim();

        // 1-2. Truth accelerations and sensors.
        let nu_dot = if self.is_static {
            Vec6::zeros()
        } else {
            let s = &self.state;
            self.truth_model
                .nu_dot(&s.nu, &s.q, &tau, &trim, &cur_n, &cur_dot_n)
        };
        let m = self
            .sensors
            .sample(t, dt, &self.state, &nu_dot, &self.g_n, &self.opts.outages);

        // 3a. Navigation, measurement updates at t (the filter state has been predicted to t).
        let mut nis: StepNis = [f64::NAN; NIS_SENSORS.len()];
        let mut divergence = self.nav.update(
            &StepMeasurements {
                imu_now: m.imu_now,
                mag_now: m.mag_now,
                mag: &self.sensors.mag_m,
                pressure: m.pressure,
                fix: m.fix,
                usbl: &self.sensors.usbl,
            },
            &mut nis,
        );
        self.acc.consistency.add_nis(&nis);
        self.est = self.nav.estimate(&self.state);
        // The truth the estimate is judged against (incl. the current and the IMU biases).
        let imu = &self.sensors.imu;
        let truth = NavTruth {
            pos_n: self.state.pos_n,
            q: self.state.q,
            nu: self.state.nu,
            current_n: Some(cur_n),
            accel_bias: Some(imu.accel_bias()),
            gyro_bias: Some(imu.gyro_bias()),
        };
        let block_errors = self.nav.block_errors(&self.est, &truth);
        // Consistency: NEES at 1 Hz.
        let nees_due = self.every_nees.due();
        let nees = if divergence.is_none() && nees_due {
            self.nav.nees(&truth)
        } else {
            None
        };
        if let Some(e) = &nees {
            self.acc.consistency.add_nees(e);
        }
        if logging {
            if let Some(std) = self.nav.std_devs() {
                self.est_std = std;
            }
        }

        // Metrics of the estimate.
        let errors = estimate_errors(self.nav.is_truth(), &self.est, &self.state);
        let true_euler = errors.true_euler;

        // 4. Planning, guidance, control.
        let (tracking_error, ref_point, ref_psi) = self.control(&errors);
        self.acc
            .add(tracking_error, errors.pos_err_sq, errors.euler_err_sq_deg);
        self.acc.add_blocks(&block_errors);

        // Logging.
        if let Some(l) = log {
            if logging {
                l.record_truth(t, &self.state, &true_euler, &cur_n);
                l.record_estimate(t, &self.est);
                l.record_covariance(t, &self.est_std);
                l.record_reference(t, &ref_point, ref_psi);
                l.record_control(
                    t,
                    &self.command,
                    &self.actuators.tau(),
                    &self.actuators.trim(),
                );
            }
            l.record_nis(t, &nis);
            if let Some(e) = &nees {
                l.record_nees(t, e);
            }
            let s = &self.sensors;
            if m.imu_now {
                l.record_imu(t, &s.imu_f, &s.imu_w);
            }
            if m.mag_now {
                l.record_mag(t, &s.mag_m);
            }
            if let Some(p) = m.pressure {
                l.record_depth(t, p);
            }
            if let Some(z) = m.fix {
                l.record_usbl(t, &z);
            }
        }

        // 3b. Navigation, time update over [t, t + dt] with the inputs held over the interval.
        if divergence.is_none() && m.imu_now {
            let s = &self.sensors;
            divergence = self
                .nav
                .predict(
                    &s.imu_f,
                    &s.imu_w,
                    &s.mag_m,
                    s.dt_imu,
                    &self.est,
                    &self.actuators.tau(),
                    &self.actuators.trim(),
                    cfg.sim.ahrs_motion_compensation,
                )
                .err();
        }

        // Crash tests.
        self.crash = self.crash_after_updates(divergence);
        if self.crash.is_some() || self.finished {
            return Flow::Stop;
        }
        self.advance(&cur_n, &cur_dot_n)
    }

    /// The crash test after the filter updates ([`step_crash`]).
    #[inline]
    fn crash_after_updates(
        &self,
        divergence: Option<Divergence>,
    ) -> Option<crate::sim::CrashReason> {
        let estimate_n = (!self.nav.is_truth()).then_some(&self.est.pos_n);
        step_crash(
            divergence,
            estimate_n,
            &self.state.pos_n,
            &self.cfg().sim,
            self.is_static,
        )
    }

    /// Step 5: integrate the truth over [t, t + dt] with the actuator output held, advance the current
    /// and the clock, and stop at a non-finite truth or at the time limit.
    #[inline]
    fn advance(&mut self, cur_n: &Vec3, cur_dot_n: &Vec3) -> Flow {
        let dt = self.cfg().sim.dt;
        if !self.is_static {
            let tau_next = self.actuators.tau();
            let trim_next = self.actuators.trim();
            self.state = step_rk4(
                &self.truth_model,
                &self.state,
                &tau_next,
                &trim_next,
                cur_n,
                cur_dot_n,
                dt,
            );
            if !truth_is_finite(&self.state) {
                self.crash = Some(crate::sim::CrashReason::NonFiniteTruth);
                return Flow::Stop;
            }
        }
        self.current.step(dt);
        self.k += 1;
        self.t = self.k as f64 * dt;
        // Samples cover [0, t_limit): the run ends once the truth has been integrated to t_limit.
        if self.t + 0.5 * dt >= self.t_limit {
            self.crash = time_limit_crash(self.is_static, self.opts.duration_s.is_some());
            return Flow::Stop;
        }
        Flow::Continue
    }

    /// Step 4: the planner, ALOS guidance and LQR on the controller's solution (the estimate in
    /// closed loop, the truth in open loop), the feed-forward of buoyancy engine and movable
    /// mass, and the actuator step. Returns the tracking error (distance of the truth from the
    /// planned path) and the reference point and heading of the step (the truth itself without
    /// a planner). `errors` has the step's Euler angles of the truth and of the estimate.
    fn control(&mut self, errors: &StepErrors) -> (f64, Vec3, f64) {
        let cfg = self.cfg();
        let dt = cfg.sim.dt;
        let t = self.t;
        let Some(planner) = self.planner.as_mut() else {
            return (0.0, self.state.pos_n, errors.true_euler.z);
        };
        // The controller's solution and its Euler angles (those of `estimate_errors`).
        let (ctrl, ctrl_euler) = match self.opts.loop_mode {
            LoopMode::Closed => (self.est, errors.est_euler),
            LoopMode::Open => (truth_estimate(&self.state), errors.true_euler),
        };
        let r = planner.update(&ctrl.pos_n, ctrl_euler.z);
        if r.leg != self.last_leg {
            self.last_leg = r.leg;
            self.metric_hint = 0.0;
        }
        if r.finished {
            self.finished = true;
        }
        let speed = (ctrl.nu[0] * ctrl.nu[0] + ctrl.nu[1] * ctrl.nu[1])
            .sqrt()
            .max(0.05);
        // Sideslip and angle of attack of the controller's navigation solution (used by the
        // `alos.sideslip = "filter"` reading of eq:LOS_yaw).
        let (beta_nav, alpha_nav) = if cfg.alos.sideslip == SideslipMode::Filter {
            (ctrl.nu[1].atan2(ctrl.nu[0]), ctrl.nu[2].atan2(ctrl.nu[0]))
        } else {
            (0.0, 0.0) // unused by the adaptive law
        };
        let psi_d = self
            .alos
            .heading(r.path_angle, r.cross_track, speed, beta_nav, dt);
        let theta_d = self
            .alos
            .pitch(r.path_pitch, r.vertical_error, speed, alpha_nav, dt);
        let r_d = if cfg.lqr.yaw_rate_feedforward {
            r.speed * r.curvature
        } else {
            0.0
        };
        let x9 = SVector::<f64, 9>::from_column_slice(&[
            ctrl.nu[0],
            ctrl.nu[1],
            ctrl.nu[2],
            ctrl.nu[3],
            ctrl.nu[4],
            ctrl.nu[5],
            ctrl_euler.x,
            ctrl_euler.y,
            ctrl_euler.z,
        ]);
        let thrust = self
            .lqr
            .command_with_yaw_rate(&x9, r.speed, theta_d, psi_d, r_d, dt);
        // Feed-forward: buoyancy engine cancels the nominal net weight, movable mass trims the
        // desired pitch statically (paper subsection "Control": strictly feed-forward).
        let nominal = &self.prep.nominal;
        let buoyancy_cmd = nominal.weight() - nominal.buoyancy();
        let mass_cmd = nominal.mass_x_for_pitch(theta_d);
        self.actuators.step(&thrust, buoyancy_cmd, mass_cmd, dt);
        self.command = ControlRecord {
            t,
            thrust: [thrust[0], thrust[1], thrust[2]],
            buoyancy: buoyancy_cmd,
            mass_x: mass_cmd,
            u_d: r.speed,
            theta_d,
            psi_d,
            cross_track: r.cross_track,
            vertical_error: r.vertical_error,
        };
        let (dist, closest, heading) =
            planner.distance_to_path(&self.state.pos_n, &mut self.metric_hint);
        (dist, closest, heading)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{Outage, Trajectory};
    use crate::sim::config::SimConfig;
    use crate::sim::options::{Mission, Navigation, RunOptions};
    use crate::sim::prepared::Prepared;

    fn prep() -> Prepared {
        Prepared::new(SimConfig::default()).unwrap()
    }

    #[test]
    fn a_step_advances_time_by_dt_and_records_one_row_per_table() {
        let prep = prep();
        let mission = Mission::Track(Trajectory::builtin("lawnmower").unwrap());
        let opts = RunOptions {
            navigation: Navigation::Sins,
            ..RunOptions::default()
        };
        let mut s = RunState::new(&prep, &mission, &opts).unwrap();
        let mut log = RunLog::default();
        let dt = prep.config.sim.dt;
        assert_eq!(s.step(Some(&mut log)), Flow::Continue);
        assert_eq!((s.steps(), s.t), (1, dt));
        // At k = 0 every sensor samples, and every step-rate table has one row.
        for table in [
            &log.truth,
            &log.estimate,
            &log.covariance,
            &log.reference,
            &log.control,
            &log.imu,
            &log.mag,
            &log.depth,
            &log.usbl,
        ] {
            assert_eq!(table.rows(), 1, "{:?}", table.columns);
            assert_eq!(table.data[0], 0.0);
        }
        // The truth row is the state at t = 0 (the start point, in cruise).
        assert_eq!(&log.truth.data[1..4], &[0.0, 0.0, 10.0]);
        assert_eq!(log.truth.data[7], prep.config.sim.initial_speed);
        assert!(s.state.pos_n.x > 0.0, "the truth was integrated");
    }

    #[test]
    fn sensors_record_at_their_rates() {
        let prep = prep();
        let cfg = &prep.config;
        let mission = Mission::Track(Trajectory::builtin("zigzag").unwrap());
        // One USBL outage over [0.5 s, 2.5 s): the fixes at 1 s and 2 s are skipped.
        let opts = RunOptions {
            navigation: Navigation::Hmm,
            outages: vec![Outage::new(0.5, 2.0).unwrap()],
            ..RunOptions::default()
        };
        let mut s = RunState::new(&prep, &mission, &opts).unwrap();
        let mut log = RunLog::default();
        let n = 400u64; // 4 s
        for _ in 0..n {
            assert_eq!(s.step(Some(&mut log)), Flow::Continue);
        }
        let rows = |rate_hz: f64| n.div_ceil(cfg.steps_every(rate_hz)) as usize;
        assert_eq!(log.truth.rows(), n as usize);
        assert_eq!(log.control.rows(), n as usize);
        assert_eq!(log.imu.rows(), rows(cfg.imu.rate_hz));
        assert_eq!(log.mag.rows(), rows(cfg.magnetometer.rate_hz));
        assert_eq!(log.depth.rows(), rows(cfg.depth.rate_hz));
        assert_eq!(cfg.usbl.rate_hz, 1.0);
        let usbl_t: Vec<f64> = log.usbl.data.chunks(4).map(|r| r[0]).collect();
        assert_eq!(usbl_t, [0.0, 3.0]);
        // The time column advances by dt per row.
        let dt = cfg.sim.dt;
        for (i, r) in log.truth.data.chunks(log.truth.columns.len()).enumerate() {
            assert_eq!(r[0], i as f64 * dt);
        }
        assert!(s.acc.n == n && s.crash.is_none());
    }

    #[test]
    fn a_static_step_keeps_the_truth_and_stops_at_its_duration() {
        let prep = prep();
        let p = Vec3::new(1.0, 2.0, 10.0);
        let mission = Mission::Static {
            position: p,
            duration_s: 0.05,
        };
        let opts = RunOptions {
            duration_s: Some(0.05),
            ..RunOptions::default()
        };
        let mut s = RunState::new(&prep, &mission, &opts).unwrap();
        let mut log = RunLog::default();
        let mut steps = 0;
        while s.step(Some(&mut log)) == Flow::Continue {
            steps += 1;
            assert_eq!(s.state.pos_n, p);
        }
        assert_eq!(steps + 1, 5);
        assert_eq!(s.crash, None, "a static run does not time out");
        // Without a planner the command columns stay at zero (the rows have the step's time) and
        // the reference is the truth.
        let w = log.control.columns.len();
        for (k, row) in log.control.data.chunks(w).enumerate() {
            assert_eq!(row[0], k as f64 * prep.config.sim.dt);
            assert!(row[1..11].iter().all(|v| *v == 0.0), "{row:?}");
        }
        assert_eq!(&log.reference.data[1..4], &[1.0, 2.0, 10.0]);
    }
}
