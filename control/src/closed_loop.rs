//! The ideal closed loop of SPEC §4, in one process: at tick `k` the state is measured, the
//! controller computes `τ_k` from `e_k = q_k − θr(t_k)`, the plant integrates `[t_k, t_{k+1}]`.
//! Ticks `0..K−1` apply torques; the state at `K` is measured for the metrics only.
//!
//! The IPC system runs exactly these operations, split across processes, so a lockstep run
//! reproduces `simulate` bit for bit.

#[cfg(target_arch = "x86_64")]
use arm::lanes::F64x8;
use arm::lanes::{F64x4, Real};
use arm::{reference, Plant, Scenario, TS};
use nalgebra::Vector3;

use crate::controller::{ControlOptions, Controller};
use crate::gains::Gains;
use crate::metrics::{MetricsAccumulator, RunMetrics, Verdict};

/// One sample of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub k: u64,
    pub t: f64,
    pub theta_r: Vector3<f64>,
    pub q: Vector3<f64>,
    pub dq: Vector3<f64>,
    pub e: Vector3<f64>,
    /// Torque command computed at this sample (NaN at the final measurement).
    pub tau: Vector3<f64>,
}

/// A finished run: its metrics and, if asked for, every sample.
#[derive(Clone, Debug)]
pub struct RunOutcome {
    pub metrics: RunMetrics,
    pub trajectory: Vec<Sample>,
}

/// The loop itself, once for every user and for one run per lane (`R::LANES` of them, all of
/// one controller structure and one length): `visit(lane, sample, verdict, metrics)` sees each
/// lane's samples and its metrics after each, and returns false to stop that lane. A lane that
/// stopped is still computed (its lane of the vectors) but no longer looked at; the loop ends
/// when every lane has stopped. Returns each lane's metrics at its stop.
#[inline(always)]
fn drive<R: Real>(
    gains: &[Gains],
    scenarios: &[Scenario],
    options: ControlOptions,
    mut visit: impl FnMut(usize, &Sample, Verdict, &MetricsAccumulator) -> bool,
) -> Vec<MetricsAccumulator> {
    assert!(gains.len() == R::LANES && scenarios.len() == R::LANES);
    let ticks = scenarios[0].ticks;
    assert!(
        scenarios.iter().all(|s| s.ticks == ticks),
        "one run length per batch"
    );
    let lanes3 =
        |f: &dyn Fn(usize) -> [f64; 3]| Vector3::from_fn(|r, _| R::from_lanes(|i| f(i)[r]));
    let mut plant = Plant::<R>::lanes(|i| (scenarios[i].plant, scenarios[i].disturbance));
    plant.reset(lanes3(&|i| scenarios[i].q0), lanes3(&|i| scenarios[i].dq0));
    let mut ctrl = Controller::<R>::lanes(gains, TS, options);
    let mut metrics: Vec<MetricsAccumulator> =
        (0..R::LANES).map(|_| MetricsAccumulator::new(TS)).collect();
    let mut active = vec![true; R::LANES];
    let lane = |v: &Vector3<R>, i: usize| Vector3::new(v[0].lane(i), v[1].lane(i), v[2].lane(i));
    for k in 0..=ticks {
        let s = plant.state();
        let t = k as f64 * TS;
        let theta_r = reference::theta(t);
        let e = s.q - theta_r.map(R::splat);
        let last = k == ticks;
        let tau = if last {
            Vector3::repeat(R::splat(f64::NAN))
        } else {
            ctrl.step(&e, &s.q, &s.dq, &reference::ddtheta(t).map(R::splat))
        };
        for i in 0..R::LANES {
            if !active[i] {
                continue;
            }
            let sample = Sample {
                k,
                t,
                theta_r,
                q: lane(&s.q, i),
                dq: lane(&s.dq, i),
                e: lane(&e, i),
                tau: lane(&tau, i),
            };
            let m = &mut metrics[i];
            let verdict = m.push(
                &sample.e,
                &sample.q,
                &sample.dq,
                (!last).then_some(&sample.tau),
            );
            if !visit(i, &sample, verdict, m) || verdict == Verdict::Diverged || last {
                active[i] = false;
            }
        }
        if !active.iter().any(|a| *a) {
            break;
        }
        plant.step(&tau);
    }
    metrics
}

/// Runs `scenario` with `gains` and returns the metrics; `record` keeps the trajectory.
pub fn simulate(
    gains: &Gains,
    scenario: &Scenario,
    options: ControlOptions,
    record: bool,
) -> RunOutcome {
    let mut trajectory = Vec::with_capacity(if record {
        scenario.ticks as usize + 1
    } else {
        0
    });
    let metrics = drive::<f64>(
        std::slice::from_ref(gains),
        std::slice::from_ref(scenario),
        options,
        |_, s, _, _| {
            if record {
                trajectory.push(*s);
            }
            true
        },
    );
    RunOutcome {
        metrics: metrics[0].finish(),
        trajectory,
    }
}

