//! `fofpidctl sweep`: robustness maps. A sweep varies the plant or the scenario around a base
//! scenario (payload mass, link masses, disturbance amplitude, initial offset) on a grid or by
//! seeded Monte Carlo, runs every chosen controller at every point in SIMD lanes, and writes
//! CSV + JSON (+ a PNG). A sweep splits into deterministic shards (`--shard i/N`: a contiguous
//! block of points) whose files [`merge`] combines into exactly the unsharded output.

use std::fmt::Write as _;

use arm::{Disturbance, Scenario, ScenarioId};
use control::{ControlOptions, ControllerId, GainSet};
use engine::{run_batch_with, simulate, BatchPath, Job, Rig, RunOutcome};
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{ResearchError, Result};

/// What a sweep varies, relative to its base scenario.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Param {
    /// Payload (the end mass m3), % change from the base scenario's.
    Payload,
    /// Link masses m1 and m2, % change from the base scenario's.
    LinkMass,
    /// Amplitude of the `A sin(100 t)` disturbance on every joint, N·m (replaces the base's).
    Disturbance,
    /// Offset added to every joint's initial angle, rad.
    Offset,
}

impl Param {
    pub const ALL: [Param; 4] = [
        Param::Payload,
        Param::LinkMass,
        Param::Disturbance,
        Param::Offset,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Param::Payload => "payload",
            Param::LinkMass => "link-mass",
            Param::Disturbance => "disturbance",
            Param::Offset => "offset",
        }
    }

    /// Axis label.
    pub fn label(self) -> &'static str {
        match self {
            Param::Payload => "payload mass m3, % change",
            Param::LinkMass => "link masses m1, m2, % change",
            Param::Disturbance => "disturbance amplitude, N·m",
            Param::Offset => "initial offset on every joint, rad",
        }
    }

    /// The values a sweep may take: masses keep positive, the offset keeps the arm in its
    /// working range, the disturbance stays below the actuator limit.
    pub fn allowed(self) -> (f64, f64) {
        match self {
            Param::Payload | Param::LinkMass => (-90.0, 1000.0),
            Param::Disturbance => (0.0, 200.0),
            Param::Offset => (-1.0, 1.0),
        }
    }

    /// Sets this parameter to `v` in `s`.
    pub fn apply(self, s: &mut Scenario, base: &Scenario, v: f64) {
        match self {
            Param::Payload => s.plant.m[2] = base.plant.m[2] * (1.0 + v / 100.0),
            Param::LinkMass => {
                s.plant.m[0] = base.plant.m[0] * (1.0 + v / 100.0);
                s.plant.m[1] = base.plant.m[1] * (1.0 + v / 100.0);
            }
            Param::Disturbance => {
                s.disturbance = if v == 0.0 {
                    Disturbance::None
                } else {
                    Disturbance::Sine {
                        amplitude: v,
                        omega: 100.0,
                    }
                }
            }
            Param::Offset => {
                for j in 0..3 {
                    s.q0[j] = base.q0[j] + v;
                }
            }
        }
    }

    fn check(self, what: &str, v: f64) -> Result<()> {
        let (lo, hi) = self.allowed();
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(ResearchError::invalid(
                what,
                format!(
                    "{} must be in [{lo}, {hi}] ({}), got {v}",
                    self.as_str(),
                    self.label()
                ),
            ))
        }
    }
}

impl std::str::FromStr for Param {
    type Err = ResearchError;
    fn from_str(s: &str) -> Result<Self> {
        Param::ALL
            .into_iter()
            .find(|p| p.as_str() == s)
            .ok_or_else(|| {
                ResearchError::invalid(
                    format!("parameter `{s}`"),
                    "valid: payload, link-mass, disturbance, offset",
                )
            })
    }
}

/// One varied parameter of a Monte Carlo sweep: drawn uniformly from `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Range {
    pub param: Param,
    pub lo: f64,
    pub hi: f64,
}

impl std::str::FromStr for Range {
    type Err = ResearchError;
    /// `NAME=LO:HI`, e.g. `payload=-50:100`.
    fn from_str(s: &str) -> Result<Self> {
        let bad = || {
            ResearchError::invalid(
                format!("--vary `{s}`"),
                "expected NAME=LO:HI, e.g. payload=-50:100",
            )
        };
        let (name, range) = s.split_once('=').ok_or_else(bad)?;
        let (lo, hi) = range.split_once(':').ok_or_else(bad)?;
        let param: Param = name.trim().parse()?;
        let lo: f64 = lo.trim().parse().map_err(|_| bad())?;
        let hi: f64 = hi.trim().parse().map_err(|_| bad())?;
        let r = Range { param, lo, hi };
        r.validate()?;
        Ok(r)
    }
}

