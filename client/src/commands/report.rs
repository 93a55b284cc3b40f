//! `fofpidctl report`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args as ClapArgs;
use ops::launch::{System, SystemOptions};
use research::files;
use research::report::{self, Via};

use super::args::stop_flag;

/// Reproduce the paper: all 8 controllers × 5 scenarios, written into DIR as report.md
/// (Tables III–VIII, ours beside the paper's, ITSE ratios, the paper's conclusions checked),
/// figures (PNG and SVG) like its Figs. 8–13, results.json and one CSV per run.
#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Gain sets in order of preference, comma-separated or repeated (as everywhere): each
    /// controller runs the first that has it; a built-in name (`tuned`, `robust`, `hardware`,
    /// `paper`) has the controllers it has, a file the one it names.
    #[arg(long = "gains", default_value = "tuned", num_args = 1.., value_delimiter = ',')]
    gains: Vec<String>,
    /// How the runs are made.
    #[arg(long, value_enum, default_value_t = Via::Offline)]
    via: Via,
    /// Output directory (created; checked before the runs start).
    #[arg(long, default_value = "report")]
    out: PathBuf,
    /// No progress: no bar on a terminal, no progress lines in a log.
    #[arg(long)]
    quiet: bool,
    /// Also run every controller and scenario on this plant description file (sensors,
    /// drives, friction, faults) and write plant.md / plant.json: its ITSE beside the ideal
    /// plant's, and which controllers survive.
    #[arg(long, value_name = "FILE")]
    plant: Option<PathBuf>,
    /// With --plant: the controller's model (feedback linearisation) from this file's [arm],
    /// instead of Table I's, to study model mismatch.
    #[arg(long, value_name = "FILE", requires = "plant")]
    nominal: Option<PathBuf>,
}

pub fn exec(args: Args) -> Result<()> {
    let (sets, label) = report::resolve_gains(&args.gains)?;
    let desc = match &args.plant {
        Some(p) => Some(hardware::PlantDesc::read_offline(p)?),
        None => None,
    };
    let nominal = match &args.nominal {
        Some(p) => Some(hardware::PlantDesc::read_nominal(p)?),
        None => None,
    };
    files::check_dir_writable(&args.out)?;
    let stop = stop_flag()?;
    let (runs, matches) = match args.via {
        Via::Offline => (report::run_all(&sets, None, &stop, args.quiet)?, None),
        Via::Ipc => {
            let sys = System::start(SystemOptions::default())?;
            let mut runner = ops::suite::report_runner(&sys, &stop);
            let runs = report::run_all(&sets, Some(&mut runner), &stop, args.quiet)?;
            let offline = report::run_all(&sets, None, &stop, true)?;
            let matches = report::same_numbers(&runs, &offline);
            (runs, Some(matches))
        }
    };
    let files = report::write(&args.out, &runs, &sets, &label, args.via, matches)?;
    print!("{}", report::summary(&runs));
    if let Some(m) = matches {
        println!(
            "IPC lockstep numbers {} the offline ones",
            if m {
                "equal, to the last bit,"
            } else {
                "DIFFER from"
            }
        );
    }
    println!(
        "wrote {} files into {} (report.md, results.json, figures, runs/)",
        files.len(),
        args.out.display()
    );
    if let Some(d) = &desc {
        let rows = report::plant_comparison(&sets, d, nominal);
        let md = report::plant_markdown(&rows, d, nominal, &label);
        files::write_atomically(&args.out.join("plant.md"), md.as_bytes())?;
        files::write_atomically(
            &args.out.join("plant.json"),
            serde_json::to_string_pretty(&serde_json::json!({
                "plant": d.describe(),
                "gains": label,
                "rows": rows,
            }))?
            .as_bytes(),
        )?;
        print!("{md}");
        println!("wrote plant.md and plant.json into {}", args.out.display());
    }
    Ok(())
}
