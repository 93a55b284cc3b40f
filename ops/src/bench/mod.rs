//! `fofpidctl bench`: the product's latency beside the machine's own floors, in one invocation.
//!
//! Four phases of `duration` seconds at 1 kHz each, interleaved in slices (10 s by default:
//! floor, figure, floor, figure, ...) so that the machine's minute-to-minute noise weighs on a
//! figure and its floor alike, every floor with the same CPU and SCHED_FIFO priority:
//! 1. **OS wake-up floor**: cyclictest (rt-tests, read from its `--json` histogram), or when it
//!    is missing a built-in absolute-deadline sleeper that does what cyclictest does
//!    (`clock_nanosleep(TIMER_ABSTIME)`, `mlockall`, `/dev/cpu_dma_latency` held at 0).
//! 2. **Free coupling**: fofpidd's trigger (`timer` by default) against plant-sim's own clock:
//!    wake-up latency, compute, state age, overruns, stale cycles.
//! 3. **Raw iceoryx2 floor**: this process publishes a `JointState` once a millisecond and a
//!    child (`fofpidctl bench-echo`) answers each with a `TorqueCommand`, waiting with the
//!    daemon's own bounded-spin policy ([`timing::poll::StatePoller`]) and doing nothing else.
//! 4. **Lockstep**: plant-sim and fofpidd at the same placement as the floor's two ends,
//!    `fofpd-fopid` with its tuned gains: round trip (state publish → torque received) and
//!    compute.
//!
//! Every figure is kept as a full HDR histogram: `.hgrm` percentile files, HdrHistogram V2
//! encodings (mergeable across runs), `bench.md`, `bench.json` and a log-percentile PNG. A
//! phase that fails (a missing tool, an invalid run) is reported in `problems` and the others'
//! figures are still written.

//!
//! One module per part: [`os_floor`] (cyclictest or the built-in sleeper), [`ipc_floor`] (the
//! raw iceoryx2 round trip and `bench-echo`), [`product`] (the free and lockstep runs of the
//! real processes), [`load`] (background load), [`machine`] (what the machine is),
//! [`output`] (tables, targets, JSON, histogram files) and `plot` (the figure); this module
//! holds the options, the report and the schedule that interleaves the phases.

use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use arm::{ScenarioId, PERIOD_NS};
use control::{ControlOptions, ControllerId, GainSet};
use hdrhistogram::Histogram;
use shm_schema::{Names, Pace, SyncMode, Trigger};
use timing::{monotonic_ns, sleep_until_ns, TimingHistogram};

use crate::ipc::{self, RunSettings};
use crate::launch::{exe_dir, System, SystemOptions};
use crate::{OpsError, Result};
use research::files;

pub mod ipc_floor;
pub mod load;
pub mod machine;
pub mod os_floor;
pub mod output;
mod plot;
pub mod product;
pub mod switching;

use load::start_load;
use product::{free_run, lockstep_run, system};

pub use ipc_floor::echo;
pub use machine::{machine, now_utc, Machine};
pub use os_floor::parse_cyclictest_json;
pub use output::{at, json, markdown, read_histograms, targets, write, Target, QUANTILES};

/// Which couplings of the product to measure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Couplings {
    /// Lockstep (round trip) and free coupling (the trigger's wake-up).
    Both,
    Lockstep,
    Free,
}

/// Background load during every phase (stress-ng, SCHED_OTHER, one worker per CPU).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Load {
    None,
    /// `stress-ng --cpu N`.
    Cpu,
    /// `stress-ng --io N --hdd 1` in a private temporary directory.
    Io,
}

/// Where the OS wake-up floor comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OsFloor {
    /// cyclictest if installed, else the built-in sleeper.
    Auto,
    Cyclictest,
    Builtin,
}

#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Seconds per phase.
    pub duration_s: u64,
    /// Phases alternate in slices of this many seconds.
    pub slice_s: u64,
    pub trigger: Trigger,
    pub couplings: Couplings,
    pub priority: i32,
    /// The daemon's CPU (and the floors' measuring side).
    pub cpu: usize,
    /// The plant's CPU (and the floors' other side).
    pub plant_cpu: usize,
    pub load: Load,
    pub os_floor: OsFloor,
    /// A shell command run beside the system for the whole benchmark (`{ns}`: its namespace).
    pub attach: Option<String>,
    /// Seconds between starting `attach` and the first phase.
    pub attach_settle_s: u64,
}

/// The `--attach` command, in a process group of its own, ended with it.
struct Attached(std::process::Child);

impl Attached {
    fn start(cmd: &str, namespace: &str) -> std::io::Result<Attached> {
        use std::os::unix::process::CommandExt;
        let child = crate::launch::command("/bin/sh")
            .arg("-c")
            .arg(cmd.replace("{ns}", namespace))
            .process_group(0)
            .spawn()?;
        Ok(Attached(child))
    }
}

