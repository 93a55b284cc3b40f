use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use fofpidctl::cli::{parse_list, resolve_target, ControlArgs, TargetArgs};
use fofpidctl::ipc::{self, Connection, RunSettings};
use fofpidctl::{demo, inspect, results};
use fofpidd::closed_loop;
use fofpidd::fuzzy::FuzzyPd;
use fofpidd::{ControllerId, GainSet};
use plant_sim::ScenarioId;
use serde_json::json;
use shm_schema::{Pace, SyncMode, DEFAULT_NAMESPACE};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// fofpidctl: drive, measure and tune the fractional-order fuzzy PID arm controller.
///
/// Controllers: fofpd-i iofpd-i ob-fofpid ob-iofpid tb-fofpid tb-iofpid fofpd-fopid iofpd-iopid.
/// Scenarios: tracking initial-condition disturbance mass-variation combined.
/// Gain sets: `paper` (Table III, built in) or a path to a TOML gain file.
#[derive(Parser, Debug)]
#[command(name = "fofpidctl", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Debug, Clone)]
struct IpcArgs {
    /// Namespace of the fofpidd and plant-sim to talk to (their --namespace).
    #[arg(long, default_value = DEFAULT_NAMESPACE)]
    namespace: String,
    /// `lockstep`: the plant waits for each torque (deterministic, equals `simulate` bit for bit);
    /// `free`: the plant runs on its own 1 kHz clock and holds the last torque, like real drives.
    #[arg(long, default_value = "lockstep", value_name = "lockstep|free")]
    sync: String,
    /// Lockstep pacing: `realtime` (1 kHz wall clock) or `asap` (as fast as possible).
    #[arg(long, default_value = "realtime", value_name = "realtime|asap")]
    pace: String,
}

