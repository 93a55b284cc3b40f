//! `cargo bench -p fofpid-control --bench control`: one controller step for three joints including
//! feedback linearisation, for each of the eight structures; a whole 10 s `tracking` run, one by one and
//! in SIMD batches on every path the CPU has (throughput in runs per second); and
//! the plant's one-period RK4 integration on its own.

use std::hint::black_box;

use arm::{ScenarioId, TS};
use control::closed_loop::{run_batch_with, simulate, BatchPath, Job};
use control::{ControlOptions, Controller, ControllerId, GainSet};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;

fn controller_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("controller_step");
    for id in ControllerId::ALL {
        let gains = GainSet::resolve("paper", id).expect("built-in gains").gains;
        let mut ctrl = Controller::new(&gains, TS, ControlOptions::default());
        let q = Vector3::new(0.1, -0.6, -0.9);
        let dq = Vector3::new(0.2, -0.1, 0.3);
        let mut k = 0u64;
        group.bench_function(id.as_str(), |b| {
            b.iter(|| {
                k += 1;
                // A bounded, varying error so no branch of the fuzzy map is favoured.
                let s = (k % 1000) as f64 * 1e-3;
                let e = Vector3::new(0.05 * s, -0.03 * s, 0.02 - 0.04 * s);
                black_box(ctrl.step(black_box(&e), &q, &dq, &Vector3::zeros()))
            })
        });
    }
    group.finish();
}

fn whole_run(c: &mut Criterion) {
    let gains = GainSet::resolve("paper", ControllerId::FofpdFopid)
        .expect("built-in gains")
        .gains;
    let scenario = ScenarioId::Tracking.scenario();
    let mut group = c.benchmark_group("run_10s");
    group.sample_size(20);
    group.bench_function("tracking/fofpd-fopid/scalar", |b| {
        b.iter(|| {
            black_box(
                simulate(&gains, &scenario, ControlOptions::default(), false)
                    .metrics
                    .itse,
            )
        })
    });
    // Every batch path of this CPU, one batch of full runs (no cut-off) per iteration:
    // criterion's throughput line gives runs per second.
    for path in BatchPath::available() {
        let jobs: Vec<Job> = (0..path.lanes())
            .map(|_| Job {
                gains,
                scenario,
                cutoff: f64::INFINITY,
            })
            .collect();
        group.throughput(criterion::Throughput::Elements(path.lanes() as u64));
        group.bench_function(
            format!("tracking/fofpd-fopid/batch [{}]", path.name()),
            |b| {
                b.iter(|| {
                    black_box(run_batch_with(
                        path,
                        &jobs,
                        ControlOptions::default(),
                        false,
                    ))
                })
            },
        );
    }
    group.finish();
}

fn plant_period(c: &mut Criterion) {
    let scenario = ScenarioId::Tracking.scenario();
    let mut plant = scenario.plant();
    c.bench_function("plant_period_rk4x10", |b| {
        b.iter(|| {
            let s = plant.step(black_box(&Vector3::new(0.1, 0.05, 0.02)));
            if s.q.norm() > 5.0 {
                plant.reset(scenario.q0(), scenario.dq0());
            }
            black_box(s)
        })
    });
}

criterion_group!(benches, controller_step, whole_run, plant_period);
criterion_main!(benches);
