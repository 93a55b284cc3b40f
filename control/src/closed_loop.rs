//! The ideal closed loop of SPEC §4, in one process: at tick `k` the state is measured, the
//! controller computes `τ_k` from `e_k = q_k − θr(t_k)`, the plant integrates `[t_k, t_{k+1}]`.
//! Ticks `0..K−1` apply torques; the state at `K` is measured for the metrics only.
//!
//! The IPC system runs exactly these operations, split across processes, so a lockstep run
//! reproduces `simulate` bit for bit.

use arm::{reference, Scenario, TS};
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

/// The loop itself, once for every user: `visit` sees each sample and the metrics after it,
/// and returns false to stop early. Returns the metrics at the stop.
fn drive(
    gains: &Gains,
    scenario: &Scenario,
    options: ControlOptions,
    mut visit: impl FnMut(&Sample, Verdict, &MetricsAccumulator) -> bool,
) -> MetricsAccumulator {
    let mut plant = scenario.plant();
    let mut ctrl = Controller::new(gains, TS, options);
    let mut metrics = MetricsAccumulator::new(TS);
    for k in 0..=scenario.ticks {
        let s = plant.state();
        let t = k as f64 * TS;
        let theta_r = reference::theta(t);
        let e = s.q - theta_r;
        let last = k == scenario.ticks;
        let tau = if last {
            Vector3::repeat(f64::NAN)
        } else {
            ctrl.step(&e, &s.q, &s.dq, &reference::ddtheta(t))
        };
        let verdict = metrics.push(&e, &s.q, &s.dq, (!last).then_some(&tau));
        let sample = Sample {
            k,
            t,
            theta_r,
            q: s.q,
            dq: s.dq,
            e,
            tau,
        };
        if !visit(&sample, verdict, &metrics) || verdict == Verdict::Diverged || last {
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
    let metrics = drive(gains, scenario, options, |s, _, _| {
        if record {
            trajectory.push(*s);
        }
        true
    });
    RunOutcome {
        metrics: metrics.finish(),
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

/// The ITSE of a run, stopping early once it exceeds `cutoff` (ITSE only grows, so such a run
/// can never come in under it).
pub fn score(gains: &Gains, scenario: &Scenario, options: ControlOptions, cutoff: f64) -> Score {
    let mut stop = None;
    let metrics = drive(gains, scenario, options, |s, verdict, m| {
        if verdict == Verdict::Diverged {
            stop = Some(Score::Divergent { stop_s: s.t });
        } else if m.partial_itse() > cutoff {
            stop = Some(Score::Exceeded {
                partial_itse: m.partial_itse(),
            });
        }
        stop.is_none()
    });
    stop.unwrap_or(Score::Stable {
        itse: metrics.partial_itse(),
    })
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