impl IpcArgs {
    fn settings(&self, control: &ControlArgs) -> Result<RunSettings> {
        let sync = match self.sync.as_str() {
            "lockstep" => SyncMode::Lockstep,
            "free" => SyncMode::Free,
            s => bail!("--sync `{s}` unknown; valid: lockstep, free"),
        };
        let pace = parse_pace(&self.pace)?;
        if sync == SyncMode::Free && pace == Pace::Asap {
            bail!(
                "--pace asap needs --sync lockstep: a free-running plant keeps its own 1 kHz clock"
            );
        }
        Ok(RunSettings {
            sync,
            pace,
            control: control.options()?,
        })
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one scenario over iceoryx2 against a running fofpidd and plant-sim, collect every
    /// telemetry sample, and print ITSE, the per-joint metrics and the timing table.
    Run {
        #[command(flatten)]
        target: TargetArgs,
        #[command(flatten)]
        ipc: IpcArgs,
        /// Print one JSON object (the `simulate` keys plus `timing` and `valid`).
        #[arg(long)]
        json: bool,
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        #[command(flatten)]
        control: ControlArgs,
    },
    /// All 8 controllers × 5 scenarios over IPC, with a progress bar, ending in a Markdown table.
    Suite {
        #[arg(long, default_value = "paper")]
        gains: String,
        #[command(flatten)]
        ipc: IpcArgs,
        #[command(flatten)]
        control: ControlArgs,
    },
    /// The daemon's state (unconfigured / idle / running / fault), loaded controller, cycle
    /// count and timing figures, and the plant's state.
    Status {
        #[arg(long, default_value = DEFAULT_NAMESPACE)]
        namespace: String,
        #[arg(long)]
        json: bool,
    },
    /// A first look: starts plant-sim and fofpidd as child processes, runs `tracking` with
    /// fofpd-fopid at 1 kHz real time in lockstep, prints the result and timing, and stops both.
    Demo {
        #[arg(long, default_value = "fofpd-fopid")]
        controller: String,
        #[arg(long, default_value = "tracking")]
        scenario: String,
        #[arg(long, default_value = "paper")]
        gains: String,
        /// `realtime` (the default, 10 s) or `asap`.
        #[arg(long, default_value = "realtime")]
        pace: String,
    },
    /// Tune a controller's gains with the Most Valuable Player Algorithm (SPEC §10), scoring
    /// each candidate by an offline simulation, in parallel. Writes a gain set that simulate,
    /// run and the daemon accept, with the seed and settings recorded, and the convergence
    /// history as CSV. Ctrl-C stops and still writes the best gains found so far.
    Tune {
        #[arg(long)]
        controller: String,
        #[arg(long, default_value_t = 40)]
        players: usize,
        #[arg(long, default_value_t = 5)]
        teams: usize,
        #[arg(long, default_value_t = 100)]
        fixtures: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Worker threads (default: all cores). The result does not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// `spec` (gains ±120, orders [0.01, 0.99]), `signs` (negative-feedback signs only),
        /// or a TOML file of `NAME = [lo, hi]` per parameter name.
        #[arg(long, default_value = "spec")]
        bounds: String,
        /// `tracking` (the paper's: ITSE of tracking), `sum[:SCENARIOS]` (sum of ITSE) or
        /// `worst-ratio[:SCENARIOS]` (largest ITSE / paper ITSE); SCENARIOS = all or a list.
        #[arg(long, default_value = "tracking")]
        objective: String,
        /// Put this gain set (`tuned`, `paper` or a file) into the initial league as one player;
        /// elitism then never returns anything worse. Repeatable. Not the paper's setting.
        #[arg(long)]
        init: Vec<String>,
        /// Gain file to write (default tuned-CONTROLLER.toml).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Convergence history CSV (default: the gain file with .history.csv).
        #[arg(long)]
        history: Option<PathBuf>,
        /// No progress bar (for logs).
        #[arg(long)]
        quiet: bool,
        #[command(flatten)]
        control: ControlArgs,
    },
    /// Reproduce the paper: all 8 controllers × 5 scenarios, written into DIR as report.md
    /// (Tables III–VIII, ours beside the paper's, ITSE ratios, the paper's conclusions
    /// checked), figures (PNG and SVG) like its Figs. 8–13, results.json and one CSV per run.
    Report {
        /// Gain sets, applied in order: a built-in name (`tuned`, `robust`, `paper`) fills every
        /// controller it has; a file sets the controller it names.
        #[arg(long = "gains", default_value = "tuned", num_args = 1..)]
        gains: Vec<String>,
        /// `offline` (in-process closed loop) or `ipc` (lockstep over iceoryx2 with plant-sim and
        /// fofpidd started for the report; also checks the numbers equal the offline ones).
        #[arg(long, default_value = "offline", value_name = "offline|ipc")]
        via: String,
        #[arg(long, default_value = "report")]
        out: PathBuf,
        #[arg(long)]
        quiet: bool,
    },
    /// Latency benchmark: lockstep round trip over iceoryx2 and the daemon's timer-loop
    /// wake-up latency, p50/p99/p99.9/max over N cycles each, beside cyclictest (rt-tests)
    /// measured in the same invocation. Takes about 2·N/1000 s.
    BenchLatency {
        #[arg(long, default_value_t = 60_000)]
        cycles: u64,
        /// Skip cyclictest (when rt-tests is not installed).
        #[arg(long)]
        no_cyclictest: bool,
        /// cyclictest's SCHED_FIFO priority (fofpidd's default is 80).
        #[arg(long, default_value_t = 80)]
        priority: i32,
        #[arg(long)]
        json: bool,
    },
    /// Run one scenario in this process (plant and controller in one loop) and print ITSE and
    /// the per-joint rise time, settling time and overshoot.
    Simulate {
        #[command(flatten)]
        target: TargetArgs,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
        /// Write the per-sample trajectory (t, θr, θ, e, τ per joint, x, y) to this CSV file.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        #[command(flatten)]
        control: ControlArgs,
    },
    /// Evaluate the fuzzy PD map F(a, b) once (like MATLAB's evalfis).
    Fuzzy {
        #[arg(long, allow_hyphen_values = true)]
        a: f64,
        #[arg(long, allow_hyphen_values = true)]
        b: f64,
        #[arg(long)]
        json: bool,
    },
    /// Print the fuzzy map over an N × N grid of [−10, 10]² as CSV `a,b,u` (like gensurf).
    FuzzySurface {
        #[arg(long, default_value_t = 21)]
        grid: usize,
        /// Print a JSON list of {a, b, u} instead of CSV.
        #[arg(long)]
        json: bool,
    },
    /// Show the Oustaloup approximation of s^ALPHA (N = 5, [1e-3, 1e3] rad/s): zeros, poles,
    /// gain, and magnitude (dB) and phase (deg), continuous and Tustin-discrete at Ts = 1 ms.
    Oustaloup {
        /// Order, strictly inside (0, 1); negative orders are not accepted (use 1 − λ).
        #[arg(long, allow_hyphen_values = true)]
        order: f64,
        /// Frequencies in rad/s, comma-separated (default: one per decade, 1e-3..1e3).
        #[arg(long, value_name = "W1,W2,...")]
        freqs: Option<String>,
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    // Behave like other Unix tools when the reader goes away (`fofpidctl ... | head`): Rust
    // ignores SIGPIPE by default, which turns a closed pipe into a panic.
    // SAFETY: setting a signal's disposition to its default at start-up, before any thread.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn parse_pace(pace: &str) -> Result<Pace> {
    match pace {
        "realtime" => Ok(Pace::Realtime),
        "asap" => Ok(Pace::Asap),
        p => bail!("--pace `{p}` unknown; valid: realtime, asap"),
    }
}

fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed))
        .context("installing the Ctrl-C handler")?;
    Ok(stop)
}