/// Outcome of a run scored for the tuner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Score {
    Stable {
        itse: f64,
    },
    Divergent {
        stop_s: f64,
    },
    /// The ITSE passed the cut-off at some sample; the run was not finished.
    Exceeded {
        partial_itse: f64,
    },
}

/// The scoring visit of one lane: stop at divergence or once the ITSE passes `cutoff`.
#[inline(always)]
fn score_visit(
    stop: &mut Option<Score>,
    cutoff: f64,
    s: &Sample,
    verdict: Verdict,
    m: &MetricsAccumulator,
) -> bool {
    if verdict == Verdict::Diverged {
        *stop = Some(Score::Divergent { stop_s: s.t });
    } else if m.partial_itse() > cutoff {
        *stop = Some(Score::Exceeded {
            partial_itse: m.partial_itse(),
        });
    }
    stop.is_none()
}

/// The ITSE of a run, stopping early once it exceeds `cutoff` (ITSE only grows, so such a run
/// can never come in under it).
pub fn score(gains: &Gains, scenario: &Scenario, options: ControlOptions, cutoff: f64) -> Score {
    let mut stop = None;
    let metrics = drive::<f64>(
        std::slice::from_ref(gains),
        std::slice::from_ref(scenario),
        options,
        |_, s, verdict, m| score_visit(&mut stop, cutoff, s, verdict, m),
    );
    stop.unwrap_or(Score::Stable {
        itse: metrics[0].partial_itse(),
    })
}

/// One run of a batch: a controller's gains, its scenario, and (for scoring) its cut-off.
#[derive(Clone, Debug)]
pub struct Job {
    pub gains: Gains,
    pub scenario: Scenario,
    pub cutoff: f64,
}

/// `R::LANES` runs at once, each lane bit for bit the scalar run (`simulate` / `score`). All
/// jobs of a call must share one controller structure and one run length.
#[inline(always)]
fn lanes<R: Real>(jobs: &[Job], options: ControlOptions, record: bool) -> Vec<(Score, RunOutcome)> {
    let gains: Vec<Gains> = jobs.iter().map(|j| j.gains).collect();
    let scenarios: Vec<Scenario> = jobs.iter().map(|j| j.scenario).collect();
    let mut stops: Vec<Option<Score>> = vec![None; R::LANES];
    let mut trajectories: Vec<Vec<Sample>> = jobs
        .iter()
        .map(|j| {
            Vec::with_capacity(if record {
                j.scenario.ticks as usize + 1
            } else {
                0
            })
        })
        .collect();
    let metrics = drive::<R>(&gains, &scenarios, options, |i, s, verdict, m| {
        if record {
            trajectories[i].push(*s);
        }
        score_visit(&mut stops[i], jobs[i].cutoff, s, verdict, m)
    });
    (0..R::LANES)
        .map(|i| {
            let score = stops[i].unwrap_or(Score::Stable {
                itse: metrics[i].partial_itse(),
            });
            let outcome = RunOutcome {
                metrics: metrics[i].finish(),
                trajectory: std::mem::take(&mut trajectories[i]),
            };
            (score, outcome)
        })
        .collect()
}

/// How a batch is computed: the lane width and the instructions. Every path gives the same
/// bits (no fused multiply-adds anywhere, the same operations in the same order per lane); only
/// the speed differs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BatchPath {
    /// 4 × f64 in plain Rust (SSE2 pairs on x86-64), on any CPU.
    Portable,
    /// 4 × f64 in 256-bit AVX2 registers.
    Avx2,
    /// 8 × f64 in 512-bit AVX-512 registers.
    Avx512,
}

impl BatchPath {
    /// Runs per batch.
    pub fn lanes(self) -> usize {
        match self {
            BatchPath::Portable | BatchPath::Avx2 => 4,
            BatchPath::Avx512 => 8,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            BatchPath::Portable => "portable (4 × f64)",
            BatchPath::Avx2 => "avx2 (4 × f64)",
            BatchPath::Avx512 => "avx512 (8 × f64)",
        }
    }

    /// The paths this CPU can run, portable first.
    pub fn available() -> Vec<BatchPath> {
        let mut v = vec![BatchPath::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                v.push(BatchPath::Avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                v.push(BatchPath::Avx512);
            }
        }
        v
    }

    /// The fastest path on this CPU.
    pub fn best() -> BatchPath {
        *Self::available().last().expect("portable is always there")
    }

