//! Arguments shared by several subcommands.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use anyhow::{Context, Result};
use arm::ScenarioId;
use clap::{Args, ValueEnum};
use control::operators::MAX_GL_MEMORY;
use control::{ControlOptions, ControllerId, FractionalMethod, GainSet};
use shm_schema::{Pace, SyncMode, DEFAULT_NAMESPACE};

/// Help text of every `--gains` flag.
pub const GAINS_HELP: &str = "Gain set: `tuned` (MVPA on the paper's objective, all eight), `robust` (MVPA on all five scenarios, the four FO structures), `hardware` (MVPA on deploy/plants/realistic.toml's sensors and drives, with derivative filters and its friction compensated, all eight), `paper` (Table III as printed), or a TOML gain file (`./NAME` for a file named like a built-in set)";

/// Which controller, scenario and gain set a command runs.
#[derive(Args, Clone, Debug)]
pub struct TargetArgs {
    /// Controller.
    #[arg(long, value_enum)]
    pub controller: ControllerId,
    /// Scenario (the paper's Tables IV–VIII).
    #[arg(long, value_enum, default_value_t = ScenarioId::Tracking)]
    pub scenario: ScenarioId,
    #[arg(long, default_value = "tuned", help = GAINS_HELP)]
    pub gains: String,
    /// End the scenario after this many seconds of run time (0.01-3600; default: the
    /// scenario's whole length, 10 s); the metrics are over the part that ran. Offline and
    /// over IPC, the same duration gives the same run.
    #[arg(long, value_name = "S", value_parser = duration_s)]
    pub duration: Option<f64>,
}

fn duration_s(s: &str) -> Result<f64, String> {
    number_in(s, 0.01, 3600.0)
}

/// `ticks` periods in seconds (ticks × period in ns / 1e9: one rounding, so that 7.77 s reads
/// 7.77).
fn seconds(ticks: u64) -> f64 {
    (ticks * arm::PERIOD_NS) as f64 / 1e9
}

impl TargetArgs {
    pub fn gain_set(&self) -> Result<GainSet> {
        Ok(GainSet::resolve(&self.gains, self.controller)?)
    }

    /// The scenario to run: `--scenario`, ended after `--duration` if given (at least one
    /// period).
    pub fn run_scenario(&self) -> arm::Scenario {
        let mut scen = self.scenario.scenario();
        if let Some(d) = self.duration {
            scen.ticks = ((d / arm::TS).round() as u64).max(1);
        }
        scen
    }

    /// The run time of [`Self::run_scenario`], s.
    pub fn run_seconds(&self) -> f64 {
        seconds(self.run_scenario().ticks)
    }

    /// How the scenario is named in a title: `tracking`, or `tracking (first 4 s)`.
    pub fn scenario_title(&self) -> String {
        match self.duration {
            Some(_) => format!("{} (first {} s)", self.scenario, self.run_seconds()),
            None => self.scenario.to_string(),
        }
    }
}

/// Realisation of the fractional operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Oustaloup, N = 5 over [1e-3, 1e3] rad/s, Tustin per factor (SPEC §6, the default).
    Oustaloup,
    /// Grünwald–Letnikov, eq. (19), with --gl-memory samples (not the paper's setting).
    Gl,
}

/// How the controller is realised beyond SPEC's defaults.
#[derive(Args, Clone, Debug)]
pub struct ControlArgs {
    /// Realisation of the fractional operators.
    #[arg(long, value_enum, default_value_t = MethodArg::Oustaloup)]
    pub method: MethodArg,
    /// Memory of the Grünwald–Letnikov operator, samples (1-10000; short-memory principle).
    #[arg(long, default_value_t = 1000, value_name = "N",
          value_parser = clap::value_parser!(u64).range(1..=MAX_GL_MEMORY as u64))]
    pub gl_memory: u64,
    /// Add the reference acceleration ddθr to the controller output (not the paper's setting;
    /// results with it are reported separately).
    #[arg(long)]
    pub feedforward: bool,
}

impl ControlArgs {
    pub fn options(&self) -> ControlOptions {
        ControlOptions {
            method: match self.method {
                MethodArg::Oustaloup => FractionalMethod::Oustaloup,
                MethodArg::Gl => FractionalMethod::GrunwaldLetnikov {
                    memory: self.gl_memory as usize,
                },
            },
            feedforward: self.feedforward,
        }
    }
}

/// Where the running fofpidd and plant-sim are.
#[derive(Args, Clone, Debug)]
pub struct NamespaceArgs {
    /// Namespace of the fofpidd and plant-sim to talk to (their --namespace).
    #[arg(long, default_value = DEFAULT_NAMESPACE)]
    pub namespace: String,
}

/// How a run over IPC is coupled and paced.
#[derive(Args, Clone, Debug)]
pub struct IpcArgs {
    #[command(flatten)]
    pub target: NamespaceArgs,
    /// Coupling of plant and daemon.
    #[arg(long, value_enum, default_value_t = SyncMode::Lockstep)]
    pub sync: SyncMode,
    /// Lockstep pacing (free coupling is always real time).
    #[arg(long, value_enum, default_value_t = Pace::Realtime)]
    pub pace: Pace,
}

