//! The loop, once: per tick the plant side is measured, the controller steps, every lane's
//! sample goes to the metrics and to a visitor, the plant side steps. The same function runs
//! one scalar run (`R = f64`, the functions fofpidd and plant-sim call) and a batch of runs in
//! SIMD lanes (`R` = 4 or 8 × f64, with per-ISA stages).

use arm::lanes::{LaneState, Real};
use arm::{reference, ArmParams, Plant, Scenario, TS};
use control::metrics::{Itse, MetricsAccumulator, RunMetrics, Verdict};
use control::switching::{Handover, Transfer};
use control::{ControlOptions, Controller, Gains};
use hardware::noise::Tape;
use hardware::{HardwarePlant, PlantDesc};
use nalgebra::Vector3;

use crate::batch::Job;
use crate::kernels::Kernels;

/// One sample of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub k: u64,
    pub t: f64,
    pub theta_r: Vector3<f64>,
    /// The state as measured (the true state on the ideal plant).
    pub q: Vector3<f64>,
    pub dq: Vector3<f64>,
    pub e: Vector3<f64>,
    /// Torque command computed at this sample (NaN at the final measurement).
    pub tau: Vector3<f64>,
}

/// A finished run: its metrics and, if asked for, every sample.
#[derive(Clone, Debug)]
pub struct RunOutcome {
    /// On the states as measured (what a real system records; the true states on the ideal
    /// arm).
    pub metrics: RunMetrics,
    /// On a plant file's rig: the ITSE of the arm's true states, what the arm did (to the
    /// run's stop; `None` on the ideal arm, where it is `metrics.itse`, or if it diverged).
    pub true_itse: Option<f64>,
    pub trajectory: Vec<Sample>,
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

/// What the controller runs against: the plant side, and the controller's model of it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Rig {
    /// The hardware stand-in's plant (sensors, drives, friction, faults; a plant file), or
    /// `None` for the specification's ideal arm. The metrics are taken on what the controller
    /// measures, as a real system records them.
    pub hardware: Option<PlantDesc>,
    /// The feedback linearisation's model, or `None` for Table I's (SPEC §8).
    pub nominal: Option<ArmParams>,
}

impl Rig {
    /// The specification's ideal arm and model.
    pub const IDEAL: Rig = Rig {
        hardware: None,
        nominal: None,
    };

    /// The stand-in's plant of `desc`.
    pub fn hardware(desc: PlantDesc) -> Rig {
        Rig {
            hardware: Some(desc),
            nominal: None,
        }
    }

    /// `scenario` on this rig's arm: a plant file's arm with the scenario's own changes
    /// ([`PlantDesc::apply`]); the loop runs this, so give it the scenario as it is.
    pub fn scenario(&self, scenario: &Scenario) -> Scenario {
        match &self.hardware {
            Some(d) => d.apply(scenario),
            None => *scenario,
        }
    }
}

/// The plant side of the loop: measured once per tick, then stepped with the tick's torque
/// (with the kernels' plant step, for the lanes' instruction set).
pub trait PlantSide<R: Real> {
    fn measure(&mut self) -> (Vector3<R>, Vector3<R>);
    /// The arm's true angles now (before `measure` shapes them).
    fn truth(&self) -> Vector3<R>;
    fn step(&mut self, tau: &Vector3<R>, kernels: &Kernels<R>);
}

/// The ideal arm: measured exactly.
impl<R: Real> PlantSide<R> for Plant<R> {
    #[inline(always)]
    fn measure(&mut self) -> (Vector3<R>, Vector3<R>) {
        let s = self.state();
        (s.q, s.dq)
    }
    #[inline(always)]
    fn truth(&self) -> Vector3<R> {
        self.state().q
    }
    #[inline(always)]
    fn step(&mut self, tau: &Vector3<R>, kernels: &Kernels<R>) {
        kernels.integrate(self, tau);
    }
}

/// The stand-in's plant, exactly as plant-sim runs it.
impl<R: Real> PlantSide<R> for HardwarePlant<R> {
    #[inline(always)]
    fn measure(&mut self) -> (Vector3<R>, Vector3<R>) {
        HardwarePlant::measure(self)
    }
    #[inline(always)]
    fn truth(&self) -> Vector3<R> {
        self.state().q
    }
    #[inline(always)]
    fn step(&mut self, tau: &Vector3<R>, kernels: &Kernels<R>) {
        self.step_by(tau, |p, applied| kernels.integrate(p, applied));
    }
}

