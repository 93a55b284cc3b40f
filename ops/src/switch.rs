//! Switching the controller, or its gains, during a run: the `switch` and `set` requests, and
//! waiting for the cycle to carry them out (the daemon's [`SwitchRecord`] says when and how).

use std::time::{Duration, Instant};

use control::switching::Transfer;
use control::{ControlOptions, ControllerId, Gains};
use shm_schema::*;

use crate::connection::{load_request, Connection};
use crate::{OpsError, Result};

/// A switch to ask for: the controller of `gains` takes over at run time `at_s` (`None`: the
/// next state) by `transfer`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwitchOrder {
    pub gains: Gains,
    pub options: ControlOptions,
    pub at_s: Option<f64>,
    pub transfer: Transfer,
}

/// `t`'s wire fields: kind and ramp periods (the client's side; fofpidd's is
/// `fofpidd::load`).
pub fn transfer_fields(t: Transfer) -> (u32, u32) {
    match t {
        Transfer::Bumpless => (TransferKind::Bumpless.to_wire(), 0),
        Transfer::Plain => (TransferKind::Plain.to_wire(), 0),
        Transfer::Ramp(n) => (TransferKind::Ramp.to_wire(), n),
    }
}

/// The transfer of wire fields `kind` and `ramp_periods` (`None`: not a kind there is).
pub fn transfer_of(kind: u32, ramp_periods: u32) -> Option<Transfer> {
    Some(match TransferKind::from_wire(kind)? {
        TransferKind::Bumpless => Transfer::Bumpless,
        TransferKind::Plain => Transfer::Plain,
        TransferKind::Ramp => Transfer::Ramp(ramp_periods),
    })
}

/// The `switch` request of `order`.
pub fn switch_request(order: &SwitchOrder) -> DaemonRequest {
    let (transfer, ramp_periods) = transfer_fields(order.transfer);
    DaemonRequest {
        kind: DaemonCommand::Switch.to_wire(),
        at_t: order.at_s.unwrap_or(f64::NAN),
        transfer,
        ramp_periods,
        ..load_request(&order.gains, order.options)
    }
}

/// The `set` request: joint `j`'s parameter `i` (in the controller's Table III order) to
/// `v` for every `(j, i, v)` in `changes`; everything else as it runs. Applied bumpless.
pub fn set_request(changes: &[(usize, usize, f64)], at_s: Option<f64>) -> DaemonRequest {
    let mut gains = [[f64::NAN; MAX_PARAMS]; 3];
    for &(j, i, v) in changes {
        gains[j][i] = v;
    }
    DaemonRequest {
        kind: DaemonCommand::Set.to_wire(),
        gains,
        filters: [f64::NAN; 3],
        friction: [[f64::NAN; 2]; 3],
        at_t: at_s.unwrap_or(f64::NAN),
        ..DaemonRequest::command(DaemonCommand::Set)
    }
}

/// Waits (up to `timeout`) until fofpidd has carried out the switch staged after it reported
/// `count_before` switches in this run; its record.
pub fn wait_switched(
    conn: &Connection,
    count_before: u32,
    timeout: Duration,
) -> Result<SwitchRecord> {
    let until = Instant::now() + timeout;
    loop {
        let r = conn.daemon_status()?;
        if r.switch.count > count_before {
            return Ok(r.switch);
        }
        if r.state() != Ok(DaemonState::Running) {
            return Err(OpsError::invalid(
                "switch",
                format!(
                    "fofpidd left the run before the switch was due ({}: {})",
                    r.state().map_or("?", |s| s.as_str()),
                    r.message()
                ),
            ));
        }
        if Instant::now() > until {
            return Err(OpsError::invalid(
                "switch",
                format!(
                    "not carried out within {} s (staged for later? `fofpidctl status` shows it)",
                    timeout.as_secs_f64()
                ),
            ));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// One line for a switch record: what, how, when, how long it took.
pub fn describe(r: &SwitchRecord) -> String {
    if r.count == 0 {
        return if r.pending != 0 {
            "a switch is staged, not yet due".into()
        } else {
            "no switch in this run".into()
        };
    }
    let name = |c| ControllerId::from_code(c).map_or("?", |c: ControllerId| c.as_str());
    let what = if r.gains_only != 0 {
        format!("new gains for {}", name(r.to))
    } else {
        format!("{} → {}", name(r.from), name(r.to))
    };
    let how = match TransferKind::from_wire(r.transfer) {
        Some(TransferKind::Ramp) => format!("ramp over {} periods", r.ramp_periods),
        Some(t) => t.as_str().to_string(),
        None => "?".into(),
    };
    let unmatched: Vec<String> = (0..3)
        .filter(|j| r.unmatched & (1 << j) != 0)
        .map(|j| (j + 1).to_string())
        .collect();
    format!(
        "{what} ({how}) at sample {}, t = {:.3} s, {:.2} periods after the command, compute {:.1} µs{}{}",
        r.seq,
        r.t,
        r.applied_ns.saturating_sub(r.requested_ns) as f64 / arm::PERIOD_NS as f64,
        r.compute_ns as f64 / 1e3,
        if unmatched.is_empty() {
            String::new()
        } else {
            format!(
                "; joint(s) {} not matched (no integral gain)",
                unmatched.join(", ")
            )
        },
        if r.count > 1 {
            format!(" (switch {} of the run)", r.count)
        } else {
            String::new()
        }
    )
}
