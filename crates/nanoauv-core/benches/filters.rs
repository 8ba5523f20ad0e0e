//! Criterion benches of the navigation filters' per-step cost (deterministic inputs).
//!
//! `cargo bench -p nanoauv-core --bench filters`
//!
//! * `sins/predict`, `sins/update_mag`, `sins/step` (predict + MAG), `sins/cycle_1s`
//!   (100 x (predict + MAG) + 2 depth + 1 USBL: one simulated second, divide by 100 for the
//!   amortised per-step cost);
//! * `hmm/predict`, `hmm/update_ahrs`, `hmm/step`, `hmm/cycle_1s` likewise;
//! * `mains/predict` (model velocity + strapdown UKF prediction), `mains/update_model` (the 1 Hz
//!   model-aiding update), `mains/update_mag`, `mains/step` (predict + MAG, the 99 of 100 steps
//!   without a model update), `mains/cycle_1s` (one simulated second as the navigator runs it:
//!   100 x (predict + MAG) + 1 model update + 2 depth + 1 USBL).
//!
//! Single-update benches start from a clone of a filter that has run for 10 s (setup not timed).
//!
//! The machine is shared: times are THREAD CPU time (`CLOCK_THREAD_CPUTIME_ID`), not wall time,
//! so that other processes competing for the cores do not inflate them (cache and frequency
//! effects remain).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use nanoauv_core::math::{euler_from_quat, quat_from_euler, Quat, Vec3, Vec6};
use nanoauv_core::nav::{
    HmmParams, HmmUkf, MainsParams, MainsUkf, NavEstimate, SinsParams, SinsUkf,
};
use nanoauv_core::vehicle::{Hydrodynamics, Mismatch, Trim, VehicleParams};

#[path = "common/cpu_time.rs"]
mod cpu_time;
use cpu_time::CpuTime;

const DT: f64 = 0.01;
const G: f64 = 9.81;
const K_P: f64 = 9806.38;
const P0: f64 = 101325.0;

fn field() -> Vec3 {
    Vec3::new(17983.6e-9, -4755.4e-9, -32898.3e-9)
}

/// Steady cruise: body velocity u = 0.5 m/s, small constant yaw rate, slight roll/pitch.
struct Cruise {
    q: Quat,
    w: Vec3,
    nu1: Vec3,
    pos: Vec3,
}

impl Cruise {
    fn new() -> Self {
        Cruise {
            q: quat_from_euler(&Vec3::new(0.05, -0.1, 0.7)),
            w: Vec3::new(0.0, 0.0, 0.02),
            nu1: Vec3::new(0.5, 0.0, 0.0),
            pos: Vec3::new(10.0, -5.0, 8.0),
        }
    }
    fn init(&self) -> NavEstimate {
        NavEstimate {
            pos_n: self.pos,
            q: self.q,
            nu: Vec6::new(
                self.nu1.x, self.nu1.y, self.nu1.z, self.w.x, self.w.y, self.w.z,
            ),
        }
    }
    fn imu(&self) -> (Vec3, Vec3) {
        let f = self.w.cross(&self.nu1) - self.q.inverse_transform_vector(&Vec3::new(0.0, 0.0, G));
        (f, self.w)
    }
    fn mag(&self) -> Vec3 {
        self.q.inverse_transform_vector(&field())
    }
    fn advance(&mut self) {
        self.pos += self.q.transform_vector(&self.nu1) * DT;
        self.q = nanoauv_core::math::quat_integrate(&self.q, &self.w, DT);
    }
}

fn sins_filter(secs: usize) -> (SinsUkf, Cruise) {
    let mut c = Cruise::new();
    let mut f = SinsUkf::new(&SinsParams::default(), &c.init(), field(), K_P, P0, DT).unwrap();
    for k in 0..secs * 100 {
        sins_step(&mut f, &mut c, k);
    }
    (f, c)
}

#[inline]
fn sins_step(f: &mut SinsUkf, c: &mut Cruise, k: usize) {
    let (fb, wb) = c.imu();
    f.predict(&fb, &wb).unwrap();
    c.advance();
    f.update_mag(&c.mag()).unwrap();
    if (k + 1).is_multiple_of(50) {
        f.update_depth(K_P * c.pos.z + P0).unwrap();
    }
    if (k + 1).is_multiple_of(100) {
        f.update_usbl(&c.pos, 0.1).unwrap();
    }
}

fn hydro() -> Hydrodynamics {
    Hydrodynamics::new(&VehicleParams::default(), &Mismatch::nominal()).unwrap()
}

fn hmm_inputs() -> (Vec6, Trim) {
    (Vec6::new(0.3, 0.0, 0.05, 0.0, 0.0, 0.002), Trim::default())
}

fn hmm_filter(secs: usize) -> (HmmUkf, Cruise) {
    let mut c = Cruise::new();
    let mut f = HmmUkf::new(&HmmParams::default(), hydro(), &c.init(), K_P, P0, DT).unwrap();
    for k in 0..secs * 100 {
        hmm_step(&mut f, &mut c, k);
    }
    (f, c)
}

#[inline]
fn hmm_step(f: &mut HmmUkf, c: &mut Cruise, k: usize) {
    let (tau, trim) = hmm_inputs();
    f.predict(&tau, &trim).unwrap();
    c.advance();
    f.update_ahrs(&euler_from_quat(&c.q)).unwrap();
    if (k + 1).is_multiple_of(50) {
        f.update_depth(K_P * c.pos.z + P0).unwrap();
    }
    if (k + 1).is_multiple_of(100) {
        f.update_usbl(&c.pos, 0.1).unwrap();
    }
}