/// The controller side of the loop: one controller (every batch), or one with switches
/// during the run (scalar; [`simulate_switched`]).
pub trait ControlSide<R: Real> {
    /// The torque of tick `k` for error `e` (reference velocity `dr`, acceleration `ddr`).
    #[allow(clippy::too_many_arguments)]
    fn control(
        &mut self,
        k: u64,
        e: &Vector3<R>,
        q: &Vector3<R>,
        dq: &Vector3<R>,
        dr: &Vector3<R>,
        ddr: &Vector3<R>,
        kernels: &Kernels<R>,
    ) -> Vector3<R>;
}

impl<R: Real> ControlSide<R> for Controller<R> {
    #[inline(always)]
    fn control(
        &mut self,
        _k: u64,
        e: &Vector3<R>,
        q: &Vector3<R>,
        dq: &Vector3<R>,
        dr: &Vector3<R>,
        ddr: &Vector3<R>,
        kernels: &Kernels<R>,
    ) -> Vector3<R> {
        kernels.control(self, e, q, dq, dr, ddr)
    }
}

/// A switch during a run: from tick `tick` on, the controller of `gains` (another structure,
/// or the same with new gains) takes over by `transfer` ([`control::switching`]), exactly as
/// fofpidd's cycle does it on the state of that tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Switch {
    pub tick: u64,
    pub gains: Gains,
    pub transfer: Transfer,
}

/// A controller with its switches, in tick order.
struct Switching<'a> {
    active: Controller,
    outgoing: Option<(Controller, Handover)>,
    switches: &'a [Switch],
    options: ControlOptions,
    nominal: Option<ArmParams>,
    e_prev: Vector3<f64>,
}

/// One run, never moved ([`drive`] moves runs only between batches of several lanes).
impl LaneState for Switching<'_> {
    fn copy_lane(&mut self, _i: usize, _src: &Self, _j: usize) {
        unreachable!("a switched run is a batch of one")
    }
}

impl ControlSide<f64> for Switching<'_> {
    fn control(
        &mut self,
        k: u64,
        e: &Vector3<f64>,
        q: &Vector3<f64>,
        dq: &Vector3<f64>,
        dr: &Vector3<f64>,
        ddr: &Vector3<f64>,
        _kernels: &Kernels<f64>,
    ) -> Vector3<f64> {
        if let Some((next, rest)) = self.switches.split_first() {
            if next.tick == k {
                self.switches = rest;
                let mut new = Controller::new(&next.gains, TS, self.options);
                if let Some(m) = self.nominal {
                    new.set_model(m);
                }
                // A ramp still going is cut short: its incoming controller goes out now.
                let old = std::mem::replace(&mut self.active, new);
                self.outgoing = Some((old, Handover::new(next.transfer)));
            }
        }
        let tau = match self.outgoing.as_mut() {
            None => self.active.step(e, q, dq, dr, ddr),
            Some((old, h)) => {
                let (v, done) = h.step(old, &mut self.active, &self.e_prev, e, ddr);
                if done {
                    self.outgoing = None;
                }
                self.active.torque(q, dq, dr, &v)
            }
        };
        self.e_prev = *e;
        tau
    }
}

/// What the loop tells its caller after every sample of every run still going: `(run, sample,
/// verdict, metrics so far)`, `run` the job's index (whichever lane it is in now); returning
/// false stops that run. One indirect call per run and tick, so the loop is compiled once per
/// lane type whoever visits.
pub type Visit<'a> = dyn FnMut(usize, &Sample, Verdict, &MetricsAccumulator) -> bool + 'a;

