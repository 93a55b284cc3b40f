//! `fofpidctl sweep` and `fofpidctl sweep merge`.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::{Args as ClapArgs, Subcommand};
use control::ControllerId;
use research::files;
use research::sweep::{self, Design, Param, Range, Shard, SweepResult, SweepSpec};

use super::args::{ControlArgs, MethodArg};
use super::tune::Lanes;

/// Robustness maps: run controllers over a grid (or a seeded Monte Carlo sample) of plant and
/// scenario changes around a base scenario (payload mass, link masses, disturbance amplitude,
/// initial offset), in SIMD lanes on every core, and write PREFIX.csv, PREFIX.json and
/// PREFIX.png (ITSE against the parameter, one line per controller, log scale; for Monte Carlo,
/// each controller's ITSE distribution). `--shard I/N` computes one deterministic block of the
/// points (no PNG); `fofpidctl sweep merge` combines the N shard files into exactly the files
/// an unsharded run writes. Divergent runs are kept as rows with no ITSE.
///
/// Default: payload −50 %…+100 % in 64 points on `tracking` for all eight controllers with
/// their `robust` gains where there are some, else `tuned`.
#[derive(ClapArgs, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    merge: Option<Merge>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand, Debug)]
enum Merge {
    /// Combine shard files (the PREFIX.json of each `--shard I/N` run) into the whole sweep's
    /// CSV, JSON and PNG, byte for byte what the unsharded run writes. Refuses shards of
    /// different sweeps, a missing or repeated shard, and truncated files.
    Merge(MergeArgs),
}

#[derive(ClapArgs, Debug)]
struct MergeArgs {
    /// The shards' JSON files, in any order.
    #[arg(required = true, value_name = "SHARD.json")]
    shards: Vec<PathBuf>,
    /// Output prefix: writes PREFIX.csv, PREFIX.json, PREFIX.png.
    #[arg(long, default_value = "sweep", value_name = "PREFIX")]
    out: PathBuf,
    /// Skip the PNG.
    #[arg(long)]
    no_plot: bool,
}

#[derive(ClapArgs, Debug)]
struct RunArgs {
    /// The scenario every point starts from (its masses, disturbance and initial angles).
    #[arg(long, value_enum, default_value_t = arm::ScenarioId::Tracking)]
    scenario: arm::ScenarioId,
    /// Grid: the parameter to vary (payload and link-mass in % change; disturbance amplitude
    /// in N·m, 0-200; offset in rad, -1..1; masses -90..1000 %).
    #[arg(long, value_enum, default_value_t = Param::Payload, conflicts_with = "monte_carlo")]
    param: Param,
    /// Grid: first value (default -50 for masses, 0 otherwise).
    #[arg(long, allow_hyphen_values = true)]
    from: Option<f64>,
    /// Grid: last value (default 100 for masses, 5 N·m for the disturbance, 0.3 rad for offset).
    #[arg(long, allow_hyphen_values = true)]
    to: Option<f64>,
    /// Grid: number of points, ends included (1-1000000).
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u64).range(1..=sweep::MAX_POINTS as u64))]
    points: u64,
    /// Monte Carlo instead of a grid: this many samples (1-1000000), each drawing every
    /// --vary range uniformly.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=sweep::MAX_POINTS as u64))]
    monte_carlo: Option<u64>,
    /// Monte Carlo: a parameter and its range, NAME=LO:HI (repeatable), e.g.
    /// `--vary payload=-50:100 --vary offset=-0.2:0.2`.
    #[arg(long, value_name = "NAME=LO:HI", value_parser = parse_range, requires = "monte_carlo")]
    vary: Vec<Range>,
    /// Monte Carlo seed (any unsigned 64-bit number); recorded in the output.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Controllers, comma-separated (default: all eight).
    #[arg(long, value_enum, value_delimiter = ',')]
    controllers: Vec<ControllerId>,
    /// Gain sets in order of preference, comma-separated or repeated (as everywhere): each
    /// controller runs the first that has it (`robust`, `tuned`, `hardware`, `paper` or files).
    #[arg(long, value_delimiter = ',', num_args = 1.., default_value = "robust,tuned")]
    gains: Vec<String>,
    /// Compute only block I (from 0) of N of the points, for a job array; merge the shards'
    /// JSON files with `fofpidctl sweep merge`.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    shard: Option<Shard>,
    /// Output prefix: writes PREFIX.csv, PREFIX.json and (unsharded) PREFIX.png; checked
    /// before any run.
    #[arg(long, default_value = "sweep", value_name = "PREFIX")]
    out: PathBuf,
    /// Skip the PNG.
    #[arg(long)]
    no_plot: bool,
    /// Worker threads (1-1024; default: all cores). The output does not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    threads: Option<u64>,
    /// How runs are simulated: `auto` (the fastest SIMD path of this CPU), `scalar` (one by
    /// one), `portable`, `avx2`, `avx2x8` (two groups of four) or `avx512`, on the ideal plant
    /// or --plant's. Every choice gives the same bits.
    #[arg(long, value_enum, default_value_t = Lanes::Auto)]
    lanes: Lanes,
    /// No progress: no bar on a terminal, no progress lines in a log.
    #[arg(long)]
    quiet: bool,
    /// Run every point on this plant description file's hardware (sensors, drives, friction,
    /// faults), as plant-sim --plant runs it, in SIMD lanes like the ideal plant.
    #[arg(long, value_name = "FILE")]
    plant: Option<PathBuf>,
    #[command(flatten)]
    control: ControlArgs,
}

fn parse_range(s: &str) -> Result<Range, String> {
    s.parse()
        .map_err(|e: research::ResearchError| e.to_string())
}

