//! `fofpidctl tune`: MVPA over a controller's gains, scored by offline simulation (SPEC §10).

use std::sync::atomic::{AtomicU64, Ordering};

use arm::{Scenario, ScenarioId};
use control::gains::FrictionTerms;
use control::{ControlOptions, ControllerId, GainSet};
use engine::{run_batch_with, score, BatchPath, Job, Rig, Score};

use crate::mvpa::{Bounds, Objective};
use crate::{ResearchError, Result};

/// Score of a divergent run: `1e6 · (2 − stop_s/10)`, worse than any stable run, better the
/// longer it survived.
pub fn divergence_penalty(survived_s: f64) -> f64 {
    1e6 * (2.0 - survived_s / 10.0)
}

/// What a tuning run minimises.
#[derive(Clone, Debug, PartialEq)]
pub enum ObjectiveKind {
    /// The paper's: ITSE of `tracking`.
    Tracking,
    /// Sum of ITSE over the scenarios.
    Sum(Vec<ScenarioId>),
    /// Largest ratio of ITSE to the paper's ITSE for the same controller and scenario.
    WorstRatio(Vec<ScenarioId>),
    /// ITSE of `tracking`, among the candidates at or below the paper's ITSE on each listed
    /// scenario; others score `1 + worst ratio` (> 2, so every feasible candidate beats every
    /// infeasible one, and the search first descends into the feasible region).
    TrackingWithin(Vec<ScenarioId>),
}

impl std::str::FromStr for ObjectiveKind {
    type Err = ResearchError;
    fn from_str(s: &str) -> Result<Self> {
        let bad = |why: String| ResearchError::invalid(format!("--objective `{s}`"), why);
        let (kind, list) = s.split_once(':').unwrap_or((s, "all"));
        let scenarios = || -> Result<Vec<ScenarioId>> {
            if list == "all" {
                return Ok(ScenarioId::ALL.to_vec());
            }
            list.split(',')
                .map(|x| {
                    x.trim()
                        .parse::<ScenarioId>()
                        .map_err(|e| bad(e.to_string()))
                })
                .collect()
        };
        Ok(match kind {
            "tracking" => ObjectiveKind::Tracking,
            "sum" => ObjectiveKind::Sum(scenarios()?),
            "worst-ratio" => ObjectiveKind::WorstRatio(scenarios()?),
            "tracking-within" => ObjectiveKind::TrackingWithin(
                scenarios()?.into_iter().filter(|s| *s != ScenarioId::Tracking).collect(),
            ),
            _ => return Err(bad("valid: tracking, sum[:SCENARIOS], worst-ratio[:SCENARIOS], tracking-within[:SCENARIOS] (SCENARIOS: all or a comma list)".into())),
        })
    }
}

impl ObjectiveKind {
    pub fn describe(&self) -> String {
        let list = |v: &[ScenarioId]| v.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(",");
        match self {
            ObjectiveKind::Tracking => "tracking".into(),
            ObjectiveKind::Sum(v) => format!("sum:{}", list(v)),
            ObjectiveKind::WorstRatio(v) => format!("worst-ratio:{}", list(v)),
            ObjectiveKind::TrackingWithin(v) => format!("tracking-within:{}", list(v)),
        }
    }
}

/// The arm as an MVPA objective: a point is the three joints' parameters, joint 1 first.
pub struct ArmObjective {
    pub controller: ControllerId,
    pub kind: ObjectiveKind,
    pub options: ControlOptions,
    scenarios: Vec<(Scenario, f64)>,
    pub stable: AtomicU64,
    pub evaluations: AtomicU64,
    /// How candidates are simulated: in SIMD lanes on this path, or one by one (`None`).
    pub path: Option<BatchPath>,
    /// A point is one joint's parameters, used for all three (SPEC §10's tied option).
    pub tie_joints: bool,
    /// What the candidates run against: the specification's ideal plant, or a plant file's
    /// hardware (and the controller's nominal model) with one noise realisation per rig
    /// (`--seeds K`: the file's seed, seed + 1, …); in SIMD lanes either way.
    pub rigs: Vec<Rig>,
    /// How the scores of several rigs combine.
    pub over_seeds: OverSeeds,
    /// A derivative filter cut-off (rad/s, one for all joints) as the point's last
    /// coordinate (`--tune-filter`).
    pub tune_filter: bool,
    /// Per rig, how many times its sensor floor it may score before it counts as much as a
    /// rig at its floor under [`OverSeeds::WorstFloorRatio`] (`--margin-tolerance` for the
    /// delay-margin rigs); empty for 1 on every rig.
    pub tolerances: Vec<f64>,
    /// The friction compensation every candidate carries (fixed, not tuned:
    /// `--compensate-friction` takes the plant file's friction); none by default.
    pub friction: [FrictionTerms; 3],
}

