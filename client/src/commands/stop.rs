//! `fofpidctl stop`.

use anyhow::Result;
use clap::Args as ClapArgs;
use ops::connection::Connection;

use super::args::NamespaceArgs;

/// Stop the run in progress (if any): the daemon returns to idle (clearing a fault), the
/// plant to done. Both keep serving.
#[derive(ClapArgs, Debug)]
pub struct Args {
    #[command(flatten)]
    target: NamespaceArgs,
}

pub fn exec(args: Args) -> Result<()> {
    let conn = Connection::open(&args.target.namespace)?;
    let (d, p) = conn.stop_both();
    let d = d?;
    println!("fofpidd: {}", d.state().map_or("unknown", |s| s.as_str()));
    match p {
        Ok(p) => println!("plant-sim: {}", p.state().map_or("unknown", |s| s.as_str())),
        Err(e) => tracing::warn!("{e}"),
    }
    Ok(())
}
