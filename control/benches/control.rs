//! `cargo bench -p fofpid-control --bench control`: one controller step for three joints
//! including feedback linearisation, for each of the eight structures, as fofpidd's cycle runs
//! it. Whole runs and the SIMD lanes: `cargo bench -p fofpid-engine`.

use std::hint::black_box;

use arm::TS;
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
                let z = Vector3::zeros();
                black_box(ctrl.step(black_box(&e), &q, &dq, &z, &z))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, controller_step);
criterion_main!(benches);