/// The friction compensation of a plant file's `[friction]`: its coefficients as the
/// controller's nominal ones (a term the file does not have, absent).
pub fn friction_of(desc: &hardware::PlantDesc) -> [FrictionTerms; 3] {
    let f = desc.friction;
    [0, 1, 2].map(|j| FrictionTerms {
        viscous: (f.viscous[j] != 0.0).then_some(f.viscous[j]),
        coulomb: (f.coulomb[j] != 0.0).then_some(f.coulomb[j]),
    })
}

/// How `tune --plant FILE --seeds K` combines the K noise realisations' scores.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum OverSeeds {
    /// Their mean.
    #[default]
    Mean,
    /// The worst of them.
    Worst,
    /// The worst of their ratios to their rig's sensor floor (the reference's own ITSE through
    /// that rig's sensors, `engine::sensor_floor`): with a delay margin, the file's plant and
    /// the later-measuring one are each held to what their sensors allow.
    WorstFloorRatio,
}

impl OverSeeds {
    pub fn as_str(self) -> &'static str {
        match self {
            OverSeeds::Mean => "mean",
            OverSeeds::Worst => "worst",
            OverSeeds::WorstFloorRatio => "worst-floor-ratio",
        }
    }
}

/// The box of `--tune-filter`'s cut-off, rad/s: from well below the loop's bandwidth to the
/// largest cut-off a gain file accepts (just under the 1 kHz cycle's Nyquist rate).
pub const FILTER_BOX: (f64, f64) = (20.0, 3000.0);

impl ArmObjective {
    /// Every scenario of the objective shortened to its first `ticks` control periods (quick
    /// checks: the scores are those of the shortened runs, not the paper's).
    pub fn with_ticks(mut self, ticks: u64) -> Self {
        for s in &mut self.scenarios {
            s.0.ticks = ticks;
        }
        self
    }

    pub fn new(controller: ControllerId, kind: ObjectiveKind, options: ControlOptions) -> Self {
        let ids = match &kind {
            ObjectiveKind::Tracking => vec![ScenarioId::Tracking],
            ObjectiveKind::Sum(v) | ObjectiveKind::WorstRatio(v) => v.clone(),
            ObjectiveKind::TrackingWithin(v) => std::iter::once(ScenarioId::Tracking)
                .chain(v.iter().copied().filter(|s| *s != ScenarioId::Tracking))
                .collect(),
        };
        let scenarios = ids
            .into_iter()
            .map(|id| (id.scenario(), crate::paper::itse(controller, id)))
            .collect();
        ArmObjective {
            controller,
            kind,
            options,
            scenarios,
            stable: AtomicU64::new(0),
            evaluations: AtomicU64::new(0),
            path: Some(BatchPath::best()),
            tie_joints: false,
            rigs: vec![Rig::IDEAL],
            over_seeds: OverSeeds::Mean,
            tune_filter: false,
            tolerances: Vec::new(),
            friction: [FrictionTerms::default(); 3],
        }
    }

    /// The gain set of a point (three joints' parameters, or one joint's when tied).
    pub fn gains(&self, x: &[f64]) -> Result<GainSet> {
        let (x, cutoff) = match (self.tune_filter, x.split_last()) {
            (true, Some((c, rest))) => (rest, Some(*c)),
            _ => (x, None),
        };
        let set = if self.tie_joints {
            let three: Vec<f64> = (0..3).flat_map(|_| x.iter().copied()).collect();
            GainSet::from_flat(self.controller, &three)?
        } else {
            GainSet::from_flat(self.controller, x)?
        };
        let mut gains = set.gains.with_friction(self.friction);
        if let Some(c) = cutoff {
            gains = gains.with_filters([Some(c); 3]);
        }
        Ok(GainSet::new(gains, "values")?)
    }
}