impl Drop for Attached {
    fn drop(&mut self) {
        // SAFETY: kill(2) on the process group this benchmark made for the command.
        unsafe { libc::kill(-(self.0.id() as i32), libc::SIGTERM) };
        let _ = self.0.wait();
    }
}

/// One timing figure of the benchmark, in ns.
#[derive(Clone, Debug)]
pub struct Figure {
    /// File stem and JSON key, e.g. `lockstep_round_trip`.
    pub key: &'static str,
    pub title: String,
    pub histogram: Histogram<u64>,
    /// Key of the floor this figure is judged against.
    pub floor: Option<&'static str>,
}

pub struct BenchReport {
    pub options: BenchOptions,
    pub command_line: String,
    pub started: String,
    pub machine: Machine,
    pub figures: Vec<Figure>,
    /// "cyclictest 2.40" or the built-in sleeper, and why.
    pub os_floor_source: Option<String>,
    pub load: String,
    pub timer_overruns: Option<u64>,
    pub stale_cycles: Option<u64>,
    pub problems: Vec<String>,
}

impl BenchReport {
    pub fn figure(&self, key: &str) -> Option<&Figure> {
        self.figures.iter().find(|f| f.key == key)
    }
}

/// Figure keys.
pub const OS_FLOOR: &str = "os_wakeup_floor";
pub const IPC_FLOOR: &str = "iceoryx2_round_trip_floor";
pub const LOCKSTEP_ROUND_TRIP: &str = "lockstep_round_trip";
pub const LOCKSTEP_COMPUTE: &str = "lockstep_compute";
pub const WAKE: &str = "free_wake_latency";
pub const FREE_COMPUTE: &str = "free_compute";
pub const FREE_STATE_AGE: &str = "free_state_age";

/// A gain set with the fofpd-fopid structure but zero scaling gains: the cycle does all the
/// work of the real controller while the arm holds still under gravity compensation, so a
/// stall of the machine in free coupling cannot make the benchmark's arm diverge.
pub(super) fn hold_still() -> Result<GainSet> {
    let j = [0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.5];
    Ok(GainSet::from_flat(ControllerId::FofpdFopid, &j.repeat(3))?)
}

pub(super) fn new_histogram() -> Histogram<u64> {
    TimingHistogram::new().histogram().clone()
}

/// Histograms merged over the slices.
pub(super) struct Acc {
    figures: Vec<Figure>,
    problems: std::collections::BTreeMap<String, usize>,
}

impl Acc {
    fn add(
        &mut self,
        key: &'static str,
        title: &str,
        floor: Option<&'static str>,
        h: &Histogram<u64>,
    ) {
        match self.figures.iter_mut().find(|f| f.key == key) {
            // Same bounds everywhere (TimingHistogram's), so adding cannot fail.
            Some(f) => {
                let _ = f.histogram.add(h);
            }
            None => self.figures.push(Figure {
                key,
                title: title.to_string(),
                histogram: h.clone(),
                floor,
            }),
        }
    }
    fn problem(&mut self, p: String) {
        *self.problems.entry(p).or_default() += 1;
    }
}