impl IpcArgs {
    pub fn settings(&self, control: &ControlArgs) -> Result<ops::ipc::RunSettings> {
        if self.sync == SyncMode::Free && self.pace == Pace::Asap {
            anyhow::bail!(
                "--pace asap needs --sync lockstep: a free-running plant keeps its own 1 kHz clock"
            );
        }
        Ok(ops::ipc::RunSettings {
            sync: self.sync,
            pace: self.pace,
            control: control.options(),
            plant_path: [0; shm_schema::PLANT_PATH_LEN],
            switch: None,
        })
    }
}

/// A flag set by Ctrl-C (SIGINT) or SIGTERM.
pub fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, std::sync::atomic::Ordering::Relaxed))
        .context("installing the Ctrl-C handler")?;
    Ok(stop)
}

/// A number within `lo..=hi`, for a flag's value parser (the error says the range).
pub fn number_in(s: &str, lo: f64, hi: f64) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if !(lo..=hi).contains(&v) {
        return Err(format!("{v} is outside {lo} to {hi}"));
    }
    Ok(v)
}

/// Parses a comma-separated list of numbers, naming the flag in errors.
pub fn parse_list(flag: &str, s: &str) -> Result<Vec<f64>> {
    s.split(',')
        .map(|x| {
            x.trim().parse::<f64>().map_err(|_| {
                anyhow::anyhow!("{flag}: `{x}` is not a number (expected e.g. 0.1,0.2,0.3)")
            })
        })
        .collect()
}

/// How a controller switched in during a run takes over (`control::switching`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TransferArg {
    /// Its operators settled and its integral set so that its first output is the outgoing
    /// controller's (the default).
    Bumpless,
    /// At rest, as a run starts it (a torque step; for comparison).
    Plain,
    /// Settled, then blended in from the outgoing output over --ramp-periods.
    Ramp,
}

/// The take-over of a switch: how, and a ramp's length.
#[derive(Args, Clone, Debug)]
pub struct TransferArgs {
    /// How the incoming controller takes over.
    #[arg(long, value_enum, default_value_t = TransferArg::Bumpless)]
    pub transfer: TransferArg,
    /// With --transfer ramp: over how many 1 ms periods (1-10000).
    #[arg(long, default_value_t = 100, value_name = "N",
          value_parser = clap::value_parser!(u32).range(1..=control::switching::MAX_RAMP_PERIODS as i64))]
    pub ramp_periods: u32,
}

impl TransferArgs {
    pub fn transfer(&self) -> control::switching::Transfer {
        use control::switching::Transfer;
        match self.transfer {
            TransferArg::Bumpless => Transfer::Bumpless,
            TransferArg::Plain => Transfer::Plain,
            TransferArg::Ramp => Transfer::Ramp(self.ramp_periods),
        }
    }
}

/// A switch of controller during a run (`run` and `simulate`: the same switch, to the bit).
#[derive(Args, Clone, Debug)]
pub struct SwitchArgs {
    /// Switch to --switch-to at this run time, seconds (0.001-3600): the state of that
    /// period is the first the incoming controller answers.
    #[arg(long, value_name = "S", value_parser = switch_time, requires = "switch_to")]
    pub switch_at: Option<f64>,
    /// The controller to switch to at --switch-at (the same one: new gains only).
    #[arg(long, value_enum, requires = "switch_at")]
    pub switch_to: Option<ControllerId>,
    /// Gain set of the controller switched to.
    #[arg(long, default_value = "tuned", value_name = "SET|FILE", help = GAINS_HELP)]
    pub switch_gains: String,
    #[command(flatten)]
    pub transfer: TransferArgs,
}

fn switch_time(s: &str) -> Result<f64, String> {
    number_in(s, 1e-3, 3600.0)
}

impl SwitchArgs {
    /// The switch asked for, if any, with the run's control options.
    pub fn order(&self, options: ControlOptions) -> Result<Option<ops::switch::SwitchOrder>> {
        let (Some(at), Some(to)) = (self.switch_at, self.switch_to) else {
            return Ok(None);
        };
        let g = GainSet::resolve(&self.switch_gains, to)
            .with_context(|| format!("--switch-gains {}", self.switch_gains))?;
        Ok(Some(ops::switch::SwitchOrder {
            gains: g.gains,
            options,
            at_s: Some(at),
            transfer: self.transfer.transfer(),
        }))
    }

    /// The switch asked for as the offline loop takes it, refused (with where the run ends)
    /// if it falls at or after the end of `scen`, offline and over IPC alike.
    pub fn offline(
        &self,
        options: ControlOptions,
        scen: &arm::Scenario,
    ) -> Result<Vec<engine::Switch>> {
        let switches: Vec<engine::Switch> = self
            .order(options)?
            .map(|o| engine::Switch {
                tick: (o.at_s.unwrap_or(0.0) / arm::TS).round() as u64,
                gains: o.gains,
                transfer: o.transfer,
            })
            .into_iter()
            .collect();
        if let Some(s) = switches.iter().find(|s| s.tick >= scen.ticks) {
            anyhow::bail!(
                "--switch-at {} s: the run ends at {} s",
                seconds(s.tick),
                seconds(scen.ticks)
            );
        }
        Ok(switches)
    }
}