impl ArmObjective {
    /// The objective of SPEC §10 for each candidate, with `run` computing a list of jobs (all
    /// of one scenario): scenario by scenario, each candidate against what is left of its
    /// cut-off, stopping a candidate once it is known to exceed it.
    fn evaluate(
        &self,
        xs: &[Vec<f64>],
        cutoffs: &[f64],
        run: impl Fn(&[Job], &Rig) -> Vec<Score>,
    ) -> Vec<f64> {
        self.evaluations
            .fetch_add(xs.len() as u64, Ordering::Relaxed);
        struct Lane {
            gains: Option<control::Gains>,
            total: f64,
            /// Per rig (noise seed): the sum of its scenarios' ITSE.
            per_rig: Vec<f64>,
            /// Worst ratio to the paper on the constraint scenarios (`TrackingWithin`).
            worst: f64,
            survived: f64,
            divergent: bool,
            done: Option<f64>,
        }
        let mut lanes: Vec<Lane> = xs
            .iter()
            .map(|x| {
                let gains = self.gains(x).ok().map(|g| g.gains);
                Lane {
                    done: gains.is_none().then_some(f64::INFINITY),
                    gains,
                    total: 0.0,
                    per_rig: vec![0.0; self.rigs.len()],
                    worst: 0.0,
                    survived: 0.0,
                    divergent: false,
                }
            })
            .collect();
        let ratio = matches!(self.kind, ObjectiveKind::WorstRatio(_));
        let within = matches!(self.kind, ObjectiveKind::TrackingWithin(_));
        // Several rigs only with the sums (`tune` refuses the others): the mean is the sum
        // over every rig and scenario over the number of rigs, the worst the largest of the
        // rigs' sums. One rig is the plain objective, to the bit.
        let n_rigs = self.rigs.len() as f64;
        let worst = self.over_seeds == OverSeeds::Worst;
        let floor_ratio = self.over_seeds == OverSeeds::WorstFloorRatio;
        // Each rig's sensor floor over the objective's scenarios, times its tolerance (only
        // for the floor ratio).
        let floors: Vec<f64> = if floor_ratio {
            self.rigs
                .iter()
                .enumerate()
                .map(|(r, rig)| {
                    let d = rig.hardware.unwrap_or_default();
                    let floor: f64 = self
                        .scenarios
                        .iter()
                        .map(|(s, _)| engine::sensor_floor(&d, s))
                        .sum();
                    floor * self.tolerances.get(r).copied().unwrap_or(1.0)
                })
                .collect()
        } else {
            Vec::new()
        };
        let steps = self.rigs.iter().enumerate().flat_map(|(r, rig)| {
            self.scenarios
                .iter()
                .enumerate()
                .map(move |(k, sc)| (r, rig, k, sc))
        });
        for (r, rig, k, (s, reference)) in steps {
            let open: Vec<usize> = (0..lanes.len())
                .filter(|&i| lanes[i].done.is_none())
                .collect();
            if open.is_empty() {
                break;
            }
            let jobs: Vec<Job> = open
                .iter()
                .filter_map(|&i| {
                    let l = &lanes[i];
                    // A stable candidate only matters if it comes in under the cut-off.
                    let left = if l.divergent {
                        f64::INFINITY
                    } else if within && k == 0 {
                        cutoffs[i]
                    } else if within {
                        // Feasible to beat (cut-off < 1): must stay under the paper; else its
                        // 1 + ratio must stay under the cut-off.
                        reference * (cutoffs[i] - 1.0).max(1.0)
                    } else if ratio {
                        cutoffs[i] * reference
                    } else if worst {
                        cutoffs[i] - l.per_rig[r]
                    } else if floor_ratio {
                        cutoffs[i] * floors[r] - l.per_rig[r]
                    } else {
                        cutoffs[i] * n_rigs - l.total
                    };
                    Some(Job {
                        gains: l.gains?,
                        scenario: *s,
                        cutoff: left,
                    })
                })
                .collect();
            for (&i, score) in open.iter().zip(run(&jobs, rig)) {
                let l = &mut lanes[i];
                match score {
                    Score::Stable { itse } if within => {
                        l.survived += s.ticks as f64 * arm::TS;
                        if k == 0 {
                            l.total = itse;
                        } else {
                            l.worst = l.worst.max(itse / reference);
                        }
                    }
                    Score::Exceeded { partial_itse } if within && !l.divergent => {
                        self.stable.fetch_add(1, Ordering::Relaxed);
                        l.done = Some(if k == 0 {
                            partial_itse
                        } else {
                            1.0 + partial_itse / reference
                        });
                    }
                    Score::Stable { itse } => {
                        l.survived += s.ticks as f64 * arm::TS;
                        l.per_rig[r] += itse;
                        l.total = if ratio {
                            l.total.max(itse / reference)
                        } else {
                            l.total + itse
                        };
                    }
                    Score::Exceeded { partial_itse } if !l.divergent => {
                        self.stable.fetch_add(1, Ordering::Relaxed);
                        l.done = Some(if ratio {
                            partial_itse / reference
                        } else if worst {
                            l.per_rig[r] + partial_itse
                        } else if floor_ratio {
                            (l.per_rig[r] + partial_itse) / floors[r]
                        } else {
                            (l.total + partial_itse) / n_rigs
                        });
                    }
                    Score::Exceeded { .. } => l.survived += s.ticks as f64 * arm::TS,
                    Score::Divergent { stop_s } => {
                        l.divergent = true;
                        l.survived += stop_s;
                    }
                }
            }
        }
        lanes
            .into_iter()
            .map(|l| {
                l.done.unwrap_or_else(|| {
                    if l.divergent {
                        divergence_penalty(l.survived / (self.scenarios.len() as f64 * n_rigs))
                    } else {
                        self.stable.fetch_add(1, Ordering::Relaxed);
                        if within && l.worst > 1.0 {
                            1.0 + l.worst
                        } else if ratio || within {
                            l.total
                        } else if worst {
                            l.per_rig.iter().fold(0.0, |a: f64, &b| a.max(b))
                        } else if floor_ratio {
                            l.per_rig
                                .iter()
                                .zip(&floors)
                                .fold(0.0, |a: f64, (&v, &f)| a.max(v / f))
                        } else {
                            l.total / n_rigs
                        }
                    }
                })
            })
            .collect()
    }
}

