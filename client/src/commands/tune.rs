//! `fofpidctl tune`.

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use anyhow::Result;
use clap::Args as ClapArgs;
use control::{ControllerId, GainSet};
use engine::BatchPath;
use research::files;
use research::mvpa::Settings;
use research::tune::{self, ObjectiveKind, OverSeeds, TuneRequest};

use super::args::{stop_flag, ControlArgs};

/// Tune a controller's gains with the Most Valuable Player Algorithm (SPEC §10), scoring each
/// candidate by an offline simulation, in parallel. Writes a gain set that simulate, run and
/// the daemon accept, with the seed and settings recorded, and the convergence history as CSV.
/// The same seed gives the same gains whatever the thread count. Ctrl-C stops and still
/// writes the best gains found so far.
#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Controller to tune.
    #[arg(long, value_enum)]
    controller: ControllerId,
    /// Players in the league (2-1000, a multiple of --teams; the paper: 40).
    #[arg(long, default_value_t = 40, value_parser = clap::value_parser!(u64).range(2..=1000))]
    players: u64,
    /// Teams, fixed for the run (2-100; the paper: 5).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(2..=100))]
    teams: u64,
    /// Fixtures, i.e. iterations (1-100000; the paper: 100).
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    fixtures: u64,
    /// Random seed (any unsigned 64-bit number); recorded in the gain file.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (1-1024; default: all cores). The result does not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    threads: Option<u64>,
    /// Search box: `spec` (gains ±120, orders [0.01, 0.99]), `signs` (the same, restricted to
    /// negative feedback), or a TOML file of `NAME = [lo, hi]` per parameter name.
    #[arg(long, default_value = "spec")]
    bounds: String,
    /// What to minimise: `tracking` (the paper's: ITSE of tracking), `sum[:SCENARIOS]` (sum
    /// of ITSE), `worst-ratio[:SCENARIOS]` (largest ITSE / paper's ITSE) or
    /// `tracking-within[:SCENARIOS]` (ITSE of tracking among the gains at or below the paper's
    /// ITSE on each of SCENARIOS); SCENARIOS = all or a comma list.
    #[arg(long, default_value = "tracking", value_parser = parse_objective)]
    objective: ObjectiveKind,
    /// Put this gain set (`tuned`, `paper` or a file) into the initial league as one player;
    /// elitism then never returns anything worse. Repeatable. Not the paper's setting.
    #[arg(long)]
    init: Vec<String>,
    /// One gain set for all three joints (SPEC §10's option): a third of the dimensions.
    #[arg(long)]
    tie_joints: bool,
    /// Independent runs with seeds SEED, SEED+1, … (1-1000); the best is kept, and every
    /// run's seed and score are recorded. Reproducible like a single run.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000))]
    restarts: u64,
    /// How candidates are simulated: `auto` (the fastest SIMD path of this CPU), `scalar`
    /// (one by one), `portable`, `avx2`, `avx2x8` or `avx512`. Every choice gives the same
    /// gains.
    #[arg(long, value_enum, default_value_t = Lanes::Auto)]
    lanes: Lanes,
    /// Tune on this plant description file's hardware (sensors, drives, friction, faults),
    /// as plant-sim --plant runs it (in SIMD lanes, like the ideal plant).
    #[arg(long, value_name = "FILE")]
    plant: Option<PathBuf>,
    /// With --plant: the controller's model from this file's [arm] (model mismatch).
    #[arg(long, value_name = "FILE", requires = "plant")]
    nominal: Option<PathBuf>,
    /// With --plant: score every candidate on this many noise realisations (the file's seed,
    /// seed + 1, …; 1-64), so the gains do not fit one noise sequence; recorded in the file.
    #[arg(long, default_value_t = 1, requires = "plant", value_parser = clap::value_parser!(u64).range(1..=64))]
    seeds: u64,
    /// With --seeds or --delay-margin: minimise the mean of the rigs' scores, the worst, or
    /// the worst ratio of a rig's score to its sensor floor (`worst-floor-ratio`).
    #[arg(long, value_enum, default_value_t = OverSeeds::Mean)]
    over_seeds: OverSeeds,
    /// With --plant: score every realisation also with this many more samples of sensor
    /// delay (0-10; a delay margin, so the gains survive a later measurement than the
    /// file's); recorded in the file. Doubles the runs per candidate.
    #[arg(long, default_value_t = 0, requires = "plant", value_parser = clap::value_parser!(u64).range(0..=10))]
    delay_margin: u64,
    /// With --delay-margin and --over-seeds worst-floor-ratio: the margin rigs may score this
    /// many times their sensor floor for each time the file's rig scores its own (1-100; 1
    /// holds both alike). Above 1 the file's tracking is minimised while the later
    /// measurement is only required to be survived within that factor; recorded in the file.
    #[arg(long, default_value_t = 1.0, value_parser = tolerance)]
    margin_tolerance: f64,
    /// Tune a low-pass cut-off on the derivative paths too (one for all joints, 20-3000
    /// rad/s), written as `derivative_cutoff_rad_s` in each joint's table.
    #[arg(long)]
    tune_filter: bool,
    /// With --plant: every candidate compensates the file's [friction] (its coefficients as
    /// the controller's nominal friction on the reference velocity, the friction a hardware
    /// engineer identifies), written as `friction_viscous_nm_s` and `friction_coulomb_nm` in
    /// each joint's table; fixed, not tuned.
    #[arg(long, requires = "plant")]
    compensate_friction: bool,
    /// Gain file to write (default tuned-CONTROLLER.toml); checked before tuning starts.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Convergence history CSV (default: the gain file with .history.csv).
    #[arg(long, value_name = "FILE")]
    history: Option<PathBuf>,
    /// No progress: no bar on a terminal, no progress lines in a log.
    #[arg(long)]
    quiet: bool,
    #[command(flatten)]
    control: ControlArgs,
}

