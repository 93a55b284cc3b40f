//! Profiling helper: `cargo run --release -p fofpid-control --example batch_prof MODE N` with
//! MODE one of `scalar`, `batch` (N ten-second `tracking` runs of fofpd-fopid, one by one or
//! four at a time), `plant1`, `plant4` (the plant alone for N × 10 000 periods, one arm or four
//! in lanes), `fuzzy1`, `fuzzy4` (N × 30 000 fuzzy evaluations, one or four at a time). Prints
//! the time per run (for `perf record` and callgrind).
use arm::{F64x4, F64x8, Real, ScenarioId};
use control::closed_loop::{run_batch, simulate, Job};
use control::fuzzy::FuzzyPd;
use control::{ControlOptions, ControllerId, GainSet};
use nalgebra::Vector3;
use std::hint::black_box;

#[inline(always)]
fn plant<R: Real>(n: usize) -> f64 {
    let scenario = ScenarioId::Tracking.scenario();
    let mut p = arm::Plant::<R>::lanes(|_| (scenario.plant, scenario.disturbance));
    let mut acc = 0.0;
    for _ in 0..n {
        p.reset(scenario.q0().map(R::splat), Vector3::zeros());
        for k in 0..10_000 {
            let s = (k % 100) as f64 * 0.01;
            let tau = Vector3::new(R::splat(0.5 * s), R::splat(0.2), R::splat(-0.1 * s));
            acc += p.step(black_box(&tau)).q[0].lane(0);
        }
    }
    acc
}

#[inline(always)]
fn fuzzy<R: Real>(n: usize) -> f64 {
    let f = FuzzyPd::new();
    let mut acc = 0.0;
    for _ in 0..n {
        for k in 0..30_000 {
            let x = (k % 2000) as f64 * 0.01 - 10.0;
            let a = R::from_lanes(|i| x + i as f64 * 0.1);
            let b = R::from_lanes(|i| -0.5 * x + i as f64 * 0.03);
            acc += f.eval(black_box(a), black_box(b)).lane(0);
        }
    }
    acc
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn plant4(n: usize) -> f64 {
    plant::<F64x4>(n)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn fuzzy4(n: usize) -> f64 {
    fuzzy::<F64x4>(n)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn plant8(n: usize) -> f64 {
    plant::<F64x8>(n)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn fuzzy8(n: usize) -> f64 {
    fuzzy::<F64x8>(n)
}

fn main() {
    let mode = std::env::args().nth(1).unwrap_or_else(|| "batch".into());
    let n: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let gains = GainSet::resolve("paper", ControllerId::FofpdFopid)
        .expect("built-in gains")
        .gains;
    let scenario = ScenarioId::Tracking.scenario();
    let t = std::time::Instant::now();
    let (acc, runs) = match mode.as_str() {
        "scalar" => {
            let mut acc = 0.0;
            for _ in 0..n {
                let m = simulate(&gains, &scenario, ControlOptions::default(), false).metrics;
                acc += m.itse.unwrap_or(0.0);
            }
            (acc, n)
        }
        "batch" => {
            let jobs: Vec<Job> = (0..4)
                .map(|_| Job {
                    gains,
                    scenario,
                    cutoff: f64::INFINITY,
                })
                .collect();
            let mut acc = 0.0;
            for _ in 0..n / 4 {
                let r = run_batch(&jobs, ControlOptions::default(), false);
                acc += r[0].1.metrics.itse.unwrap_or(0.0);
            }
            (acc, n / 4 * 4)
        }
        "plant1" => (plant::<f64>(n), n),
        "fuzzy1" => (fuzzy::<f64>(n), n),
        // SAFETY (both): the examples are only run on this project's x86-64 machines with AVX2.
        "plant4" => (unsafe { plant4(n) }, 4 * n),
        "fuzzy4" => (unsafe { fuzzy4(n) }, 4 * n),
        "plant8" => (unsafe { plant8(n) }, 8 * n),
        "fuzzy8" => (unsafe { fuzzy8(n) }, 8 * n),
        other => panic!("unknown mode {other}"),
    };
    let per = t.elapsed().as_secs_f64() * 1e3 / runs as f64;
    println!("{mode}: {per:.2} ms per run ({acc:e})");
}