impl Objective for ArmObjective {
    /// One candidate on the scalar path.
    fn eval(&self, x: &[f64], cutoff: f64) -> f64 {
        self.evaluate(std::slice::from_ref(&x.to_vec()), &[cutoff], |jobs, rig| {
            jobs.iter()
                .map(|j| score(&j.gains, &j.scenario, rig, self.options, j.cutoff))
                .collect()
        })[0]
    }

    /// With lanes, as many as the engine advances together ([`engine::MAX_BATCHES`] batches):
    /// it moves runs that go on into the lanes of runs that stopped at their cut-off, so the
    /// more candidates a call has, the fuller its lanes stay.
    fn chunk(&self) -> usize {
        self.path.map_or(1, |p| p.lanes() * engine::MAX_BATCHES)
    }
    /// With one rig and one scenario, summed (the default `tune`, with or without `--plant`):
    /// a run's cut-off is then the candidate's own (`c · 1 − 0`), and its ITSE a trapezoidal
    /// sum of terms ≥ 0 that only grows to its final value, so a run against its own score is
    /// never stopped and gives that score again (`itse / 1`); a divergent one diverges where it
    /// did or is stopped above its penalty, and an invalid point is infinite again. Several
    /// scenarios or rigs subtract what is already spent from the cut-off, which can round
    /// below what is left, and the ratios divide: those are not claimed.
    fn rescores_exactly(&self) -> bool {
        self.rigs.len() == 1
            && self.scenarios.len() == 1
            && matches!(self.kind, ObjectiveKind::Tracking | ObjectiveKind::Sum(_))
            && matches!(self.over_seeds, OverSeeds::Mean | OverSeeds::Worst)
    }

    /// Candidates in SIMD lanes (bit for bit `eval`'s results), or one by one without a path.
    fn eval_many(&self, xs: &[Vec<f64>], cutoffs: &[f64]) -> Vec<f64> {
        let Some(path) = self.path else {
            return xs
                .iter()
                .zip(cutoffs)
                .map(|(x, &c)| self.eval(x, c))
                .collect();
        };
        self.evaluate(xs, cutoffs, |jobs, rig| {
            run_batch_with(path, jobs, rig, self.options, false)
                .into_iter()
                .map(|(s, _)| s)
                .collect()
        })
    }
}

