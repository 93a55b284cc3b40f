//! `fofpidctl completions`.

use anyhow::Result;
use clap::Args as ClapArgs;
use clap_complete::Shell;

/// Print a shell completion script (e.g. `fofpidctl completions bash >
/// /etc/bash_completion.d/fofpidctl`); it completes subcommands, flags and their values.
#[derive(ClapArgs, Debug)]
pub struct Args {
    /// The shell.
    #[arg(value_enum)]
    shell: Shell,
}

pub fn exec(args: Args) -> Result<()> {
    let mut cmd = crate::command();
    clap_complete::generate(args.shell, &mut cmd, "fofpidctl", &mut std::io::stdout());
    Ok(())
}
