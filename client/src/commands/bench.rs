//! `fofpidctl bench-latency`.

use anyhow::Result;
use clap::Args as ClapArgs;

use super::args::stop_flag;

/// Latency benchmark: lockstep round trip over iceoryx2 and the daemon's timer-loop wake-up
/// latency, p50/p99/p99.9/max over N cycles each, beside cyclictest (rt-tests) measured in the
/// same invocation. Takes about 2·N/1000 s.
#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Cycles per figure (1000-10000000).
    #[arg(long, default_value_t = 60_000, value_parser = clap::value_parser!(u64).range(1000..=10_000_000))]
    cycles: u64,
    /// Skip cyclictest (when rt-tests is not installed).
    #[arg(long)]
    no_cyclictest: bool,
    /// cyclictest's SCHED_FIFO priority (1-99; fofpidd's default is 80).
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(i32).range(1..=99))]
    priority: i32,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn exec(args: Args) -> Result<()> {
    let stop = stop_flag()?;
    let r = fofpidctl::bench::run(args.cycles, !args.no_cyclictest, args.priority, &stop)?;
    if args.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        fofpidctl::bench::print(&r);
    }
    Ok(())
}