/// The loop itself, for runs of one length in batches of `R::LANES` lanes (one batch of one
/// for `f64`) that advance together, tick by tick. Run `r` starts in lane `r % LANES` of batch
/// `r / LANES`; lanes past the last run hold copies and are never looked at. A lane whose run
/// stopped (its visitor said so, it diverged, or it reached its last sample) is still
/// computed with its batch, but no longer looked at; a batch with no run left is no longer
/// computed. Whenever the runs left fit into one batch fewer, the batch with the fewest is
/// emptied into the others' free lanes ([`LaneState`]: at the same tick, so a moved run goes
/// on to the bit): a scoring pass whose runs stop at different ticks keeps its lanes full.
/// The loop ends when every run has stopped. Returns each run's metrics at its stop. Always
/// inlined into [`lanes`]: the loop is small (its stages are the kernels' out-of-line
/// functions), and in a batch it must be compiled with the lanes' instructions, like
/// everything else that touches them.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn drive<R: Real, P: PlantSide<R> + LaneState, C: ControlSide<R> + LaneState>(
    plants: &mut [P],
    ctrls: &mut [C],
    runs: usize,
    kernels: &Kernels<R>,
    ticks: u64,
    visit: &mut Visit<'_>,
    truth: Option<&mut [Itse]>,
) -> Vec<MetricsAccumulator> {
    let n = R::LANES;
    assert_eq!(plants.len(), ctrls.len(), "one controller per plant");
    assert!(runs <= plants.len() * n, "a lane for every run");
    let mut metrics: Vec<MetricsAccumulator> =
        (0..runs).map(|_| MetricsAccumulator::new(TS)).collect();
    // The run in each lane of each batch (`batch · LANES + lane`), while it goes on.
    let mut slots: Vec<Option<usize>> = (0..plants.len() * n)
        .map(|s| (s < runs).then_some(s))
        .collect();
    let mut live: Vec<bool> = (0..plants.len()).map(|b| b * n < runs).collect();
    let lane = |v: &Vector3<R>, i: usize| Vector3::new(v[0].lane(i), v[1].lane(i), v[2].lane(i));
    let mut truth = truth;
    for k in 0..=ticks {
        let t = k as f64 * TS;
        let r = reference::at(t);
        let theta_r = r.theta;
        let (dr, ddr) = (r.dtheta.map(R::splat), r.ddtheta.map(R::splat));
        let last = k == ticks;
        for (b, (plant, ctrl)) in plants.iter_mut().zip(ctrls.iter_mut()).enumerate() {
            if !live[b] {
                continue;
            }
            let q_true = truth.is_some().then(|| plant.truth());
            let (q, dq) = plant.measure();
            let e = q - theta_r.map(R::splat);
            let tau = if last {
                Vector3::repeat(R::splat(f64::NAN))
            } else {
                ctrl.control(k, &e, &q, &dq, &dr, &ddr, kernels)
            };
            let mut going = false;
            for (i, slot) in slots[b * n..(b + 1) * n].iter_mut().enumerate() {
                let Some(run) = *slot else { continue };
                let sample = Sample {
                    k,
                    t,
                    theta_r,
                    q: lane(&q, i),
                    dq: lane(&dq, i),
                    e: lane(&e, i),
                    tau: lane(&tau, i),
                };
                if let (Some(acc), Some(qt)) = (truth.as_deref_mut(), &q_true) {
                    acc[run].push(&(lane(qt, i) - theta_r));
                }
                let m = &mut metrics[run];
                let verdict = m.push(
                    &sample.e,
                    &sample.q,
                    &sample.dq,
                    (!last).then_some(&sample.tau),
                );
                if !visit(run, &sample, verdict, m) || verdict == Verdict::Diverged || last {
                    *slot = None;
                } else {
                    going = true;
                }
            }
            if going {
                plant.step(&tau, kernels);
            } else {
                live[b] = false;
            }
        }
        if !live.iter().any(|l| *l) {
            break;
        }
        compact(plants, ctrls, &mut slots, &mut live, n);
    }
    metrics
}

/// Empties batches into the others' free lanes while the runs left fit into one batch fewer
/// (the one with the fewest runs first; see [`drive`]).
#[inline(always)]
fn compact<P: LaneState, C: LaneState>(
    plants: &mut [P],
    ctrls: &mut [C],
    slots: &mut [Option<usize>],
    live: &mut [bool],
    n: usize,
) {
    loop {
        let count = |b: usize| slots[b * n..(b + 1) * n].iter().flatten().count();
        let batches = live.iter().filter(|l| **l).count();
        let runs: usize = (0..live.len()).filter(|&b| live[b]).map(count).sum();
        if batches < 2 || runs > (batches - 1) * n {
            return;
        }
        let Some(from) = (0..live.len())
            .filter(|&b| live[b])
            .min_by_key(|&b| count(b))
        else {
            return;
        };
        live[from] = false;
        for j in 0..n {
            let Some(run) = slots[from * n + j] else {
                continue;
            };
            let to = (0..slots.len())
                .find(|&s| live[s / n] && slots[s].is_none())
                .expect("the runs left fit into the other batches");
            let (b, i) = (to / n, to % n);
            let (dst, src) = pair(plants, b, from);
            dst.copy_lane(i, src, j);
            let (dst, src) = pair(ctrls, b, from);
            dst.copy_lane(i, src, j);
            slots[to] = Some(run);
            slots[from * n + j] = None;
        }
    }
}