/// `--lanes`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lanes {
    Auto,
    Scalar,
    Portable,
    Avx2,
    /// AVX2 with eight lanes: two groups of four in flight.
    Avx2x8,
    Avx512,
}

impl Lanes {
    /// The batch path, refusing one this CPU lacks.
    pub fn path(self) -> Result<Option<BatchPath>> {
        let want = match self {
            Lanes::Auto => return Ok(Some(BatchPath::best())),
            Lanes::Scalar => return Ok(None),
            Lanes::Portable => BatchPath::Portable,
            Lanes::Avx2 => BatchPath::Avx2,
            Lanes::Avx2x8 => BatchPath::Avx2x8,
            Lanes::Avx512 => BatchPath::Avx512,
        };
        if !BatchPath::available().contains(&want) {
            anyhow::bail!(
                "--lanes: this CPU cannot run {}; available: scalar, {}",
                want.name(),
                BatchPath::available()
                    .iter()
                    .map(|p| p.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        Ok(Some(want))
    }
}

fn tolerance(s: &str) -> Result<f64, String> {
    let t: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if (1.0..=tune::MAX_MARGIN_TOLERANCE).contains(&t) {
        Ok(t)
    } else {
        Err(format!("{t} is not in 1-{}", tune::MAX_MARGIN_TOLERANCE))
    }
}

fn parse_objective(s: &str) -> Result<ObjectiveKind, String> {
    s.parse()
        .map_err(|e: research::ResearchError| e.to_string())
}

pub fn exec(args: Args) -> Result<()> {
    let id = args.controller;
    let init = args
        .init
        .iter()
        .map(|g| GainSet::resolve(g, id))
        .collect::<Result<Vec<_>, _>>()?;
    let req = TuneRequest {
        controller: id,
        settings: Settings {
            players: args.players as usize,
            teams: args.teams as usize,
            fixtures: args.fixtures as usize,
            seed: args.seed,
        },
        objective: args.objective,
        bounds: args.bounds,
        options: args.control.options(),
        init,
        tie_joints: args.tie_joints,
        restarts: args.restarts as usize,
        path: args.lanes.path()?,
        plant: match &args.plant {
            None => None,
            Some(p) => {
                let d = hardware::PlantDesc::read_offline(p)?;
                let nominal = match &args.nominal {
                    Some(n) => Some(hardware::PlantDesc::read_nominal(n)?),
                    None => None,
                };
                Some((d, nominal))
            }
        },
        seeds: args.seeds as usize,
        over_seeds: args.over_seeds,
        delay_margin: args.delay_margin as usize,
        margin_tolerance: args.margin_tolerance,
        tune_filter: args.tune_filter,
        compensate_friction: args.compensate_friction,
    };
    req.settings.validate()?;
    tune::bounds(id, &req.bounds)?;
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from(format!("tuned-{id}.toml")));
    let history = args
        .history
        .unwrap_or_else(|| out.with_extension("history.csv"));
    files::check_writable(&out)?;
    files::check_writable(&history)?;
    let stop = stop_flag()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0) as usize)
        .build()?;
    let bar = research::progress::bar(
        args.fixtures * args.restarts,
        args.quiet,
        "fixture {pos}/{len}  best {msg}  [{elapsed_precise}, ETA {eta}]",
    );
    let result = pool.install(|| {
        tune::tune(&req, |r| {
            bar.set(
                r.fixture as u64,
                format!("{:.4e} ({} evaluations)", r.best, r.evaluations),
            );
            !stop.load(Ordering::Relaxed)
        })
    })?;
    bar.finish();
    files::write_or_rescue(&out, result.gains.to_toml().as_bytes())?;
    files::write_or_rescue(&history, tune::history_csv(&result.outcome).as_bytes())?;
    println!(
        "{} {}: best score {:.6e} after {} fixtures, {} evaluations ({} stable; {} repeats kept unevaluated), {:.1} s",
        id,
        if result.interrupted {
            "interrupted"
        } else {
            "tuned"
        },
        result.outcome.best_f,
        result.outcome.fixtures,
        result.evaluations,
        result.stable,
        result.repeats,
        result.wall_s
    );
    if result.outcome.best_f >= tune::divergence_penalty(10.0) {
        tracing::warn!("the best gains found diverge (score {:.3e}); try --bounds signs, more fixtures or another seed", result.outcome.best_f);
    }
    println!(
        "  gains: {}\n  history: {}",
        out.display(),
        history.display()
    );
    Ok(())
}