fn run_json(
    run: &ipc::IpcRun,
    id: ControllerId,
    sid: ScenarioId,
    gains: &GainSet,
) -> serde_json::Value {
    let mut v = results::metrics_json(&run.metrics);
    v["controller"] = json!(id.as_str());
    v["scenario"] = json!(sid.as_str());
    v["gains"] = json!(gains.origin);
    v["valid"] = json!(run.timing.valid);
    v["problems"] = json!(run.problems);
    v["timing"] = serde_json::to_value(&run.timing).unwrap_or_default();
    v
}

fn print_run(run: &ipc::IpcRun, id: ControllerId, sid: ScenarioId, gains: &GainSet) {
    let title = format!("{} on {} (gains {}), over IPC", id, sid, gains.origin);
    print!("{}", results::metrics_table(&title, &run.metrics));
    print!("{}", results::run_timing_table(&run.timing));
    for p in &run.problems {
        println!("  problem: {p}");
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run {
            target,
            ipc: ipc_args,
            json,
            csv,
            control,
        } => {
            let (id, sid, gains) = target.resolve()?;
            let settings = ipc_args.settings(&control)?;
            let stop = stop_flag()?;
            let conn = Connection::open(&ipc_args.namespace)?;
            let scen = sid.scenario();
            let out = ipc::run(&conn, &gains, &scen, settings, csv.is_some(), &stop)?;
            if let Some(path) = &csv {
                results::write_trajectory_csv(path, &out.trajectory, &scen.plant)?;
            }
            if json {
                println!("{}", run_json(&out, id, sid, &gains));
            } else {
                print_run(&out, id, sid, &gains);
            }
            if !out.timing.valid {
                bail!("the run is invalid: {}", out.problems.join("; "));
            }
        }
        Command::Suite {
            gains,
            ipc: ipc_args,
            control,
        } => {
            let settings = ipc_args.settings(&control)?;
            let stop = stop_flag()?;
            let conn = Connection::open(&ipc_args.namespace)?;
            let table = demo::suite(&conn, &gains, settings, &stop)?;
            println!("{table}");
        }
        Command::Status { namespace, json } => {
            let conn = Connection::open(&namespace)?;
            let d = conn.daemon_status()?;
            let p = conn.plant_status();
            demo::print_status(&d, p.as_ref().ok(), json);
            if let Err(e) = p {
                eprintln!("note: {e}");
            }
        }
        Command::Tune {
            controller,
            players,
            teams,
            fixtures,
            seed,
            threads,
            bounds,
            objective,
            out,
            history,
            quiet,
            control,
            init,
        } => {
            let id: ControllerId = controller.parse()?;
            let init = init
                .iter()
                .map(|g| GainSet::resolve(g, id))
                .collect::<Result<Vec<_>, _>>()?;
            let req = fofpidctl::tune::TuneRequest {
                controller: id,
                settings: fofpidctl::mvpa::Settings {
                    players,
                    teams,
                    fixtures,
                    seed,
                },
                objective: fofpidctl::tune::ObjectiveKind::parse(&objective)?,
                bounds,
                options: control.options()?,
                init,
            };
            req.settings.validate().map_err(anyhow::Error::msg)?;
            fofpidctl::tune::bounds(id, &req.bounds)?;
            let out = out.unwrap_or_else(|| PathBuf::from(format!("tuned-{id}.toml")));
            let history = history.unwrap_or_else(|| out.with_extension("history.csv"));
            let stop = stop_flag()?;
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads.unwrap_or(0))
                .build()?;
            let bar = if quiet {
                indicatif::ProgressBar::hidden()
            } else {
                indicatif::ProgressBar::new(fixtures as u64)
            };
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:30} fixture {pos}/{len}  best {msg}  [{elapsed_precise}, ETA {eta}]",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            let result = pool.install(|| {
                fofpidctl::tune::tune(&req, |r| {
                    bar.set_position(r.fixture as u64);
                    bar.set_message(format!("{:.4e} ({} evaluations)", r.best, r.evaluations));
                    !stop.load(Ordering::Relaxed)
                })
            })?;
            bar.finish();
            fofpidctl::results::write_atomically(&out, &result.gains.to_toml())?;
            fofpidctl::results::write_atomically(
                &history,
                &fofpidctl::tune::history_csv(&result.outcome),
            )?;
            println!(
                "{} {}: best score {:.6e} after {} fixtures, {} evaluations ({} stable), {:.1} s",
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
                result.wall_s
            );
            println!(
                "  gains: {}\n  history: {}",
                out.display(),
                history.display()
            );
        }
        Command::Report {
            gains,
            via,
            out,
            quiet,
        } => {
            use fofpidctl::report::{self, Via};
            let via = match via.as_str() {
                "offline" => Via::Offline,
                "ipc" => Via::Ipc,
                v => bail!("--via `{v}` unknown; valid: offline, ipc"),
            };
            let (sets, label) = report::resolve_gains(&gains)?;
            let stop = stop_flag()?;
            let runs = report::run_all(&sets, via, &stop, quiet)?;
            let matches = match via {
                Via::Ipc => Some(report::same_numbers(
                    &runs,
                    &report::run_all(&sets, Via::Offline, &stop, true)?,
                )),
                Via::Offline => None,
            };
            let files = report::write(&out, &runs, &sets, &label, via, matches)?;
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
                out.display()
            );
        }
        Command::BenchLatency {
            cycles,
            no_cyclictest,
            priority,
            json,
        } => {
            let stop = stop_flag()?;
            let r = fofpidctl::bench::run(cycles, !no_cyclictest, priority, &stop)?;
            if json {
                println!("{}", serde_json::to_string(&r)?);
            } else {
                fofpidctl::bench::print(&r);
            }
        }
        Command::Demo {
            controller,
            scenario,
            gains,
            pace,
        } => {
            let (id, sid, gains) = resolve_target(&controller, &scenario, &gains)?;
            let pace = parse_pace(&pace)?;
            let stop = stop_flag()?;
            let out = demo::demo(&gains, sid, pace, &stop)?;
            print_run(&out, id, sid, &gains);
        }
        Command::Simulate {
            target,
            json,
            csv,
            control,
        } => {
            let (id, sid, gains) = target.resolve()?;
            let scen = sid.scenario();
            let out = closed_loop::simulate(&gains, &scen, control.options()?, csv.is_some());
            if let Some(path) = &csv {
                results::write_trajectory_csv(path, &out.trajectory, &scen.plant)?;
            }
            if json {
                let mut v = results::metrics_json(&out.metrics);
                v["controller"] = json!(id.as_str());
                v["scenario"] = json!(sid.as_str());
                v["gains"] = json!(gains.origin);
                println!("{v}");
            } else {
                let title = format!("{} on {} (gains {}), offline", id, sid, gains.origin);
                print!("{}", results::metrics_table(&title, &out.metrics));
                if let Some(p) = &csv {
                    println!("  trajectory: {}", p.display());
                }
            }
        }
        Command::Fuzzy { a, b, json } => {
            let u = FuzzyPd::new().eval(a, b);
            if json {
                println!("{}", json!({"a": a, "b": b, "u": u}));
            } else {
                println!("{u}");
            }
        }
        Command::FuzzySurface { grid, json } => {
            if grid < 2 {
                bail!("--grid must be at least 2, got {grid}");
            }
            let pts = inspect::fuzzy_surface(grid);
            if json {
                let v: Vec<_> = pts
                    .iter()
                    .map(|(a, b, u)| json!({"a": a, "b": b, "u": u}))
                    .collect();
                println!("{}", serde_json::Value::Array(v));
            } else {
                println!("a,b,u");
                for (a, b, u) in pts {
                    println!("{a},{b},{u}");
                }
            }
        }
        Command::Oustaloup { order, freqs, json } => {
            if !(order > 0.0 && order < 1.0) {
                bail!("--order must lie strictly inside (0, 1), got {order}");
            }
            let freqs = match freqs {
                Some(s) => parse_list("--freqs", &s)?,
                None => inspect::DEFAULT_FREQS.to_vec(),
            };
            if let Some(w) = freqs.iter().find(|w| !(**w > 0.0 && w.is_finite())) {
                bail!("--freqs: every frequency must be a positive number of rad/s, got {w}");
            }
            let v = inspect::oustaloup_json(order, &freqs, plant_sim::TS);
            if json {
                println!("{v}");
            } else {
                print_oustaloup(&v).context("formatting")?;
            }
        }
    }
    Ok(())
}

fn print_oustaloup(v: &serde_json::Value) -> Result<()> {
    let list = |k: &str| -> String {
        v[k].as_array()
            .map(|a| {
                a.iter()
                    .map(|x| format!("{:.6e}", x.as_f64().unwrap_or(f64::NAN)))
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .unwrap_or_default()
    };
    println!("Oustaloup s^{} (N = 5, band [1e-3, 1e3] rad/s)", v["order"]);
    println!("gain  {:.6e}", v["gain"].as_f64().unwrap_or(f64::NAN));
    println!("zeros {}", list("zeros"));
    println!("poles {}", list("poles"));
    println!(
        "{:>12} {:>10} {:>10} {:>12} {:>12}",
        "w (rad/s)", "mag (dB)", "phase (°)", "mag_d (dB)", "phase_d (°)"
    );
    for r in v["response"].as_array().into_iter().flatten() {
        let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
        println!(
            "{:>12.4e} {:>10.4} {:>10.4} {:>12.4} {:>12.4}",
            f("w"),
            f("mag_db"),
            f("phase_deg"),
            f("mag_db_discrete"),
            f("phase_deg_discrete")
        );
    }
    Ok(())
}