/// The search box of a controller: `spec` (gains ±120, orders [0.01, 0.99]), `signs`
/// (the same, restricted to negative feedback for e = q − θr), or a TOML file of
/// `NAME = [lo, hi]` entries (per parameter name, for every joint).
pub fn bounds(controller: ControllerId, spec: &str) -> Result<(Bounds, String)> {
    let names = controller.param_names();
    let default = |name: &str| {
        if ControllerId::is_order(name) {
            (0.01, 0.99)
        } else {
            (-120.0, 120.0)
        }
    };
    let per_name: Vec<(f64, f64)> = match spec {
        "spec" => names.iter().map(|n| default(n)).collect(),
        "signs" => names
            .iter()
            .map(|n| signs(controller, n).unwrap_or_else(|| default(n)))
            .collect(),
        path => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| ResearchError::io("cannot read bounds file", path, e))?;
            let table: toml::Table = text
                .parse()
                .map_err(|e: toml::de::Error| ResearchError::invalid(path, e.to_string()))?;
            for k in table.keys() {
                if !names.contains(&k.as_str()) {
                    return Err(ResearchError::invalid(
                        path,
                        format!(
                            "unknown parameter `{k}`; {controller} has {}",
                            names.join(", ")
                        ),
                    ));
                }
            }
            names
                .iter()
                .map(|n| match table.get(*n) {
                    None => Ok(default(n)),
                    Some(v) => {
                        let a = v.as_array().filter(|a| a.len() == 2);
                        let num = |x: &toml::Value| x.as_float().or(x.as_integer().map(|i| i as f64));
                        match a.and_then(|a| Some((num(&a[0])?, num(&a[1])?))) {
                            Some((lo, hi)) if lo <= hi && (!ControllerId::is_order(n) || (lo > 0.0 && hi < 1.0)) => Ok((lo, hi)),
                            _ => Err(ResearchError::invalid(path, format!("`{n}` must be [lo, hi] with lo <= hi (orders strictly inside (0, 1))"))),
                        }
                    }
                })
                .collect::<Result<_>>()?
        }
    };
    let lo: Vec<f64> = (0..3).flat_map(|_| per_name.iter().map(|b| b.0)).collect();
    let hi: Vec<f64> = (0..3).flat_map(|_| per_name.iter().map(|b| b.1)).collect();
    Ok((Bounds::new(lo, hi)?, spec.to_string()))
}

/// Negative-feedback sign of a scaling gain: inputs of the fuzzy map ≥ 0, what leaves it
/// (and Ki) ≤ 0 (SPEC §10).
fn signs(controller: ControllerId, name: &str) -> Option<(f64, f64)> {
    use control::structures::Structure::*;
    let input = match (controller.structure(), name) {
        (_, "Kp" | "Kd" | "Kp1" | "Kd1") => true,
        (TwoBlock, "Kp2" | "Kd2") => true,
        (PdPid, "Kp2" | "Kd2") => false,
        (_, "Ki" | "Ko") => false,
        _ => return None,
    };
    Some(if input { (0.0, 120.0) } else { (-120.0, 0.0) })
}

/// Settings of a `tune` invocation, recorded in the gain file.
#[derive(Clone, Debug)]
pub struct TuneRequest {
    pub controller: ControllerId,
    pub settings: crate::mvpa::Settings,
    pub objective: ObjectiveKind,
    pub bounds: String,
    pub options: ControlOptions,
    /// Gain sets placed in the initial league (e.g. `tuned`, to make it robust); with
    /// `tie_joints`, joint 1's parameters.
    pub init: Vec<GainSet>,
    /// One gain set for all three joints.
    pub tie_joints: bool,
    /// Independent runs with seeds `seed, seed + 1, …`; the best is kept (the first on ties).
    pub restarts: usize,
    /// SIMD path for the simulations (`None`: one by one). Every path gives the same result.
    pub path: Option<BatchPath>,
    /// A plant file's hardware and the controller's nominal model.
    pub plant: Option<(hardware::PlantDesc, Option<arm::ArmParams>)>,
    /// With `plant`: this many noise realisations (the file's seed, seed + 1, …), combined by
    /// `over_seeds`.
    pub seeds: usize,
    pub over_seeds: OverSeeds,
    /// With `plant`: every noise realisation also runs with this many more samples of sensor
    /// delay (a delay margin: the gains must hold with a later measurement than the file's);
    /// 0 for none. The rigs are then (seed, file), (seed, file + margin) for each seed.
    pub delay_margin: usize,
    /// With `delay_margin` and [`OverSeeds::WorstFloorRatio`]: a margin rig's ratio to its
    /// floor is divided by this (1 to [`MAX_MARGIN_TOLERANCE`]; 1 holds both rigs alike), so
    /// the later measurement must be survived within this many times what the file's rig
    /// scores, and the file's own tracking is what is minimised.
    pub margin_tolerance: f64,
    /// Tune a derivative filter cut-off (rad/s, one for all joints) with the gains.
    pub tune_filter: bool,
    /// With `plant`: every candidate compensates the file's friction ([`friction_of`]).
    pub compensate_friction: bool,
}

