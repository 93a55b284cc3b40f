//! `cargo bench -p fofpid-engine --bench engine`: where a run's time goes, per path of this
//! CPU (scalar, and every SIMD batch path), for `fofpd-fopid` on `tracking`:
//! - `run_10s/{ideal,realistic}/PATH`: a whole 10 s run (a batch of full runs per iteration;
//!   criterion's throughput line gives runs per second), on the ideal arm and on
//!   `deploy/plants/realistic.toml`;
//! - `stage/controller/PATH`: one controller step (three joints and the feedback linearisation)
//!   for every lane of the path;
//! - `stage/plant/PATH`: one plant period (10 RK4 steps, 40 model evaluations) for every lane.
//!
//! A run is 10 000 × (controller + plant) plus the loop's own work (metrics, samples, the
//! stand-in's sensors and drives): the stage figures × 10 000 against the run's figure say
//! how much is which.

use std::hint::black_box;

use arm::lanes::Real;
use arm::{Plant, ScenarioId, TS};
use control::{ControlOptions, Controller, ControllerId, GainSet};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use engine::kernels::Kernels;
use engine::{run_batch_with, simulate, BatchPath, Job, Rig};
use hardware::PlantDesc;
use nalgebra::Vector3;

const REALISTIC: &str = include_str!("../../deploy/plants/realistic.toml");

fn gains() -> control::Gains {
    GainSet::resolve("tuned", ControllerId::FofpdFopid)
        .expect("built-in gains")
        .gains
}

fn whole_runs(c: &mut Criterion) {
    let scenario = ScenarioId::Tracking.scenario();
    let g = gains();
    let rigs = [
        ("ideal", Rig::IDEAL),
        (
            "realistic",
            Rig::hardware(PlantDesc::parse(REALISTIC, "realistic.toml").expect("plant file")),
        ),
    ];
    let mut group = c.benchmark_group("run_10s");
    group.sample_size(10);
    for (name, rig) in &rigs {
        group.throughput(Throughput::Elements(1));
        group.bench_function(format!("{name}/scalar"), |b| {
            b.iter(|| {
                black_box(simulate(
                    &g,
                    &scenario,
                    rig,
                    ControlOptions::default(),
                    false,
                ))
            })
        });
        for path in BatchPath::available() {
            let jobs: Vec<Job> = (0..path.lanes())
                .map(|_| Job {
                    gains: g,
                    scenario,
                    cutoff: f64::INFINITY,
                })
                .collect();
            group.throughput(Throughput::Elements(path.lanes() as u64));
            group.bench_function(format!("{name}/{}", path.as_str()), |b| {
                b.iter(|| {
                    black_box(run_batch_with(
                        path,
                        &jobs,
                        rig,
                        ControlOptions::default(),
                        false,
                    ))
                })
            });
        }
    }
    group.finish();
}

/// One controller step and one plant period on kernels `k` (lanes all alike).
fn stages<R: Real>(c: &mut Criterion, label: &str, k: Kernels<R>) {
    let scenario = ScenarioId::Tracking.scenario();
    let g = gains();
    let mut ctrl = Controller::<R>::lanes(&vec![g; R::LANES], TS, ControlOptions::default());
    let q = Vector3::new(0.1, -0.6, -0.9).map(R::splat);
    let dq = Vector3::new(0.2, -0.1, 0.3).map(R::splat);
    let mut n = 0u64;
    let mut group = c.benchmark_group("stage");
    group.throughput(Throughput::Elements(R::LANES as u64));
    group.bench_function(format!("controller/{label}"), |b| {
        b.iter(|| {
            n += 1;
            // A bounded, varying error, as in a run.
            let s = (n % 1000) as f64 * 1e-3;
            let e = Vector3::new(0.05 * s, -0.03 * s, 0.02 - 0.04 * s).map(R::splat);
            let z = Vector3::zeros();
            black_box(k.control(&mut ctrl, black_box(&e), &q, &dq, &z, &z))
        })
    });
    let mut plant = Plant::<R>::of_scenarios(&vec![scenario; R::LANES]);
    group.bench_function(format!("plant/{label}"), |b| {
        b.iter(|| {
            k.integrate(
                &mut plant,
                black_box(&Vector3::new(0.1, 0.05, 0.02).map(R::splat)),
            );
            if plant.state().q[0].lane(0).abs() > 5.0 {
                plant.reset(scenario.q0().map(R::splat), Vector3::zeros());
            }
        })
    });
    group.finish();
}

fn every_stage(c: &mut Criterion) {
    stages(c, "scalar", Kernels::<f64>::scalar());
    for path in BatchPath::available() {
        let label = path.as_str();
        match path {
            BatchPath::Portable => stages(
                c,
                label,
                Kernels::<arm::F64x4>::of(path).expect("runs here"),
            ),
            #[cfg(target_arch = "x86_64")]
            BatchPath::Avx2 => stages(
                c,
                label,
                Kernels::<arm::lanes::x86::Avx2x4>::of(path).expect("runs here"),
            ),
            #[cfg(target_arch = "x86_64")]
            BatchPath::Avx2x8 => stages(
                c,
                label,
                Kernels::<arm::lanes::x86::Avx2x8>::of(path).expect("runs here"),
            ),
            #[cfg(target_arch = "x86_64")]
            BatchPath::Avx512 => stages(
                c,
                label,
                Kernels::<arm::lanes::x86::Avx512x8>::of(path).expect("runs here"),
            ),
            #[cfg(not(target_arch = "x86_64"))]
            _ => {}
        }
    }
}

criterion_group!(benches, whole_runs, every_stage);
criterion_main!(benches);
