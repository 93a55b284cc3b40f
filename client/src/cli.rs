//! Command-line arguments shared by several subcommands.

use anyhow::{bail, Result};
use clap::Args;
use fofpidd::operators::FractionalMethod;
use fofpidd::{ControlOptions, ControllerId, GainSet};
use plant_sim::ScenarioId;

/// Which controller, scenario and gain set a command runs.
#[derive(Args, Clone, Debug)]
pub struct TargetArgs {
    /// Controller id, e.g. fofpd-fopid.
    #[arg(long)]
    pub controller: String,
    /// Scenario id, e.g. tracking.
    #[arg(long, default_value = "tracking")]
    pub scenario: String,
    /// `paper` (Table III), `tuned`, `robust`, or a gain-set TOML file.
    #[arg(long, default_value = "paper")]
    pub gains: String,
}

impl TargetArgs {
    pub fn resolve(&self) -> Result<(ControllerId, ScenarioId, GainSet)> {
        resolve_target(&self.controller, &self.scenario, &self.gains)
    }
}

/// Parses the ids and loads the gain set, with errors that list what is valid.
pub fn resolve_target(
    controller: &str,
    scenario: &str,
    gains: &str,
) -> Result<(ControllerId, ScenarioId, GainSet)> {
    let id: ControllerId = controller.parse()?;
    let sid: ScenarioId = scenario.parse()?;
    Ok((id, sid, GainSet::resolve(gains, id)?))
}

/// How the controller is realised beyond SPEC's defaults.
#[derive(Args, Clone, Debug)]
pub struct ControlArgs {
    /// Realisation of the fractional operators: `oustaloup` (SPEC default, N = 5 over
    /// [1e-3, 1e3] rad/s) or `gl` (Grünwald–Letnikov, eq. 19, with --gl-memory samples).
    #[arg(long, default_value = "oustaloup", value_name = "oustaloup|gl")]
    pub method: String,
    /// Memory length of the Grünwald–Letnikov operator, in samples (short-memory principle).
    #[arg(long, default_value_t = 1000, value_name = "N")]
    pub gl_memory: usize,
    /// Add the reference acceleration ddθr to the controller output (not the paper's setting;
    /// results with it are reported separately).
    #[arg(long)]
    pub feedforward: bool,
}

impl ControlArgs {
    pub fn options(&self) -> Result<ControlOptions> {
        let method = match self.method.as_str() {
            "oustaloup" => FractionalMethod::Oustaloup,
            "gl" => {
                if self.gl_memory == 0 {
                    bail!("--gl-memory must be at least 1");
                }
                FractionalMethod::GrunwaldLetnikov {
                    memory: self.gl_memory,
                }
            }
            other => bail!("unknown --method `{other}`; valid: oustaloup, gl"),
        };
        Ok(ControlOptions {
            method,
            feedforward: self.feedforward,
        })
    }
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
