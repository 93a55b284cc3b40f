//! Command-line arguments shared by several subcommands.

use anyhow::{bail, Result};
use clap::Args;
use fofpidd::operators::FractionalMethod;
use fofpidd::ControlOptions;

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
