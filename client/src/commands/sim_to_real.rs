//! `fofpidctl sim-to-real`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args as ClapArgs;
use research::{files, report, sim_to_real};

/// The sim-to-real table: `tracking` for every controller of each gain set on the ideal plant
/// and on each plant file, over noise seeds (not those of tuning), each plant figure beside
/// the file's sensor floor (the ITSE of the reference itself through its sensors), the true
/// states' ITSE beside the measured; whether each fractional-order structure still beats its
/// integer-order twin. Writes DIR/sim-to-real.md, .json and fig-sim-to-real.png, and prints
/// the table.
#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Gain sets, one column group each: built-in names (`tuned`, `hardware`, `robust`,
    /// `paper`) or `LABEL=DIR` of gain files named CONTROLLER.toml.
    #[arg(long = "gains", default_values = ["tuned", "hardware"], num_args = 1..)]
    gains: Vec<String>,
    /// Plant description files, one column group each.
    #[arg(long = "plant", value_name = "FILE", num_args = 1.., required = true)]
    plants: Vec<PathBuf>,
    /// Noise seeds: FIRST-LAST (at most 1000 seeds) or a comma list.
    #[arg(long, default_value = "101-110", value_parser = parse_seeds)]
    seeds: Seeds,
    /// Output directory (created; checked before the runs start).
    #[arg(long, default_value = "sim-to-real")]
    out: PathBuf,
    /// No progress: no bar on a terminal, no progress lines in a log.
    #[arg(long)]
    quiet: bool,
}

#[derive(Clone, Debug)]
pub struct Seeds(Vec<u64>);

fn parse_seeds(s: &str) -> Result<Seeds, String> {
    let v: Vec<u64> = match s.split_once('-') {
        Some((a, b)) => {
            let (a, b): (u64, u64) = (
                a.trim().parse().map_err(|e| format!("`{a}`: {e}"))?,
                b.trim().parse().map_err(|e| format!("`{b}`: {e}"))?,
            );
            if b < a || b - a >= 1000 {
                return Err(format!(
                    "`{s}`: FIRST-LAST with FIRST ≤ LAST, at most 1000 seeds"
                ));
            }
            (a..=b).collect()
        }
        None => s
            .split(',')
            .map(|x| x.trim().parse().map_err(|e| format!("`{x}`: {e}")))
            .collect::<Result<_, _>>()?,
    };
    if v.is_empty() || v.len() > 1000 {
        return Err("give 1 to 1000 seeds".into());
    }
    Ok(Seeds(v))
}

pub fn exec(args: Args) -> Result<()> {
    let mut sets = Vec::new();
    for spec in &args.gains {
        let (label, sets_of) = match spec.split_once('=') {
            Some((label, dir)) => {
                let mut m = report::GainSets::new();
                for id in control::ControllerId::ALL {
                    let p = PathBuf::from(dir).join(format!("{id}.toml"));
                    if p.exists() {
                        m.insert(id, control::GainSet::load(&p, Some(id))?);
                    }
                }
                anyhow::ensure!(
                    !m.is_empty(),
                    "--gains {spec}: no CONTROLLER.toml files in {dir}"
                );
                (label.to_string(), m)
            }
            None => {
                let mut m = report::GainSets::new();
                for id in control::gains::builtin_controllers(spec) {
                    m.insert(id, control::GainSet::resolve(spec, id)?);
                }
                anyhow::ensure!(
                    !m.is_empty(),
                    "--gains {spec}: not a built-in set ({}); use LABEL=DIR for files",
                    control::gains::builtin_sets().join(", ")
                );
                (spec.clone(), m)
            }
        };
        sets.push((label, sets_of));
    }
    let plants = args
        .plants
        .iter()
        .map(|p| {
            let name = p.file_stem().map_or_else(
                || p.display().to_string(),
                |s| s.to_string_lossy().into_owned(),
            );
            Ok((name, hardware::PlantDesc::read_offline(p)?))
        })
        .collect::<Result<Vec<_>>>()?;
    files::check_dir_writable(&args.out)?;
    let seeds = &args.seeds.0;
    let stop = super::args::stop_flag()?;
    let bar = research::progress::runs_bar(
        sim_to_real::runs(&sets, plants.len(), seeds.len()),
        args.quiet,
    );
    let rows = sim_to_real::evaluate(&sets, &plants, seeds, &|| {
        bar.inc(1);
        !stop.load(std::sync::atomic::Ordering::Relaxed)
    });
    bar.finish_and_clear();
    let rows = rows?;
    let last = sets.last().map(|(l, s)| (l.as_str(), s));
    let written = sim_to_real::write(&args.out, &rows, &plants, seeds, last)?;
    print!("{}", sim_to_real::markdown(&rows, &plants, seeds));
    for w in written {
        eprintln!("wrote {}", w.display());
    }
    Ok(())
}