fn mains_filter(secs: usize) -> (MainsUkf, Cruise) {
    let mut c = Cruise::new();
    let mut f = MainsUkf::new(
        &SinsParams::default(),
        &MainsParams::default(),
        hydro(),
        &c.init(),
        field(),
        K_P,
        P0,
        DT,
    )
    .unwrap();
    for k in 0..secs * 100 {
        mains_step(&mut f, &mut c, k);
    }
    (f, c)
}

/// One 100 Hz step in the navigator's order (`sim/navigator.rs`): time update, then the model
/// aiding when due, the magnetometer, depth and USBL at their rates.
#[inline]
fn mains_step(f: &mut MainsUkf, c: &mut Cruise, k: usize) {
    let (fb, wb) = c.imu();
    let (tau, trim) = hmm_inputs();
    f.predict(&fb, &wb, &tau, &trim).unwrap();
    c.advance();
    if f.model_update_due() {
        f.update_model().unwrap();
    }
    f.update_mag(&c.mag()).unwrap();
    if (k + 1).is_multiple_of(50) {
        f.update_depth(K_P * c.pos.z + P0).unwrap();
    }
    if (k + 1).is_multiple_of(100) {
        f.update_usbl(&c.pos, 0.1).unwrap();
    }
}

fn sins(cr: &mut Criterion<CpuTime>) {
    let mut g = cr.benchmark_group("sins");
    let (f0, c0) = sins_filter(10);
    let (fb, wb) = c0.imu();
    let m = c0.mag();
    g.bench_function("predict", |b| {
        b.iter_batched_ref(
            || f0.clone(),
            |f| black_box(f.predict(&fb, &wb)),
            BatchSize::SmallInput,
        )
    });
    g.bench_function("update_mag", |b| {
        b.iter_batched_ref(
            || f0.clone(),
            |f| black_box(f.update_mag(&m)),
            BatchSize::SmallInput,
        )
    });
    g.bench_function("step", |b| {
        b.iter_batched_ref(
            || f0.clone(),
            |f| {
                f.predict(&fb, &wb).unwrap();
                black_box(f.update_mag(&m))
            },
            BatchSize::SmallInput,
        )
    });
    g.sample_size(30);
    g.bench_function("cycle_1s", |b| {
        b.iter_batched_ref(
            || sins_filter(1),
            |(f, c)| {
                for k in 100..200 {
                    sins_step(f, c, k);
                }
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();
}

fn hmm(cr: &mut Criterion<CpuTime>) {
    let mut g = cr.benchmark_group("hmm");
    let (f0, c0) = hmm_filter(10);
    let (tau, trim) = hmm_inputs();
    let e = euler_from_quat(&c0.q);
    g.bench_function("predict", |b| {
        b.iter_batched_ref(
            || f0.clone(),
            |f| black_box(f.predict(&tau, &trim)),
            BatchSize::SmallInput,
        )
    });
    g.bench_function("update_ahrs", |b| {
        b.iter_batched_ref(
            || f0.clone(),
            |f| black_box(f.update_ahrs(&e)),
            BatchSize::SmallInput,
        )
    });
    g.bench_function("step", |b| {
        b.iter_batched_ref(
            || f0.clone(),
            |f| {
                f.predict(&tau, &trim).unwrap();
                black_box(f.update_ahrs(&e))
            },
            BatchSize::SmallInput,
        )
    });
    g.sample_size(30);
    g.bench_function("cycle_1s", |b| {
        b.iter_batched_ref(
            || hmm_filter(1),
            |(f, c)| {
                for k in 100..200 {
                    hmm_step(f, c, k);
                }
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();
}

fn mains(cr: &mut Criterion<CpuTime>) {
    let mut g = cr.benchmark_group("mains");
    let (f0, c0) = mains_filter(10);
    let (fb, wb) = c0.imu();
    let (tau, trim) = hmm_inputs();
    let m = c0.mag();
    g.bench_function("predict", |b| {
        b.iter_batched_ref(
            || f0.clone(),
            |f| black_box(f.predict(&fb, &wb, &tau, &trim)),
            BatchSize::SmallInput,
        )
    });
    g.bench_function("update_model", |b| {
        b.iter_batched_ref(
            || f0.clone(),
            |f| black_box(f.update_model()),
            BatchSize::SmallInput,
        )
    });
    g.bench_function("update_mag", |b| {
        b.iter_batched_ref(
            || f0.clone(),
            |f| black_box(f.update_mag(&m)),
            BatchSize::SmallInput,
        )
    });
    g.bench_function("step", |b| {
        b.iter_batched_ref(
            || f0.clone(),
            |f| {
                f.predict(&fb, &wb, &tau, &trim).unwrap();
                black_box(f.update_mag(&m))
            },
            BatchSize::SmallInput,
        )
    });
    g.sample_size(30);
    g.bench_function("cycle_1s", |b| {
        b.iter_batched_ref(
            || mains_filter(1),
            |(f, c)| {
                for k in 100..200 {
                    mains_step(f, c, k);
                }
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(CpuTime);
    targets = sins, hmm, mains
}
criterion_main!(benches);
