//! The state of one run in progress ([`RunState`]) and its construction from a [`Prepared`]
//! configuration, a [`Mission`] and the [`RunOptions`]: the world (truth model with the sampled
//! mismatch, water current, initial truth in trimmed cruise), the sensors with their own random
//! streams and sample periods, the navigator initialised at the truth, and the GNC chain
//! (planner, ALOS guidance, a reset copy of the LQR).
//!
//! Random streams are counter-based per (seed, trajectory id, stream), so every sensor, the
//! current and the mismatch draw the same numbers whatever else runs.

use crate::environment::WaterCurrent;
use crate::error::Result;
use crate::gnc::{AlosGuidance, LqrController, Pose2, WaypointPlanner};
use crate::math::{quat_from_euler, Vec3, Vec6};
use crate::nav::NavEstimate;
use crate::scenario::{stream_rng, Stream};
use crate::sensors::{DepthSensor, Imu, Magnetometer, UsblModel};
use crate::sim::config::SimConfig;
use crate::sim::log::ControlRecord;
use crate::sim::metrics::{CrashReason, MetricAccumulator};
use crate::sim::navigator::{truth_estimate, Navigator};
use crate::sim::options::{Mission, RunOptions};
use crate::sim::prepared::Prepared;
use crate::vehicle::{Actuators, Hydrodynamics, Mismatch, RigidBodyState};

/// A sample period of `every` steps: due at the steps `k` with `k mod every = 0` (k = 0, 1,
/// 2, ...), tracked by a countdown instead of an integer division per step. [`Period::due`] is
/// asked exactly once per step.
#[derive(Debug, Clone, Copy)]
pub(super) struct Period {
    every: u64,
    left: u64,
}

impl Period {
    /// A period of `every >= 1` steps, due at step 0.
    pub(super) fn new(every: u64) -> Self {
        debug_assert!(every >= 1);
        Period { every, left: 0 }
    }

    /// The period in steps.
    #[inline]
    pub(super) fn every(&self) -> u64 {
        self.every
    }

    /// Whether the current step is due; advances to the next step.
    #[inline]
    pub(super) fn due(&mut self) -> bool {
        let now = self.left == 0;
        self.left = if now { self.every - 1 } else { self.left - 1 };
        now
    }
}

/// The sensors of a run, their sample periods in steps and their latest samples.
pub(super) struct Sensors {
    pub imu: Imu,
    pub mag: Magnetometer,
    pub depth: DepthSensor,
    pub usbl: UsblModel,
    pub every_imu: Period,
    pub every_mag: Period,
    pub every_depth: Period,
    pub every_usbl: Period,
    /// IMU sample period, s (the filters' time step).
    pub dt_imu: f64,
    /// Latest IMU specific force, m/s^2, and angular rate, rad/s (held between samples).
    pub imu_f: Vec3,
    pub imu_w: Vec3,
    /// Latest magnetometer sample, T (held between samples).
    pub mag_m: Vec3,
}

/// One run in progress.
pub(crate) struct RunState<'a> {
    pub(super) prep: &'a Prepared,
    pub(super) opts: &'a RunOptions,
    pub(super) is_static: bool,
    // World.
    pub(super) truth_model: Hydrodynamics,
    pub(super) current: WaterCurrent,
    pub(super) state: RigidBodyState,
    pub(super) actuators: Actuators,
    /// Gravity in NED, m/s^2.
    pub(super) g_n: Vec3,
    // Sensors and navigation.
    pub(super) sensors: Sensors,
    pub(super) nav: Navigator,
    pub(super) est: NavEstimate,
    pub(super) est_std: [f64; 12],
    // GNC.
    pub(super) planner: Option<WaypointPlanner>,
    pub(super) alos: AlosGuidance,
    pub(super) lqr: LqrController,
    pub(super) last_leg: usize,
    /// Search hint of the path-distance metric (reset at each new leg).
    pub(super) metric_hint: f64,
    /// The latest command (the control table repeats it; all zeros without a planner).
    pub(super) command: ControlRecord,
    // Progress and metrics.
    pub(super) acc: MetricAccumulator,
    /// Steps between two NEES samples ([`crate::sim::metrics::NEES_RATE_HZ`]).
    pub(super) every_nees: Period,
    pub(super) crash: Option<CrashReason>,
    pub(super) finished: bool,
    /// Step counter; the step's time is `t = k dt`.
    pub(super) k: u64,
    pub(super) t: f64,
    /// The run ends once the truth has been integrated to this time, s.
    pub(super) t_limit: f64,
    /// Planned length / cruise speed (the static run's duration), s.
    pub(super) nominal_duration: f64,
    /// The goal: the last waypoint (the static position).
    pub(super) final_wp: Vec3,
}