impl Range {
    fn validate(&self) -> Result<()> {
        self.param.check("--vary", self.lo)?;
        self.param.check("--vary", self.hi)?;
        if self.lo > self.hi {
            return Err(ResearchError::invalid(
                "--vary",
                format!("{}: LO {} > HI {}", self.param.as_str(), self.lo, self.hi),
            ));
        }
        Ok(())
    }
}

/// How the points are laid out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Design {
    /// `points` evenly spaced values of one parameter, `from` and `to` included.
    Grid {
        param: Param,
        from: f64,
        to: f64,
        points: usize,
    },
    /// `samples` points, each drawing every range (in order) from its own ChaCha8 stream of
    /// `seed`, so any slice of the points is computed alone.
    MonteCarlo {
        samples: usize,
        seed: u64,
        vary: Vec<Range>,
    },
}

/// The whole definition of a sweep; two shards belong together iff their specs are equal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepSpec {
    /// The scenario every point starts from.
    pub scenario: ScenarioId,
    pub design: Design,
    /// Each controller with the gain set it runs (`builtin:robust/ob-fofpid`, a file, …).
    pub controllers: Vec<ControllerEntry>,
    /// `"abc"` or `"gl:M"`, and the feed-forward: the control options, spelled out.
    pub method: String,
    pub feedforward: bool,
    /// The plant file's description when the sweep ran on one (`--plant`): shards on
    /// different plants do not merge.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControllerEntry {
    pub controller: ControllerId,
    pub gains: String,
}

pub const MAX_POINTS: usize = 1_000_000;

impl SweepSpec {
    pub fn validate(&self) -> Result<()> {
        match &self.design {
            Design::Grid {
                param,
                from,
                to,
                points,
            } => {
                param.check("--from", *from)?;
                param.check("--to", *to)?;
                if !(1..=MAX_POINTS).contains(points) {
                    return Err(ResearchError::invalid(
                        "--points",
                        format!("must be 1-{MAX_POINTS}, got {points}"),
                    ));
                }
            }
            Design::MonteCarlo { samples, vary, .. } => {
                if !(1..=MAX_POINTS).contains(samples) {
                    return Err(ResearchError::invalid(
                        "--monte-carlo",
                        format!("must be 1-{MAX_POINTS}, got {samples}"),
                    ));
                }
                if vary.is_empty() {
                    return Err(ResearchError::invalid(
                        "--vary",
                        "a Monte Carlo sweep needs at least one NAME=LO:HI",
                    ));
                }
                for (i, r) in vary.iter().enumerate() {
                    r.validate()?;
                    if vary[..i].iter().any(|q| q.param == r.param) {
                        return Err(ResearchError::invalid(
                            "--vary",
                            format!(
                                "{} is given twice; give each parameter once",
                                r.param.as_str()
                            ),
                        ));
                    }
                }
            }
        }
        if self.controllers.is_empty() {
            return Err(ResearchError::invalid(
                "--controllers",
                "name at least one controller",
            ));
        }
        Ok(())
    }

    pub fn points(&self) -> usize {
        match &self.design {
            Design::Grid { points, .. } => *points,
            Design::MonteCarlo { samples, .. } => *samples,
        }
    }

    /// The varied parameters, in column order.
    pub fn params(&self) -> Vec<Param> {
        match &self.design {
            Design::Grid { param, .. } => vec![*param],
            Design::MonteCarlo { vary, .. } => vary.iter().map(|r| r.param).collect(),
        }
    }

    /// The parameter values of point `i`.
    pub fn point(&self, i: usize) -> Vec<f64> {
        match &self.design {
            Design::Grid {
                from, to, points, ..
            } => {
                vec![if *points == 1 {
                    *from
                } else {
                    from + (to - from) * (i as f64 / (*points - 1) as f64)
                }]
            }
            Design::MonteCarlo { seed, vary, .. } => {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(*seed);
                rng.set_stream(i as u64);
                vary.iter()
                    .map(|r| {
                        if r.lo == r.hi {
                            r.lo
                        } else {
                            rng.random_range(r.lo..=r.hi)
                        }
                    })
                    .collect()
            }
        }
    }