/// `&mut v[a]` and `&v[b]`, `a ≠ b`.
fn pair<T>(v: &mut [T], a: usize, b: usize) -> (&mut T, &T) {
    assert_ne!(a, b, "two different batches");
    if a < b {
        let (x, y) = v.split_at_mut(b);
        (&mut x[a], &y[0])
    } else {
        let (x, y) = v.split_at_mut(a);
        (&mut y[0], &x[b])
    }
}

/// The scoring visit of one lane: stop at divergence or once the ITSE passes `cutoff`.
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

/// Jobs of one structure and one length on `rig`, in batches of `R::LANES` that advance
/// together ([`drive`]): each job's score against its cut-off and its outcome (with every
/// sample when `record`). One instantiation per lane type: the scalar one behind [`simulate`]
/// and [`score`] (one job), and one inside each batch path's `#[target_feature]` entry
/// ([`crate::kernels`]).
#[inline(always)]
pub(crate) fn lanes<R: Real>(
    jobs: &[Job],
    rig: &Rig,
    options: ControlOptions,
    record: bool,
    kernels: &Kernels<R>,
) -> Vec<(Score, RunOutcome)> {
    assert!(!jobs.is_empty(), "at least one job");
    let mut ctrls: Vec<Controller<R>> = (0..jobs.len().div_ceil(R::LANES))
        .map(|b| {
            let gains: Vec<Gains> = batch_jobs(jobs, R::LANES, b).map(|j| j.gains).collect();
            let mut ctrl = Controller::<R>::lanes(&gains, TS, options);
            if let Some(m) = rig.nominal {
                ctrl.set_model(m);
            }
            ctrl
        })
        .collect();
    lanes_with(jobs, rig, record, kernels, &mut ctrls)
}

/// The job in each of the `n` lanes of batch `b`: `jobs[b·n + l]`, and past the last job
/// copies of the batch's first (computed, never looked at).
fn batch_jobs(jobs: &[Job], n: usize, b: usize) -> impl Iterator<Item = &Job> {
    (b * n..(b + 1) * n).map(move |j| &jobs[if j < jobs.len() { j } else { b * n }])
}

/// [`lanes`] with the controller side given, one per batch of `R::LANES` jobs.
#[inline(always)]
fn lanes_with<R: Real, C: ControlSide<R> + LaneState>(
    jobs: &[Job],
    rig: &Rig,
    record: bool,
    kernels: &Kernels<R>,
    ctrls: &mut [C],
) -> Vec<(Score, RunOutcome)> {
    let ticks = jobs[0].scenario.ticks;
    assert!(
        jobs.iter().all(|j| j.scenario.ticks == ticks),
        "one run length per batch"
    );
    let scenarios: Vec<Vec<Scenario>> = (0..ctrls.len())
        .map(|b| {
            batch_jobs(jobs, R::LANES, b)
                .map(|j| rig.scenario(&j.scenario))
                .collect()
        })
        .collect();
    let mut stops: Vec<Option<Score>> = vec![None; jobs.len()];
    let mut trajectories: Vec<Vec<Sample>> = (0..jobs.len())
        .map(|_| Vec::with_capacity(if record { ticks as usize + 1 } else { 0 }))
        .collect();
    let mut visit = |i: usize, s: &Sample, verdict: Verdict, m: &MetricsAccumulator| {
        if record {
            trajectories[i].push(*s);
        }
        score_visit(&mut stops[i], jobs[i].cutoff, s, verdict, m)
    };
    let mut truth = vec![Itse::new(TS); jobs.len()];
    let metrics = match &rig.hardware {
        None => drive(
            &mut scenarios
                .iter()
                .map(|s| Plant::<R>::of_scenarios(s))
                .collect::<Vec<_>>(),
            ctrls,
            jobs.len(),
            kernels,
            ticks,
            &mut visit,
            None,
        ),
        Some(desc) => drive(
            &mut hardware_batches(desc, &scenarios, ticks),
            ctrls,
            jobs.len(),
            kernels,
            ticks,
            &mut visit,
            Some(&mut truth),
        ),
    };
    (0..jobs.len())
        .map(|i| {
            let score = stops[i].unwrap_or(Score::Stable {
                itse: metrics[i].partial_itse(),
            });
            let metrics = metrics[i].finish();
            let outcome = RunOutcome {
                true_itse: (rig.hardware.is_some() && !metrics.divergent).then(|| truth[i].value()),
                metrics,
                trajectory: std::mem::take(&mut trajectories[i]),
            };
            (score, outcome)
        })
        .collect()
}

