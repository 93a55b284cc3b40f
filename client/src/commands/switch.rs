//! `fofpidctl switch` and `fofpidctl set`: change the controller, or its gains, of the run in
//! progress without a bump.

use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::Args as ClapArgs;
use control::{ControlOptions, ControllerId, GainSet};
use ops::connection::Connection;
use ops::switch::{self, SwitchOrder};
use shm_schema::{DaemonReply, DaemonRequest};

use super::args::{number_in, NamespaceArgs, TransferArgs, GAINS_HELP};
use super::run::switch_json;

/// Switch the running fofpidd to another controller (or the same with other gains) during
/// the run in progress. fofpidd builds and checks it off the cycle thread; the cycle swaps it
/// in at the state of --at (default: the next), bumpless by default: the incoming
/// controller's operators are settled and its integral set so its first output is the
/// outgoing one's. Waits for the swap and prints when it happened, how many periods after the
/// command, and the switch period's compute time. The options (method, feed-forward) stay as
/// loaded. Between runs, start the next run with the controller instead.
#[derive(ClapArgs, Debug)]
pub struct SwitchCmd {
    #[command(flatten)]
    target: NamespaceArgs,
    /// The controller to switch to.
    #[arg(long, value_enum)]
    controller: ControllerId,
    #[arg(long, default_value = "tuned", help = GAINS_HELP)]
    gains: String,
    #[command(flatten)]
    at: AtArgs,
    #[command(flatten)]
    transfer: TransferArgs,
    /// Print the switch record as JSON.
    #[arg(long)]
    json: bool,
}

/// When, and how long to wait for it.
#[derive(ClapArgs, Debug)]
struct AtArgs {
    /// Run time, seconds (0-3600), of the state the change takes effect at; default: the next.
    #[arg(long, value_name = "S", value_parser = at_time)]
    at: Option<f64>,
    /// How long to wait for the cycle to carry it out, seconds (0.1-3600).
    #[arg(long, default_value_t = 10.0, value_name = "S", value_parser = timeout_s)]
    timeout: f64,
}

fn at_time(s: &str) -> Result<f64, String> {
    number_in(s, 0.0, 3600.0)
}
fn timeout_s(s: &str) -> Result<f64, String> {
    number_in(s, 0.1, 3600.0)
}

/// Change gains of the running controller during the run in progress: `NAME=VALUE` for the
/// parameters of --joint (names as in the gain files, e.g. `Kp1=40 mu1=0.6`, and
/// `derivative_cutoff_rad_s=200`, 0 for no filter). Checked like a gain file (a bad value is
/// refused with the field and its range, and the run goes on untouched), applied at the state
/// of --at (default: the next) as a bumpless switch to the same controller with the new gains.
#[derive(ClapArgs, Debug)]
pub struct SetCmd {
    #[command(flatten)]
    target: NamespaceArgs,
    /// The joint whose parameters change: 1, 2, 3 or `all`.
    #[arg(long, value_parser = ["1", "2", "3", "all"])]
    joint: String,
    /// NAME=VALUE pairs.
    #[arg(required = true, value_name = "NAME=VALUE")]
    values: Vec<String>,
    #[command(flatten)]
    at: AtArgs,
    /// Print the switch record as JSON.
    #[arg(long)]
    json: bool,
}

/// Sends `req`, waits for the swap, prints it.
fn carry_out(conn: &Connection, req: DaemonRequest, at: &AtArgs, json: bool) -> Result<()> {
    let before = conn.daemon_status()?;
    ensure_running(&before)?;
    let sent_ns = timing::monotonic_ns();
    conn.daemon_ok(req, "the change")?;
    let r = switch::wait_switched(
        conn,
        before.switch.count,
        Duration::from_secs_f64(at.timeout),
    )?;
    // CLOCK_MONOTONIC is one clock for every process on the machine.
    let from_sent = r.applied_ns.saturating_sub(sent_ns) as f64 / arm::PERIOD_NS as f64;
    if json {
        let mut v = switch_json(&r);
        v["sent_latency_periods"] = serde_json::json!(from_sent);
        println!("{v}");
    } else {
        println!(
            "{}; {from_sent:.2} periods after this command was sent",
            switch::describe(&r)
        );
    }
    Ok(())
}

fn ensure_running(r: &DaemonReply) -> Result<()> {
    if r.state() != Ok(shm_schema::DaemonState::Running) {
        bail!(
            "fofpidd has no run in progress ({}): `switch` and `set` change a running controller; between runs, give `fofpidctl run` the controller and gains",
            r.state().map_or("?", |s| s.as_str())
        );
    }
    Ok(())
}

pub fn switch(args: SwitchCmd) -> Result<()> {
    let gains = GainSet::resolve(&args.gains, args.controller)?;
    let conn = Connection::open(&args.target.namespace)?;
    let order = SwitchOrder {
        gains: gains.gains,
        // The daemon keeps the loaded options; these only make a valid request.
        options: ControlOptions::default(),
        at_s: args.at.at,
        transfer: args.transfer.transfer(),
    };
    carry_out(&conn, switch::switch_request(&order), &args.at, args.json)
}

pub fn set(args: SetCmd) -> Result<()> {
    let conn = Connection::open(&args.target.namespace)?;
    let status = conn.daemon_status()?;
    ensure_running(&status)?;
    let id = ControllerId::from_code(status.controller)
        .context("fofpidd reports no controller loaded")?;
    let names = id.param_names();
    let joints: Vec<usize> = match args.joint.as_str() {
        "all" => vec![0, 1, 2],
        j => vec![j.parse::<usize>()? - 1],
    };
    let mut changes = Vec::new();
    let mut filters = [f64::NAN; 3];
    let mut friction = [[f64::NAN; 2]; 3];
    for pair in &args.values {
        let (name, value) = pair
            .split_once('=')
            .with_context(|| format!("`{pair}`: expected NAME=VALUE, e.g. Kp=40"))?;
        let v: f64 = value
            .trim()
            .parse()
            .with_context(|| format!("`{pair}`: `{value}` is not a number"))?;
        let name = name.trim();
        if name == "derivative_cutoff_rad_s" {
            for &j in &joints {
                filters[j] = v;
            }
            continue;
        }
        // 0 takes the term away, as in the wire form.
        let term = [
            control::gains::FRICTION_VISCOUS,
            control::gains::FRICTION_COULOMB,
        ]
        .iter()
        .position(|n| *n == name);
        if let Some(t) = term {
            for &j in &joints {
                friction[j][t] = v;
            }
            continue;
        }
        let Some(i) = names.iter().position(|n| *n == name) else {
            bail!(
                "`{name}` is not a parameter of {id}; its parameters: {}, derivative_cutoff_rad_s, friction_viscous_nm_s, friction_coulomb_nm (0: none)",
                names.join(", ")
            );
        };
        changes.extend(joints.iter().map(|&j| (j, i, v)));
    }
    let req = DaemonRequest {
        filters,
        friction,
        ..switch::set_request(&changes, args.at.at)
    };
    carry_out(&conn, req, &args.at, args.json)
}