impl<'a> RunState<'a> {
    /// Build the world, sensors, navigator and GNC of one run (the options and the mission
    /// must have been validated).
    pub(crate) fn new(prep: &'a Prepared, mission: &Mission, opts: &'a RunOptions) -> Result<Self> {
        let cfg = &prep.config;
        let dt = cfg.sim.dt;
        let is_static = mission.is_static();
        let (traj_id, start_n, start_psi) = match mission {
            Mission::Track(t) => (t.id, t.start_n, t.start_psi),
            Mission::Static { position, .. } => (0, *position, 0.0),
        };
        let seed = opts.seed;

        // World.
        let mismatch = if opts.mismatch {
            Mismatch::sample(
                &mut stream_rng(seed, traj_id, Stream::Mismatch),
                cfg.vehicle.mismatch_range,
            )
        } else {
            Mismatch::nominal()
        };
        let truth_model = Hydrodynamics::new(&cfg.vehicle, &mismatch)?;
        let mut current_params = cfg.current.clone();
        current_params.enabled = current_params.enabled && opts.current && !is_static;
        let current =
            WaterCurrent::new(&current_params, stream_rng(seed, traj_id, Stream::Current));
        let field_n = Vec3::from(cfg.magnetic_field.field_n);

        let mut sensors = Sensors::new(cfg, seed, traj_id, opts.noise, field_n)?;

        // Initial truth.
        let speed0 = if is_static {
            0.0
        } else {
            cfg.sim.initial_speed
        };
        let state = RigidBodyState {
            pos_n: start_n,
            q: quat_from_euler(&Vec3::new(0.0, 0.0, start_psi)),
            nu: Vec6::new(speed0, 0.0, 0.0, 0.0, 0.0, 0.0),
        };
        let actuators = initial_actuators(prep, is_static, speed0);

        // Navigation, initialised at the truth (biases and current at zero), paper section "Results".
        let init = truth_estimate(&state);
        let nav = Navigator::new(
            opts.navigation,
            prep,
            &opts.params,
            &init,
            field_n,
            sensors.dt_imu,
        )?;

        // GNC.
        let planner = match mission {
            Mission::Track(t) => Some(WaypointPlanner::new(&cfg.planner, &t.waypoints)?),
            Mission::Static { .. } => None,
        };
        let nominal_duration = match (&planner, mission) {
            (Some(p), _) => {
                p.nominal_length(Pose2 {
                    n: start_n.x,
                    e: start_n.y,
                    psi: start_psi,
                })? / cfg.planner.cruise_speed
            }
            (None, Mission::Static { duration_s, .. }) => *duration_s,
            _ => unreachable!(),
        };
        let final_wp = match mission {
            Mission::Track(t) => *t.waypoints.last().expect("validated non-empty"),
            Mission::Static { position, .. } => *position,
        };
        let alos = AlosGuidance::new(&cfg.alos)?;
        let mut lqr = prep.lqr.clone();
        lqr.reset();
        let t_limit = match (opts.duration_s, is_static) {
            (Some(d), _) => d,
            (None, true) => nominal_duration,
            (None, false) => cfg.sim.timeout_factor * nominal_duration,
        };
        let g_n = Vec3::new(0.0, 0.0, cfg.vehicle.g);
        sensors.mag_m = sensors.mag.measure(&state.q, dt);

        Ok(RunState {
            prep,
            opts,
            is_static,
            truth_model,
            current,
            state,
            actuators,
            g_n,
            sensors,
            nav,
            est: init,
            est_std: [0.0; 12],
            planner,
            alos,
            lqr,
            last_leg: usize::MAX,
            metric_hint: 0.0,
            command: ControlRecord::default(),
            acc: MetricAccumulator::default(),
            every_nees: Period::new(cfg.steps_every(crate::sim::metrics::NEES_RATE_HZ)),
            crash: None,
            finished: false,
            k: 0,
            t: 0.0,
            t_limit,
            nominal_duration,
            final_wp,
        })
    }