/// The stand-in's plant of `desc` for each batch of `scenarios`. Every batch measures through
/// the same noise (one realisation per rig): with more than one, the draws of a whole run are
/// recorded once and each batch's sensors replay them (the same samples, drawn once instead
/// of once per batch).
fn hardware_batches<R: Real>(
    desc: &PlantDesc,
    scenarios: &[Vec<Scenario>],
    ticks: u64,
) -> Vec<HardwarePlant<R>> {
    // At most 8 MB of draws: a longer run's batches draw the rest each (past a tape's end its
    // generators go on by themselves, with the same samples).
    const MAX_DRAWS: usize = 1 << 20;
    let sensor = &desc.sensor;
    let draws = sensor
        .draws_per_step()
        .saturating_mul(ticks as usize + 1)
        .min(MAX_DRAWS);
    let tape = (scenarios.len() > 1 && draws > 0).then(|| Tape::record(sensor.seed, draws));
    scenarios
        .iter()
        .map(|s| {
            let mut plant = HardwarePlant::<R>::lanes(desc, s);
            if let Some(tape) = &tape {
                plant.sensor.replay(tape);
            }
            plant
        })
        .collect()
}

/// One job on the scalar path: its score and outcome, as a batch lane gives them.
pub(crate) fn scalar(
    job: &Job,
    rig: &Rig,
    options: ControlOptions,
    record: bool,
) -> (Score, RunOutcome) {
    lanes::<f64>(
        std::slice::from_ref(job),
        rig,
        options,
        record,
        &Kernels::scalar(),
    )
    .swap_remove(0)
}

/// One run of `scenario` with `gains` on `rig`, to its end (or its divergence); `record`
/// keeps every sample.
pub fn simulate(
    gains: &Gains,
    scenario: &Scenario,
    rig: &Rig,
    options: ControlOptions,
    record: bool,
) -> RunOutcome {
    let job = Job {
        gains: *gains,
        scenario: *scenario,
        cutoff: f64::INFINITY,
    };
    scalar(&job, rig, options, record).1
}

/// [`simulate`] with `switches` during the run (in tick order; each one's tick within the
/// run): what fofpidd does when told to switch at those states, to the bit.
pub fn simulate_switched(
    gains: &Gains,
    scenario: &Scenario,
    rig: &Rig,
    options: ControlOptions,
    switches: &[Switch],
    record: bool,
) -> RunOutcome {
    assert!(
        switches.windows(2).all(|w| w[0].tick < w[1].tick),
        "switches in tick order, one per tick"
    );
    let job = Job {
        gains: *gains,
        scenario: *scenario,
        cutoff: f64::INFINITY,
    };
    let mut active = Controller::new(gains, TS, options);
    if let Some(m) = rig.nominal {
        active.set_model(m);
    }
    let mut ctrl = Switching {
        active,
        outgoing: None,
        switches,
        options,
        nominal: rig.nominal,
        e_prev: Vector3::zeros(),
    };
    let mut out = lanes_with(
        &[job],
        rig,
        record,
        &Kernels::scalar(),
        std::slice::from_mut(&mut ctrl),
    );
    out.swap_remove(0).1
}

/// The ITSE of a run on `rig`, stopping early once it exceeds `cutoff` (ITSE only grows, so
/// such a run can never come in under it).
pub fn score(
    gains: &Gains,
    scenario: &Scenario,
    rig: &Rig,
    options: ControlOptions,
    cutoff: f64,
) -> Score {
    let job = Job {
        gains: *gains,
        scenario: *scenario,
        cutoff,
    };
    scalar(&job, rig, options, false).0
}

/// The sensor floor of a plant file: the ITSE of the reference itself as `desc`'s sensors
/// measure it (quantisation, noise with the file's seed, delay, velocity by differencing),
/// against the reference, over `scenario`'s length. What an exact tracker would be scored at
/// through those sensors: no controller measured through them can be expected to do much
/// better.
pub fn sensor_floor(desc: &PlantDesc, scenario: &Scenario) -> f64 {
    sensor_floor_ticks(desc, scenario.ticks)
}

/// [`sensor_floor`] over `ticks` periods: all it depends on besides the plant file, so one
/// value serves every scenario of that length.
pub fn sensor_floor_ticks(desc: &PlantDesc, ticks: u64) -> f64 {
    let mut sensor = hardware::sensor::Sensor::<f64>::new(desc.sensor, TS);
    let mut itse = Itse::new(TS);
    for k in 0..=ticks {
        let t = k as f64 * TS;
        let r = reference::at(t);
        let (q, _) = sensor.step(&r.theta, &r.dtheta);
        itse.push(&(q - r.theta));
    }
    itse.value()
}