    /// The scenario of point `i`.
    pub fn scenario_at(&self, i: usize) -> Scenario {
        let base = self.scenario.scenario();
        let mut s = base;
        for (p, v) in self.params().into_iter().zip(self.point(i)) {
            p.apply(&mut s, &base, v);
        }
        s
    }

    fn options(&self) -> Result<ControlOptions> {
        let method = if self.method == "abc" {
            control::FractionalMethod::Oustaloup
        } else if let Some(m) = self.method.strip_prefix("gl:").and_then(|m| m.parse().ok()) {
            control::FractionalMethod::GrunwaldLetnikov { memory: m }
        } else {
            return Err(ResearchError::invalid(
                "sweep method",
                format!("`{}`: expected abc or gl:MEMORY", self.method),
            ));
        };
        Ok(ControlOptions {
            method,
            feedforward: self.feedforward,
        })
    }
}

/// `--shard i/N`: block `i` (0-based) of `N` contiguous blocks of points.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The shards `--shard` accepts, and a shard file may say it is.
    pub fn valid(index: usize, count: usize) -> bool {
        (1..=100_000).contains(&count) && index < count
    }
}

impl std::str::FromStr for Shard {
    type Err = ResearchError;
    fn from_str(s: &str) -> Result<Self> {
        let bad = |why: &str| ResearchError::invalid(format!("--shard `{s}`"), why);
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| bad("expected I/N, e.g. 0/3 (I counts from 0)"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| bad("I must be a whole number"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| bad("N must be a whole number"))?;
        if !Shard::valid(index, count) {
            return Err(bad("need 0 <= I < N and 1 <= N <= 100000"));
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// The points of this shard.
    pub fn range(self, points: usize) -> std::ops::Range<usize> {
        (self.index * points / self.count)..((self.index + 1) * points / self.count)
    }
}

/// One controller at one point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub point: usize,
    pub values: Vec<f64>,
    pub controller: ControllerId,
    /// ITSE of the complete run; `None` when it diverged.
    pub itse: Option<f64>,
    pub divergent: bool,
    /// When a divergent run was stopped, s.
    pub stop_s: Option<f64>,
    /// On a plant file (`--plant`): the ITSE of the arm's true states beside the measured
    /// `itse` (`None` when it diverged) and the point's sensor floor (`engine::sensor_floor`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub true_itse: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_floor: Option<f64>,
}

/// A sweep's (or a shard's) results: what is written as JSON.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepResult {
    pub tool: String,
    pub spec: SweepSpec,
    /// `None` for a whole sweep (or merged shards).
    pub shard: Option<Shard>,
    pub rows: Vec<Row>,
}

/// Resolves each controller's gains: the first of `sets` that has it.
pub fn entries(
    controllers: &[ControllerId],
    sets: &[String],
) -> Result<Vec<(ControllerEntry, GainSet)>> {
    controllers
        .iter()
        .map(|&id| {
            let mut last = None;
            for s in sets {
                match GainSet::resolve(s, id) {
                    Ok(g) => {
                        return Ok((
                            ControllerEntry {
                                controller: id,
                                gains: g.origin.clone(),
                            },
                            g,
                        ))
                    }
                    Err(e) => last = Some(e),
                }
            }
            Err(match last {
                Some(e) => ResearchError::invalid(
                    format!("--gains {}", sets.join(",")),
                    format!("no set has {id}: {e}"),
                ),
                None => ResearchError::invalid("--gains", "name at least one gain set"),
            })
        })
        .collect()
}

/// Runs the points of `shard`, `path.lanes()` runs per batch (one by one without a path), the
/// batches spread over the current rayon pool; `progress(done, total)` after each batch, and
/// when it returns false no further batch starts: the result then holds the rows finished so
/// far ([`SweepResult::is_complete`] is false).
pub fn run(
    spec: &SweepSpec,
    gains: &[GainSet],
    shard: Shard,
    path: Option<BatchPath>,
    progress: impl Fn(usize, usize) -> bool + Sync,
) -> Result<SweepResult> {
    run_on(spec, gains, shard, path, None, progress)
}

/// As [`run`], on a plant file's hardware when `plant` is given (in SIMD lanes too).
pub fn run_on(
    spec: &SweepSpec,
    gains: &[GainSet],
    shard: Shard,
    path: Option<BatchPath>,
    plant: Option<&hardware::PlantDesc>,
    progress: impl Fn(usize, usize) -> bool + Sync,
) -> Result<SweepResult> {
    run_with(spec, gains, shard, path, plant, &progress)
}

/// Jobs per call of the engine: one at a time on the scalar path; in lanes, up to
/// [`engine::MAX_BATCHES`] batches a call, whose batches share the work that is the same for
/// all (the reference, the plant file's noise draws), but no more than leaves each thread two
/// calls to balance the load with.
fn chunk_len(total: usize, path: Option<BatchPath>) -> usize {
    let Some(path) = path else { return 1 };
    let lanes = path.lanes();
    let share = total
        .div_ceil(2 * rayon::current_num_threads())
        .div_ceil(lanes)
        * lanes;
    share.clamp(lanes, lanes * engine::MAX_BATCHES)
}

/// The body of [`run_on`], compiled once in this crate whatever closure a caller passes.
fn run_with(
    spec: &SweepSpec,
    gains: &[GainSet],
    shard: Shard,
    path: Option<BatchPath>,
    plant: Option<&hardware::PlantDesc>,
    progress: &(dyn Fn(usize, usize) -> bool + Sync),
) -> Result<SweepResult> {
    spec.validate()?;
    let rig = Rig {
        hardware: plant.copied(),
        nominal: None,
    };
    let options = spec.options()?;
    let points = shard.range(spec.points());
    // On a plant file, each point's sensor floor, once for all controllers and once for all
    // points of the same length (a 10 s floor costs a scalar run of the sensors).
    let mut by_length: Vec<(u64, f64)> = Vec::new();
    let floors: Vec<Option<f64>> = points
        .clone()
        .map(|p| {
            plant.map(|d| {
                let ticks = spec.scenario_at(p).ticks;
                match by_length.iter().find(|(t, _)| *t == ticks) {
                    Some(&(_, floor)) => floor,
                    None => {
                        let floor = engine::sensor_floor_ticks(d, ticks);
                        by_length.push((ticks, floor));
                        floor
                    }
                }
            })
        })
        .collect();
    // Controller-major, so a batch holds one structure.
    let jobs: Vec<(usize, usize)> = (0..gains.len())
        .flat_map(|c| points.clone().map(move |p| (p, c)))
        .collect();
    let total = jobs.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let stopped = std::sync::atomic::AtomicBool::new(false);
    let results: Vec<Row> = jobs
        .par_chunks(chunk_len(total, path))
        .flat_map_iter(|chunk| {
            if stopped.load(std::sync::atomic::Ordering::Relaxed) {
                return Vec::new();
            }
            let batch: Vec<Job> = chunk
                .iter()
                .map(|&(p, c)| Job {
                    gains: gains[c].gains,
                    scenario: spec.scenario_at(p),
                    cutoff: f64::INFINITY,
                })
                .collect();
            let out: Vec<RunOutcome> = match path {
                Some(path) => run_batch_with(path, &batch, &rig, options, false)
                    .into_iter()
                    .map(|r| r.1)
                    .collect(),
                None => batch
                    .iter()
                    .map(|j| simulate(&j.gains, &j.scenario, &rig, options, false))
                    .collect(),
            };
            let n = done.fetch_add(chunk.len(), std::sync::atomic::Ordering::Relaxed) + chunk.len();
            if !progress(n, total) {
                stopped.store(true, std::sync::atomic::Ordering::Relaxed);
            }
            chunk
                .iter()
                .zip(out)
                .map(|(&(p, c), o)| Row {
                    point: p,
                    values: spec.point(p),
                    controller: gains[c].controller(),
                    itse: o.metrics.itse,
                    divergent: o.metrics.divergent,
                    stop_s: o.metrics.stop_s,
                    true_itse: o.true_itse,
                    sensor_floor: floors[p - points.start],
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let mut rows = results;
    sort_rows(spec, &mut rows);
    Ok(SweepResult {
        tool: tool(),
        spec: spec.clone(),
        shard: (shard.count > 1).then_some(shard),
        rows,
    })
}

/// What a sweep's results record as their `tool`: the program and its version.
pub fn tool() -> String {
    format!("fofpidctl sweep {}", env!("CARGO_PKG_VERSION"))
}

/// Point-major, controllers in the spec's order: the order of every output.
fn sort_rows(spec: &SweepSpec, rows: &mut [Row]) {
    let rank = |id: ControllerId| {
        spec.controllers
            .iter()
            .position(|e| e.controller == id)
            .unwrap_or(usize::MAX)
    };
    rows.sort_by_key(|r| (r.point, rank(r.controller)));
}

/// Combines shards into the whole sweep: every shard of one spec and one count, each once.
pub fn merge(parts: Vec<(String, SweepResult)>) -> Result<SweepResult> {
    let Some((first_name, first)) = parts.first() else {
        return Err(ResearchError::invalid(
            "sweep merge",
            "give the shard files to merge",
        ));
    };
    // A shard file is user text: its shard is checked as `--shard` is before anything is
    // sized or indexed by it.
    for (name, p) in &parts {
        if let Some(s) = p.shard {
            if !Shard::valid(s.index, s.count) {
                return Err(ResearchError::invalid(
                    name,
                    format!(
                        "`shard` = {}/{} is not a shard: need 0 <= index < count and 1 <= count <= 100000",
                        s.index, s.count
                    ),
                ));
            }
        }
    }
    let spec = first.spec.clone();
    let count = first.shard.map_or(1, |s| s.count);
    let mut seen = vec![None::<&str>; count];
    for (name, p) in &parts {
        if p.spec != spec {
            return Err(ResearchError::invalid(
                name,
                format!("a different sweep from {first_name} (the specs differ)"),
            ));
        }
        let s = p.shard.unwrap_or(Shard::WHOLE);
        if s.count != count {
            return Err(ResearchError::invalid(
                name,
                format!(
                    "shard of {} but {first_name} is a shard of {count}",
                    s.count
                ),
            ));
        }
        if let Some(other) = seen[s.index] {
            return Err(ResearchError::invalid(
                name,
                format!("shard {}/{count} again (also in {other})", s.index),
            ));
        }
        seen[s.index] = Some(name);
        let want = s.range(spec.points()).len() * spec.controllers.len();
        if p.rows.len() != want {
            return Err(ResearchError::invalid(
                name,
                format!(
                    "{} rows, shard {}/{count} has {want}: truncated or edited",
                    p.rows.len(),
                    s.index
                ),
            ));
        }
    }
    let missing: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(i, _)| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(ResearchError::invalid(
            "sweep merge",
            format!("missing shards: {}", missing.join(", ")),
        ));
    }
    let mut rows: Vec<Row> = parts.into_iter().flat_map(|(_, p)| p.rows).collect();
    sort_rows(&spec, &mut rows);
    Ok(SweepResult {
        tool: tool(),
        spec,
        shard: None,
        rows,
    })
}

impl SweepResult {
    /// Every point of its shard (or of the sweep) for every controller: false after a stop.
    pub fn is_complete(&self) -> bool {
        let points = self
            .shard
            .unwrap_or(Shard::WHOLE)
            .range(self.spec.points())
            .len();
        self.rows.len() == points * self.spec.controllers.len()
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain data") + "\n"
    }

    pub fn from_json(name: &str, text: &str) -> Result<SweepResult> {
        serde_json::from_str(text)
            .map_err(|e| ResearchError::invalid(name, format!("not a sweep JSON file: {e}")))
    }

    /// One row per controller and point: `point,PARAM…,controller,gains,itse,divergent,stop_s`;
    /// on a plant file also `,sensor_floor,itse_over_floor,true_itse` (the measured ITSE's
    /// ratio to the point's sensor floor, then the arm's true states' ITSE).
    pub fn to_csv(&self) -> String {
        let on_plant = self.spec.plant.is_some();
        let mut s = String::from("point");
        for p in self.spec.params() {
            let _ = write!(s, ",{}", p.as_str());
        }
        s += ",controller,gains,itse,divergent,stop_s";
        s += if on_plant {
            ",sensor_floor,itse_over_floor,true_itse\n"
        } else {
            "\n"
        };
        let origin = |id: ControllerId| {
            self.spec
                .controllers
                .iter()
                .find(|e| e.controller == id)
                .map_or("", |e| e.gains.as_str())
        };
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:e}"));
        for r in &self.rows {
            let _ = write!(s, "{}", r.point);
            for v in &r.values {
                let _ = write!(s, ",{v}");
            }
            let _ = write!(
                s,
                ",{},{},{},{},{}",
                r.controller,
                origin(r.controller),
                opt(r.itse),
                r.divergent,
                opt(r.stop_s)
            );
            if on_plant {
                let ratio = match (r.itse, r.sensor_floor) {
                    (Some(i), Some(f)) if f > 0.0 => Some(i / f),
                    _ => None,
                };
                let _ = write!(
                    s,
                    ",{},{},{}",
                    opt(r.sensor_floor),
                    opt(ratio),
                    opt(r.true_itse)
                );
            }
            s.push('\n');
        }
        s
    }
}