/// Runs every phase in slices of `slice_s`, each floor just before the figure it bounds, so a
/// minute of a noisy machine weighs on both alike; a phase that fails becomes a problem and
/// the others still run.
pub fn run(opts: BenchOptions, command_line: String, stop: &AtomicBool) -> BenchReport {
    let mut r = BenchReport {
        command_line,
        started: now_utc(),
        machine: machine(),
        figures: Vec::new(),
        os_floor_source: None,
        load: String::new(),
        timer_overruns: None,
        stale_cycles: None,
        problems: Vec::new(),
        options: opts.clone(),
    };
    let phases: u64 = if opts.couplings == Couplings::Both {
        4
    } else {
        2
    };
    let (_load, load_note) = start_load(opts.load, opts.duration_s * phases + 60);
    r.load = load_note;
    let mut acc = Acc {
        figures: Vec::new(),
        problems: Default::default(),
    };
    let sys = match system(&opts) {
        Ok(s) => Some(s),
        Err(e) => {
            acc.problem(format!("cannot start fofpidd and plant-sim: {e}"));
            None
        }
    };
    let _attached = match (&opts.attach, &sys) {
        (Some(cmd), Some(sys)) => match Attached::start(cmd, &sys.namespace) {
            Ok(a) => {
                tracing::info!("attached `{cmd}` to namespace {}", sys.namespace);
                // Its start-up (discovery, connections) is not the steady cost measured.
                // Checking `stop` every 50 ms: Ctrl-C ends the wait too.
                let until = Instant::now() + Duration::from_secs(opts.attach_settle_s);
                while Instant::now() < until && !stop.load(Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(50));
                }
                Some(a)
            }
            Err(e) => {
                acc.problem(format!("--attach `{cmd}`: cannot start: {e}"));
                None
            }
        },
        _ => None,
    };
    let slice_s = opts.slice_s.clamp(1, opts.duration_s);
    let slices = opts.duration_s.div_ceil(slice_s);
    let (free, lockstep) = (
        opts.couplings != Couplings::Lockstep,
        opts.couplings != Couplings::Free,
    );
    let wake_title = match opts.trigger {
        Trigger::Timer => "timer wake-up latency",
        Trigger::State => "state-trigger detection latency",
    };
    let mut overruns = 0;
    let mut stale = 0;
    for i in 0..slices {
        let secs = slice_s.min(opts.duration_s - i * slice_s);
        let cycles = secs * 1000;
        tracing::info!(
            "slice {}/{slices}: {phases} phases of {secs} s ({:.0} s left)",
            i + 1,
            ((opts.duration_s - i * slice_s) * phases) as f64
        );
        if free && !stop.load(Ordering::Relaxed) {
            match os_floor::measure(&opts, cycles, stop) {
                Ok((h, source)) => {
                    acc.add(OS_FLOOR, "OS wake-up floor", None, &h);
                    r.os_floor_source.get_or_insert(source);
                }
                Err(e) => acc.problem(format!("OS wake-up floor: {e}")),
            }
            if let Some(sys) = &sys {
                match free_run(sys, cycles, stop) {
                    Ok(run) => {
                        let [wake, compute, age, _] = &run.histograms;
                        acc.add(WAKE, wake_title, Some(OS_FLOOR), wake.histogram());
                        acc.add(
                            FREE_COMPUTE,
                            "compute (free coupling, fofpd-fopid)",
                            None,
                            compute.histogram(),
                        );
                        acc.add(
                            FREE_STATE_AGE,
                            "state age at read (free coupling)",
                            None,
                            age.histogram(),
                        );
                        overruns += run.timing.overruns;
                        stale += run.timing.stale_cycles;
                        r.timer_overruns = Some(overruns);
                        r.stale_cycles = Some(stale);
                        if !run.timing.valid {
                            acc.problem(format!(
                                "free-coupled run invalid: {}",
                                run.problems.join("; ")
                            ));
                        }
                    }
                    Err(e) => acc.problem(format!("free coupling: {e}")),
                }
            }
        }
        if lockstep && !stop.load(Ordering::Relaxed) {
            match ipc_floor::measure(&opts, cycles, stop) {
                Ok((h, lost)) => {
                    acc.add(IPC_FLOOR, "raw iceoryx2 round trip floor", None, &h);
                    if lost > 0 {
                        acc.problem(format!(
                            "iceoryx2 floor: {lost} of {cycles} states in a slice got no answer within 100 ms"
                        ));
                    }
                }
                Err(e) => acc.problem(format!("iceoryx2 floor: {e}")),
            }
            if let Some(sys) = &sys {
                match lockstep_run(sys, cycles, stop) {
                    Ok(run) => {
                        let [_, compute, _, round_trip] = &run.histograms;
                        acc.add(
                            LOCKSTEP_ROUND_TRIP,
                            "lockstep round trip",
                            Some(IPC_FLOOR),
                            round_trip.histogram(),
                        );
                        acc.add(
                            LOCKSTEP_COMPUTE,
                            "compute (lockstep, fofpd-fopid)",
                            None,
                            compute.histogram(),
                        );
                        if !run.timing.valid {
                            acc.problem(format!(
                                "lockstep run invalid: {}",
                                run.problems.join("; ")
                            ));
                        }
                    }
                    Err(e) => acc.problem(format!("lockstep: {e}")),
                }
            }
        }
    }
    // Figures in a fixed order: each floor before what it bounds.
    let order = [
        OS_FLOOR,
        WAKE,
        FREE_COMPUTE,
        FREE_STATE_AGE,
        IPC_FLOOR,
        LOCKSTEP_ROUND_TRIP,
        LOCKSTEP_COMPUTE,
    ];
    acc.figures
        .sort_by_key(|f| order.iter().position(|k| *k == f.key));
    r.figures = acc.figures;
    r.problems = acc
        .problems
        .into_iter()
        .map(|(p, n)| {
            if n > 1 {
                format!("{p} ({n} slices)")
            } else {
                p
            }
        })
        .collect();
    if stop.load(Ordering::Relaxed) {
        r.problems
            .push("interrupted: the figures cover the slices measured before Ctrl-C".into());
    }
    r
}