    /// The configuration of the run.
    #[inline]
    pub(super) fn cfg(&self) -> &'a SimConfig {
        &self.prep.config
    }
}

impl Sensors {
    fn new(cfg: &SimConfig, seed: u64, traj_id: u32, noise: bool, field_n: Vec3) -> Result<Self> {
        let imu = Imu::new(&cfg.imu, stream_rng(seed, traj_id, Stream::Imu), noise);
        let mag = Magnetometer::new(
            &cfg.magnetometer,
            field_n,
            stream_rng(seed, traj_id, Stream::Magnetometer),
            noise,
        );
        let depth = DepthSensor::new(&cfg.depth, stream_rng(seed, traj_id, Stream::Depth), noise);
        let usbl = UsblModel::new(&cfg.usbl, stream_rng(seed, traj_id, Stream::Usbl), noise)?;
        let every_imu = cfg.steps_every(cfg.imu.rate_hz);
        Ok(Sensors {
            imu,
            mag,
            depth,
            usbl,
            every_imu: Period::new(every_imu),
            every_mag: Period::new(cfg.steps_every(cfg.magnetometer.rate_hz)),
            every_depth: Period::new(cfg.steps_every(cfg.depth.rate_hz)),
            every_usbl: Period::new(cfg.steps_every(cfg.usbl.rate_hz)),
            dt_imu: cfg.sim.dt * every_imu as f64,
            imu_f: Vec3::zeros(),
            imu_w: Vec3::zeros(),
            mag_m: Vec3::zeros(),
        })
    }
}

/// The actuators at the start: a track mission starts in trimmed cruise (thrusters at the LQR's
/// operating-point thrust scaled to the initial speed, buoyancy engine neutral, movable mass
/// level: no start-up deceleration transient); a static one at rest.
fn initial_actuators(prep: &Prepared, is_static: bool, speed0: f64) -> Actuators {
    let cfg = &prep.config;
    let mut actuators = Actuators::new(&cfg.vehicle);
    if !is_static {
        let u0 = prep.lqr.u0();
        let speed_ratio = if cfg.planner.cruise_speed > 0.0 {
            speed0 / cfg.planner.cruise_speed
        } else {
            0.0
        };
        actuators.set_state(
            &[
                u0[0] * speed_ratio,
                u0[1] * speed_ratio,
                u0[2] * speed_ratio,
            ],
            prep.nominal.weight() - prep.nominal.buoyancy(),
            prep.nominal.mass_x_for_pitch(0.0),
        );
    }
    actuators
}

#[cfg(test)]
mod tests {
    use super::Period;

    #[test]
    fn a_period_is_due_at_the_multiples_of_its_steps() {
        for every in [1u64, 2, 3, 10, 100] {
            let mut p = Period::new(every);
            let due: Vec<bool> = (0..1000).map(|_| p.due()).collect();
            let expected: Vec<bool> = (0..1000u64).map(|k| k.is_multiple_of(every)).collect();
            assert_eq!(due, expected, "every {every}");
            assert_eq!(p.every(), every);
        }
    }
}
