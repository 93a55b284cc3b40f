//! `fofpidctl demo`.

use anyhow::{bail, Result};
use arm::ScenarioId;
use clap::Args as ClapArgs;
use control::{ControllerId, GainSet};
use shm_schema::Pace;

use super::args::{stop_flag, TargetArgs, GAINS_HELP};

/// A first look: starts plant-sim and fofpidd as child processes in a namespace of their
/// own, runs one scenario (default: `tracking` with fofpd-fopid and the `tuned` gains) at
/// 1 kHz real time in lockstep, prints the result and the timing table, and stops both.
#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Controller.
    #[arg(long, value_enum, default_value_t = ControllerId::FofpdFopid)]
    controller: ControllerId,
    /// Scenario.
    #[arg(long, value_enum, default_value_t = ScenarioId::Tracking)]
    scenario: ScenarioId,
    #[arg(long, default_value = "tuned", help = GAINS_HELP)]
    gains: String,
    /// `realtime` (10 s of wall time) or `asap`.
    #[arg(long, value_enum, default_value_t = Pace::Realtime)]
    pace: Pace,
}

pub fn exec(args: Args) -> Result<()> {
    let gains = GainSet::resolve(&args.gains, args.controller)?;
    let stop = stop_flag()?;
    let out = ops::suite::demo(&gains, args.scenario, args.pace, &stop)?;
    let target = TargetArgs {
        controller: args.controller,
        scenario: args.scenario,
        gains: args.gains,
        duration: None,
    };
    super::run::print_run(&out, &target, &gains);
    if !out.outcome.counts() {
        bail!(
            "the run is {}: {}",
            out.outcome.as_str().to_uppercase(),
            out.problems.join("; ")
        );
    }
    Ok(())
}