    /// One group of exactly `self.lanes()` jobs.
    fn run(self, jobs: &[Job], options: ControlOptions, record: bool) -> Vec<(Score, RunOutcome)> {
        assert_eq!(jobs.len(), self.lanes());
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx2")]
            unsafe fn avx2(
                jobs: &[Job],
                options: ControlOptions,
                record: bool,
            ) -> Vec<(Score, RunOutcome)> {
                lanes::<F64x4>(jobs, options, record)
            }
            #[target_feature(enable = "avx512f")]
            unsafe fn avx512(
                jobs: &[Job],
                options: ControlOptions,
                record: bool,
            ) -> Vec<(Score, RunOutcome)> {
                lanes::<F64x8>(jobs, options, record)
            }
            match self {
                // SAFETY: `available` offers these paths only on CPUs with the feature, and a
                // path is only constructed from it (`best`) or by a caller who checked it.
                BatchPath::Avx2 if std::arch::is_x86_feature_detected!("avx2") => {
                    return unsafe { avx2(jobs, options, record) }
                }
                BatchPath::Avx512 if std::arch::is_x86_feature_detected!("avx512f") => {
                    return unsafe { avx512(jobs, options, record) }
                }
                _ => {}
            }
        }
        // Not reached from `available`/`best`; a wide path on a CPU without it runs as two
        // portable halves rather than a third copy of the loop.
        jobs.chunks(4)
            .flat_map(|half| lanes::<F64x4>(half, options, record))
            .collect()
    }
}

/// Which SIMD path the batches take on this machine.
pub fn batch_path() -> &'static str {
    BatchPath::best().name()
}

/// Runs `jobs` in SIMD lanes on the fastest path of this CPU ([`BatchPath::best`]). Each
/// result is bit for bit the scalar one.
pub fn run_batch(jobs: &[Job], options: ControlOptions, record: bool) -> Vec<(Score, RunOutcome)> {
    run_batch_with(BatchPath::best(), jobs, options, record)
}