/// The largest `--delay-margin`, samples.
pub const MAX_DELAY_MARGIN: usize = 10;
/// The largest `--margin-tolerance`.
pub const MAX_MARGIN_TOLERANCE: f64 = 100.0;

/// The tolerances of [`plant_rigs`]'s rigs, in its order: 1 for the file's, `tolerance` for
/// each margin rig.
pub fn rig_tolerances(seeds: usize, delay_margin: usize, tolerance: f64) -> Vec<f64> {
    (0..seeds)
        .flat_map(|_| std::iter::once(1.0).chain((delay_margin > 0).then_some(tolerance)))
        .collect()
}

/// The rigs of `tune --plant`: for each noise seed, the file's plant and, with a delay margin,
/// the same plant with `margin` more samples of delay (capped at the sensor's longest).
pub fn plant_rigs(
    desc: hardware::PlantDesc,
    nominal: Option<arm::ArmParams>,
    seeds: &[u64],
    delay_margin: usize,
) -> Vec<Rig> {
    let mut rigs = Vec::new();
    for &seed in seeds {
        let d = desc.with_seed(seed);
        rigs.push(Rig {
            hardware: Some(d),
            nominal,
        });
        if delay_margin > 0 {
            rigs.push(Rig {
                hardware: Some(d.with_extra_delay(delay_margin)),
                nominal,
            });
        }
    }
    rigs
}

/// How `--init` named a gain set: `builtin:tuned/ob-fofpid` → `tuned`, a file → its path.
fn init_name(origin: &str) -> &str {
    match origin.strip_prefix("builtin:") {
        Some(rest) => rest.split('/').next().unwrap_or(rest),
        None => origin,
    }
}

/// Result of `tune`: the gain set (with its `[tuning]` record) and the history.
pub struct TuneResult {
    pub gains: GainSet,
    pub outcome: crate::mvpa::Outcome,
    pub stable: u64,
    pub evaluations: u64,
    /// Candidates equal to their player, kept with its score without a run (every restart).
    pub repeats: u64,
    pub wall_s: f64,
    pub interrupted: bool,
}

/// Runs MVPA; `on_fixture` returns false to stop early (the best so far is still returned).
pub fn tune(
    req: &TuneRequest,
    mut on_fixture: impl FnMut(&crate::mvpa::FixtureReport) -> bool,
) -> Result<TuneResult> {
    tune_with(req, &mut on_fixture)
}