fn parse_shard(s: &str) -> Result<Shard, String> {
    s.parse()
        .map_err(|e: research::ResearchError| e.to_string())
}

fn with_ext(prefix: &Path, ext: &str) -> PathBuf {
    let mut s = prefix.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

pub fn exec(args: Args) -> Result<()> {
    match args.merge {
        Some(Merge::Merge(m)) => merge(m),
        None => run(args.run),
    }
}

fn run(a: RunArgs) -> Result<()> {
    let design = match a.monte_carlo {
        Some(n) => Design::MonteCarlo {
            samples: n as usize,
            seed: a.seed,
            vary: a.vary.clone(),
        },
        None => {
            let (from, to) = match a.param {
                Param::Payload | Param::LinkMass => (-50.0, 100.0),
                Param::Disturbance => (0.0, 5.0),
                Param::Offset => (0.0, 0.3),
            };
            Design::Grid {
                param: a.param,
                from: a.from.unwrap_or(from),
                to: a.to.unwrap_or(to),
                points: a.points as usize,
            }
        }
    };
    let ids = if a.controllers.is_empty() {
        ControllerId::ALL.to_vec()
    } else {
        a.controllers.clone()
    };
    let resolved = sweep::entries(&ids, &a.gains)?;
    let options = a.control.options();
    let plant = match &a.plant {
        Some(p) => Some(hardware::PlantDesc::read_offline(p)?),
        None => None,
    };
    let spec = SweepSpec {
        scenario: a.scenario,
        design,
        controllers: resolved.iter().map(|r| r.0.clone()).collect(),
        method: match a.control.method {
            MethodArg::Oustaloup => "abc".into(),
            MethodArg::Gl => format!("gl:{}", a.control.gl_memory),
        },
        feedforward: options.feedforward,
        plant: plant.as_ref().map(|d| d.describe()),
    };
    spec.validate()?;
    let shard = a.shard.unwrap_or(Shard::WHOLE);
    let plot = !a.no_plot && shard.count == 1;
    let (csv, json, png) = (
        with_ext(&a.out, "csv"),
        with_ext(&a.out, "json"),
        with_ext(&a.out, "png"),
    );
    files::check_writable(&csv)?;
    files::check_writable(&json)?;
    if plot {
        files::check_writable(&png)?;
    }
    let path = a.lanes.path()?;
    let gains: Vec<_> = resolved.into_iter().map(|r| r.1).collect();
    let runs = shard.range(spec.points()).len() * gains.len();
    let bar = research::progress::bar(
        runs as u64,
        a.quiet,
        "{pos}/{len} runs  [{elapsed_precise}, ETA {eta}]",
    );
    let stop = super::args::stop_flag()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0) as usize)
        .build()?;
    let started = std::time::Instant::now();
    let result = pool.install(|| {
        sweep::run_on(&spec, &gains, shard, path, plant.as_ref(), |done, _| {
            bar.set_position(done as u64);
            !stop.load(std::sync::atomic::Ordering::Relaxed)
        })
    })?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    if !result.is_complete() {
        // Keep what was computed, but never under the names a complete sweep (or a shard that
        // merge would accept) writes.
        let partial = with_ext(&a.out, "partial.csv");
        files::write_or_rescue(&partial, result.to_csv().as_bytes())?;
        anyhow::bail!(
            "interrupted after {} of {runs} runs; the finished rows are in {} (no JSON or PNG written)",
            result.rows.len(),
            partial.display()
        );
    }
    write(&result, &csv, &json, plot.then_some(png.as_path()))?;
    let divergent = result.rows.iter().filter(|r| r.divergent).count();
    let how = format!(
        "{}{}",
        path.map_or("scalar", |p| p.name()),
        if plant.is_some() {
            ", the plant file's loop"
        } else {
            ""
        }
    );
    println!(
        "sweep: {} runs ({} points{} × {} controllers, {}) in {:.3} s, {:.0} runs/s; {divergent} divergent",
        result.rows.len(),
        shard.range(spec.points()).len(),
        if shard.count > 1 { format!(" of {}, shard {}/{}", spec.points(), shard.index, shard.count) } else { String::new() },
        gains.len(),
        how,
        wall,
        result.rows.len() as f64 / wall
    );
    println!(
        "  {}\n  {}{}",
        csv.display(),
        json.display(),
        if plot {
            format!("\n  {}", png.display())
        } else {
            String::new()
        }
    );
    Ok(())
}

fn write(result: &SweepResult, csv: &Path, json: &Path, png: Option<&Path>) -> Result<()> {
    files::write_or_rescue(csv, result.to_csv().as_bytes())?;
    files::write_or_rescue(json, result.to_json().as_bytes())?;
    if let Some(png) = png {
        research::figures::write_sweep(png, result)?;
    }
    Ok(())
}

fn merge(m: MergeArgs) -> Result<()> {
    let (csv, json, png) = (
        with_ext(&m.out, "csv"),
        with_ext(&m.out, "json"),
        with_ext(&m.out, "png"),
    );
    files::check_writable(&csv)?;
    files::check_writable(&json)?;
    let parts = m
        .shards
        .iter()
        .map(|p| {
            let name = p.display().to_string();
            let text = std::fs::read_to_string(p)
                .map_err(|e| ops::OpsError::io("cannot read shard", &name, e))?;
            Ok((name.clone(), SweepResult::from_json(&name, &text)?))
        })
        .collect::<Result<Vec<_>>>()?;
    let n = parts.len();
    let result = sweep::merge(parts)?;
    write(&result, &csv, &json, (!m.no_plot).then_some(png.as_path()))?;
    println!(
        "sweep merge: {n} shards, {} rows\n  {}\n  {}",
        result.rows.len(),
        csv.display(),
        json.display()
    );
    Ok(())
}
