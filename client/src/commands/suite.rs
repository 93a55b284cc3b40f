//! `fofpidctl suite`: all 8 × 5 over IPC.

use anyhow::Result;
use clap::Args as ClapArgs;
use ops::connection::Connection;

use super::args::{stop_flag, ControlArgs, IpcArgs, GAINS_HELP};

/// All 8 controllers × 5 scenarios over IPC against a running system, with a progress bar,
/// ending in a Markdown table of ITSE.
#[derive(ClapArgs, Debug)]
pub struct Args {
    #[arg(long, default_value = "tuned", help = GAINS_HELP)]
    gains: String,
    #[command(flatten)]
    ipc: IpcArgs,
    #[command(flatten)]
    control: ControlArgs,
}

pub fn exec(args: Args) -> Result<()> {
    let settings = args.ipc.settings(&args.control)?;
    let stop = stop_flag()?;
    let conn = Connection::open(&args.ipc.target.namespace)?;
    println!(
        "{}",
        ops::suite::suite(&conn, &args.gains, settings, &stop)?
    );
    Ok(())
}