/// The body of [`tune`], compiled once in this crate whatever closure a caller passes.
fn tune_with(
    req: &TuneRequest,
    on_fixture: &mut dyn FnMut(&crate::mvpa::FixtureReport) -> bool,
) -> Result<TuneResult> {
    let (b, _) = bounds(req.controller, &req.bounds)?;
    let per_joint = req.controller.param_names().len();
    let b = if req.tie_joints {
        Bounds::new(b.lo[..per_joint].to_vec(), b.hi[..per_joint].to_vec())?
    } else {
        b
    };
    let b = if req.tune_filter {
        let mut lo = b.lo.clone();
        let mut hi = b.hi.clone();
        lo.push(FILTER_BOX.0);
        hi.push(FILTER_BOX.1);
        Bounds::new(lo, hi)?
    } else {
        b
    };
    let seeds = req.seeds.max(1);
    if (seeds > 1 || req.delay_margin > 0)
        && (req.plant.is_none()
            || matches!(
                req.objective,
                ObjectiveKind::WorstRatio(_) | ObjectiveKind::TrackingWithin(_)
            ))
    {
        return Err(ResearchError::invalid(
            format!("--seeds {seeds} --delay-margin {}", req.delay_margin),
            "several noise seeds or a delay margin need --plant FILE and the objective tracking or sum[:SCENARIOS]",
        ));
    }
    let mut obj = ArmObjective::new(req.controller, req.objective.clone(), req.options);
    obj.path = req.path;
    obj.tie_joints = req.tie_joints;
    obj.tune_filter = req.tune_filter;
    obj.over_seeds = req.over_seeds;
    if req.delay_margin > MAX_DELAY_MARGIN || (req.delay_margin > 0 && req.plant.is_none()) {
        return Err(ResearchError::invalid(
            format!("--delay-margin {}", req.delay_margin),
            "0 to 10 samples, with --plant FILE",
        ));
    }
    if let Some((desc, nominal)) = req.plant {
        let list: Vec<u64> = (0..seeds as u64)
            .map(|r| desc.seed().wrapping_add(r))
            .collect();
        obj.rigs = plant_rigs(desc, nominal, &list, req.delay_margin);
        if req.compensate_friction {
            obj.friction = friction_of(&desc);
            if !obj.friction.iter().any(FrictionTerms::is_some) {
                return Err(ResearchError::invalid(
                    "--compensate-friction",
                    "needs --plant FILE with a [friction] table (this file has no friction)",
                ));
            }
        }
    } else if req.compensate_friction {
        return Err(ResearchError::invalid(
            "--compensate-friction",
            "needs --plant FILE with a [friction] table",
        ));
    }
    let tolerance = req.margin_tolerance;
    if !(1.0..=MAX_MARGIN_TOLERANCE).contains(&tolerance)
        || (tolerance != 1.0
            && (req.delay_margin == 0 || req.over_seeds != OverSeeds::WorstFloorRatio))
    {
        return Err(ResearchError::invalid(
            format!("--margin-tolerance {tolerance}"),
            format!("1 to {MAX_MARGIN_TOLERANCE}, and other than 1 only with --delay-margin N and --over-seeds worst-floor-ratio"),
        ));
    }
    if tolerance != 1.0 {
        obj.tolerances = rig_tolerances(seeds, req.delay_margin, tolerance);
    }
    if req.over_seeds == OverSeeds::WorstFloorRatio
        && obj.rigs.iter().any(|rig| {
            let d = rig.hardware.unwrap_or_default();
            obj.scenarios
                .iter()
                .any(|(s, _)| engine::sensor_floor(&d, s) <= 0.0)
        })
    {
        return Err(ResearchError::invalid(
            "--over-seeds worst-floor-ratio",
            "needs --plant FILE whose sensors have a floor above zero (quantisation, noise or delay)",
        ));
    }
    let started = std::time::Instant::now();
    let mut interrupted = false;
    let initial: Vec<Vec<f64>> = req
        .init
        .iter()
        .map(|g| {
            let x = g.flat();
            let mut x = if req.tie_joints {
                x[..per_joint].to_vec()
            } else {
                x
            };
            if req.tune_filter {
                // A set without a filter starts with the box's widest cut-off.
                x.push(
                    g.gains
                        .filter_cutoff(0)
                        .unwrap_or(FILTER_BOX.1)
                        .clamp(FILTER_BOX.0, FILTER_BOX.1),
                );
            }
            x
        })
        .collect();
    let restarts = req.restarts.max(1);
    let mut runs: Vec<(u64, f64)> = Vec::new();
    let mut best: Option<crate::mvpa::Outcome> = None;
    // Over every restart, as `evaluations` is.
    let mut repeats = 0;
    for r in 0..restarts {
        let mut settings = req.settings;
        settings.seed = req.settings.seed.wrapping_add(r as u64);
        let out = crate::mvpa::minimize_from(&obj, &b, settings, &initial, |f| {
            let report = crate::mvpa::FixtureReport {
                fixture: r * req.settings.fixtures + f.fixture,
                best: best.as_ref().map_or(f.best, |o| o.best_f.min(f.best)),
                ..*f
            };
            let go = on_fixture(&report);
            interrupted |= !go && (f.fixture < req.settings.fixtures || r + 1 < restarts);
            go
        })?;
        runs.push((settings.seed, out.best_f));
        repeats += out.repeats;
        if best.as_ref().is_none_or(|o| out.best_f < o.best_f) {
            best = Some(out);
        }
        if interrupted {
            break;
        }
    }
    let outcome = best.expect("at least one run");
    let wall_s = started.elapsed().as_secs_f64();
    let mut gains = obj.gains(&outcome.best_x)?;
    let stable = obj.stable.load(Ordering::Relaxed);
    let evaluations = obj.evaluations.load(Ordering::Relaxed);
    let mut t = toml::Table::new();
    let s = req.settings;
    t.insert("tool".into(), "fofpidctl tune (MVPA, SPEC §10)".into());
    t.insert("objective".into(), req.objective.describe().into());
    if let Some((d, _)) = &req.plant {
        t.insert("plant".into(), d.describe().into());
        t.insert(
            "noise_seeds".into(),
            toml::Value::Array(
                (0..seeds as u64)
                    .map(|r| (d.seed().wrapping_add(r) as i64).into())
                    .collect(),
            ),
        );
        t.insert("over_seeds".into(), req.over_seeds.as_str().into());
        if req.delay_margin > 0 {
            t.insert("delay_margin".into(), (req.delay_margin as i64).into());
        }
        if req.margin_tolerance != 1.0 {
            t.insert("margin_tolerance".into(), req.margin_tolerance.into());
        }
        if req.compensate_friction {
            t.insert("compensate_friction".into(), true.into());
        }
    }
    t.insert("score".into(), outcome.best_f.into());
    t.insert("seed".into(), (s.seed as i64).into());
    t.insert("players".into(), (s.players as i64).into());
    t.insert("teams".into(), (s.teams as i64).into());
    t.insert("fixtures".into(), (s.fixtures as i64).into());
    t.insert(
        "fixtures_completed".into(),
        (outcome.fixtures as i64).into(),
    );
    if restarts > 1 {
        t.insert("restarts".into(), (restarts as i64).into());
        t.insert(
            "restart_seeds".into(),
            toml::Value::Array(runs.iter().map(|r| (r.0 as i64).into()).collect()),
        );
        t.insert(
            "restart_scores".into(),
            toml::Value::Array(runs.iter().map(|r| r.1.into()).collect()),
        );
        let winner = runs
            .iter()
            .find(|r| r.1 == outcome.best_f)
            .map_or(s.seed, |r| r.0);
        t.insert("best_seed".into(), (winner as i64).into());
    }
    if req.tie_joints {
        t.insert("tie_joints".into(), true.into());
    }
    t.insert("bounds".into(), req.bounds.clone().into());
    if !req.init.is_empty() {
        let list: Vec<toml::Value> = req.init.iter().map(|g| g.origin.clone().into()).collect();
        t.insert("init".into(), toml::Value::Array(list));
    }
    t.insert(
        "box_lo".into(),
        toml::Value::Array(b.lo.iter().map(|v| (*v).into()).collect()),
    );
    t.insert(
        "box_hi".into(),
        toml::Value::Array(b.hi.iter().map(|v| (*v).into()).collect()),
    );
    t.insert("evaluations".into(), (evaluations as i64).into());
    t.insert("stable_evaluations".into(), (stable as i64).into());
    t.insert("repeats_kept".into(), (repeats as i64).into());
    t.insert("wall_s".into(), wall_s.into());
    t.insert(
        "command".into(),
        (format!(
            "fofpidctl tune --controller {} --players {} --teams {} --fixtures {} --seed {} --bounds {} --objective {}{}{}{}",
            req.controller,
            s.players,
            s.teams,
            s.fixtures,
            s.seed,
            req.bounds,
            req.objective.describe(),
            req.init.iter().map(|g| format!(" --init {}", init_name(&g.origin))).collect::<String>(),
            if req.tie_joints { " --tie-joints" } else { "" },
            if restarts > 1 { format!(" --restarts {restarts}") } else { String::new() },
        ) + &if req.plant.is_some() {
            format!(
                " --plant FILE --seeds {seeds} --over-seeds {}{}",
                req.over_seeds.as_str(),
                if req.delay_margin > 0 {
                    format!(" --delay-margin {}", req.delay_margin)
                } else {
                    String::new()
                } + &if req.margin_tolerance != 1.0 {
                    format!(" --margin-tolerance {}", req.margin_tolerance)
                } else {
                    String::new()
                } + if req.compensate_friction {
                    " --compensate-friction"
                } else {
                    ""
                }
            )
        } else {
            String::new()
        } + if req.tune_filter { " --tune-filter" } else { "" })
        .into(),
    );
    gains.source = Some("fofpidctl tune".into());
    gains.description = Some(format!(
        "MVPA-tuned {} on {} (score {:.6e}){}",
        req.controller,
        req.objective.describe(),
        outcome.best_f,
        if interrupted {
            "; interrupted early"
        } else {
            ""
        }
    ));
    gains.tuning = Some(t);
    Ok(TuneResult {
        gains,
        outcome,
        stable,
        evaluations,
        repeats,
        wall_s,
        interrupted,
    })
}

pub fn history_csv(outcome: &crate::mvpa::Outcome) -> String {
    let mut s = String::from("fixture,best,mean\n");
    for (i, (b, m)) in outcome.history.iter().enumerate() {
        s += &format!("{},{b:e},{m:e}\n", i + 1);
    }
    s
}