/// Runs `jobs` on `path`, `path.lanes()` at a time (the last group padded with copies of its
/// first job, whose results are dropped). Jobs of different structures or lengths are grouped
/// apart; the results come back in the order of `jobs`.
pub fn run_batch_with(
    path: BatchPath,
    jobs: &[Job],
    options: ControlOptions,
    record: bool,
) -> Vec<(Score, RunOutcome)> {
    let mut out: Vec<Option<(Score, RunOutcome)>> = (0..jobs.len()).map(|_| None).collect();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, j) in jobs.iter().enumerate() {
        match groups.iter_mut().find(|g| {
            let f = &jobs[g[0]];
            f.gains.controller() == j.gains.controller() && f.scenario.ticks == j.scenario.ticks
        }) {
            Some(g) => g.push(i),
            None => groups.push(vec![i]),
        }
    }
    let n = path.lanes();
    for g in groups {
        for chunk in g.chunks(n) {
            let group: Vec<Job> = (0..n)
                .map(|l| jobs[chunk[l.min(chunk.len() - 1)]].clone())
                .collect();
            let results = path.run(&group, options, record);
            for (l, r) in results.into_iter().enumerate().take(chunk.len()) {
                out[chunk[l]] = Some(r);
            }
        }
    }
    out.into_iter().map(|r| r.expect("every job ran")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::structures::ControllerId;
    use crate::GainSet;
    use arm::ScenarioId;

    #[test]
    fn paper_fofpd_fopid_tracks() {
        let g = GainSet::resolve("paper", ControllerId::FofpdFopid)
            .unwrap()
            .gains;
        let out = simulate(
            &g,
            &ScenarioId::Tracking.scenario(),
            ControlOptions::default(),
            true,
        );
        assert!(!out.metrics.divergent, "{:?}", out.metrics);
        assert_eq!(out.trajectory.len(), 10_001);
        let itse = out.metrics.itse.unwrap();
        assert!(itse > 0.0 && itse < 1e-2, "{itse}");
        // The arm ends on the reference.
        assert!(out.trajectory.last().unwrap().e.norm() < 1e-2);
    }

    #[test]
    fn spec_divergent_paper_sets_diverge() {
        // SPEC §7: under this page tb-fofpid and iofpd-iopid's Table III sets diverge.
        for id in [ControllerId::TbFofpid, ControllerId::IofpdIopid] {
            let g = GainSet::resolve("paper", id).unwrap().gains;
            let m = simulate(
                &g,
                &ScenarioId::Tracking.scenario(),
                ControlOptions::default(),
                false,
            )
            .metrics;
            assert!(
                m.divergent && m.stop_s.is_some() && m.itse.is_none(),
                "{id}: {m:?}"
            );
        }
    }

    #[test]
    fn score_agrees_with_simulate_and_cuts_off() {
        let g = GainSet::resolve("paper", ControllerId::FofpdI)
            .unwrap()
            .gains;
        let s = ScenarioId::Tracking.scenario();
        let full = simulate(&g, &s, ControlOptions::default(), false)
            .metrics
            .itse
            .unwrap();
        assert_eq!(
            score(&g, &s, ControlOptions::default(), f64::INFINITY),
            Score::Stable { itse: full }
        );
        match score(&g, &s, ControlOptions::default(), full / 2.0) {
            Score::Exceeded { partial_itse } => {
                assert!(partial_itse > full / 2.0 && partial_itse <= full)
            }
            other => panic!("{other:?}"),
        }
        let d = GainSet::resolve("paper", ControllerId::IofpdIopid)
            .unwrap()
            .gains;
        let stop = simulate(&d, &s, ControlOptions::default(), false)
            .metrics
            .stop_s
            .unwrap();
        assert_eq!(
            score(&d, &s, ControlOptions::default(), f64::INFINITY),
            Score::Divergent { stop_s: stop }
        );
    }

    /// Lane `l` of a batch: the shipped tuned gains scaled a little, so four lanes differ.
    fn lane_gains(id: ControllerId, l: usize) -> Gains {
        let base = GainSet::resolve("tuned", id).unwrap();
        let mut x = base.flat();
        let names = id.param_names();
        for (k, v) in x.iter_mut().enumerate() {
            let order = ControllerId::is_order(names[k % names.len()]);
            let f = 1.0 + 0.03 * l as f64;
            *v = if order { (*v * f).min(0.99) } else { *v * f };
        }
        GainSet::from_flat(id, &x).unwrap().gains
    }

    /// Every structure (and Grünwald–Letnikov), on every batch path this CPU has: nine jobs
    /// (so both lane widths get a padded group) with nine gain sets over four
    /// scenarios: every sample, the metrics and the scores are bit for bit the scalar runs'.
    #[test]
    fn batched_lanes_equal_scalar_runs_for_every_structure() {
        let scen = [
            ScenarioId::Tracking,
            ScenarioId::Combined,
            ScenarioId::Disturbance,
            ScenarioId::MassVariation,
        ];
        let mut cases: Vec<(ControllerId, ControlOptions)> = ControllerId::ALL
            .iter()
            .map(|id| (*id, ControlOptions::default()))
            .collect();
        cases.push((
            ControllerId::FofpdFopid,
            ControlOptions {
                method: crate::FractionalMethod::GrunwaldLetnikov { memory: 200 },
                feedforward: true,
            },
        ));
        for (id, options) in cases {
            let mut jobs: Vec<Job> = (0..9)
                .map(|l| {
                    let mut scenario = scen[l % 4].scenario();
                    scenario.ticks = 1500;
                    Job {
                        gains: lane_gains(id, l),
                        scenario,
                        cutoff: f64::INFINITY,
                    }
                })
                .collect();
            // One lane with a cut-off it will pass, to see the lanes stop independently.
            jobs[1].cutoff = 1e-9;
            for path in BatchPath::available() {
                let batch = run_batch_with(path, &jobs, options, true);
                for (l, job) in jobs.iter().enumerate() {
                    let one = simulate(&job.gains, &job.scenario, options, true);
                    let (bscore, bout) = &batch[l];
                    let sc = score(&job.gains, &job.scenario, options, job.cutoff);
                    assert_eq!(*bscore, sc, "{id} lane {l} {path:?}");
                    if job.cutoff.is_finite() {
                        continue;
                    }
                    assert_eq!(bout.trajectory.len(), one.trajectory.len(), "{id} lane {l}");
                    for (a, b) in bout.trajectory.iter().zip(&one.trajectory) {
                        for r in 0..3 {
                            assert_eq!(
                                a.q[r].to_bits(),
                                b.q[r].to_bits(),
                                "{id} lane {l} k {}",
                                a.k
                            );
                            assert_eq!(a.dq[r].to_bits(), b.dq[r].to_bits());
                            assert!(
                                a.tau[r].to_bits() == b.tau[r].to_bits()
                                    || (a.tau[r].is_nan() && b.tau[r].is_nan())
                            );
                        }
                    }
                    assert_eq!(bout.metrics, one.metrics, "{id} lane {l} {path:?}");
                }
            }
        }
    }

    #[test]
    fn runs_are_deterministic() {
        let g = GainSet::resolve("paper", ControllerId::ObFofpid)
            .unwrap()
            .gains;
        let s = ScenarioId::Combined.scenario();
        let a = simulate(&g, &s, ControlOptions::default(), false).metrics;
        let b = simulate(&g, &s, ControlOptions::default(), false).metrics;
        assert_eq!(a.itse.map(f64::to_bits), b.itse.map(f64::to_bits));
    }
}
