//! `fofpidctl bench-switch`: what a switch costs the cycle. Against a system of its own, one
//! free real-time run of fofpd-fopid on `tracking` during which it switches N times, bumpless,
//! between fofpd-fopid and ob-fofpid (tuned sets), one switch every `spacing`; for each, the
//! command-to-swap latency in periods and the switch period's compute time, beside the compute
//! time of every period of the run (the daemon's own histogram).

use std::time::{Duration, Instant};

use control::switching::Transfer;
use control::{ControlOptions, ControllerId, GainSet};
use shm_schema::{figure, DaemonState, Pace, SyncMode};

use crate::collect::Percentiles;
use crate::connection::Connection;
use crate::ipc::{self, RunSettings};
use crate::launch::{System, SystemOptions};
use crate::switch::{switch_request, wait_switched, SwitchOrder};
use crate::{OpsError, Result};

/// What was measured.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SwitchBench {
    pub switches: usize,
    /// Command (its arrival at fofpidd) to swap, periods, per switch.
    pub latency_periods: Vec<f64>,
    /// The same from the moment fofpidctl sent it (with fofpidd's command polling, ≤ 1 ms).
    pub sent_latency_periods: Vec<f64>,
    /// The switch period's compute time, µs, per switch.
    pub switch_compute_us: Vec<f64>,
    /// Every period's compute time over the run (the daemon's histogram).
    pub compute: Percentiles,
    pub overruns: u64,
    pub missing_samples: u64,
    pub outcome: &'static str,
}

/// Percentile `p` (0-100) of `v`, nearest rank.
pub fn percentile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let i = ((p / 100.0) * s.len() as f64).ceil() as usize;
    s[i.clamp(1, s.len()) - 1]
}

impl SwitchBench {
    pub fn markdown(&self) -> String {
        let row = |name: &str, v: &[f64], unit: &str| {
            format!(
                "| {name} | {:.2} | {:.2} | {:.2} | {unit} |\n",
                percentile(v, 50.0),
                percentile(v, 99.0),
                v.iter().copied().fold(f64::NAN, f64::max)
            )
        };
        let mut s = format!(
            "{} bumpless switches fofpd-fopid ↔ ob-fofpid during one free real-time run ({}; {} overruns, {} samples missing):\n\n| figure | p50 | p99 | max | unit |\n|---|---|---|---|---|\n",
            self.switches, self.outcome, self.overruns, self.missing_samples
        );
        s += &row("command received → swap", &self.latency_periods, "periods");
        s += &row("command sent → swap", &self.sent_latency_periods, "periods");
        s += &row("compute, switch period", &self.switch_compute_us, "µs");
        s += &format!(
            "| compute, every period ({} periods) | {:.2} | {:.2} | {:.2} | µs |\n",
            self.compute.count, self.compute.p50_us, self.compute.p99_us, self.compute.max_us
        );
        s
    }
}

/// Runs the benchmark: `switches` switches, one every `spacing`.
pub fn run(
    switches: usize,
    spacing: Duration,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<SwitchBench> {
    let sys = System::start(SystemOptions::default())?;
    let namespace = sys.namespace.clone();
    let gains = |id| GainSet::resolve("tuned", id).map(|g| g.gains);
    let (a, b) = (
        gains(ControllerId::FofpdFopid)?,
        gains(ControllerId::ObFofpid)?,
    );
    let mut scenario = arm::ScenarioId::Tracking.scenario();
    // The switches, a second before and after.
    scenario.ticks = (spacing.as_millis() as u64 * switches as u64 + 2_000).min(3_600_000);
    let settings = RunSettings::new(SyncMode::Free, Pace::Realtime, ControlOptions::default());
    std::thread::scope(|s| {
        let switcher = s.spawn(|| -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
            let conn = Connection::open(&namespace)?;
            let until = Instant::now() + Duration::from_secs(10);
            while conn.daemon_status()?.state() != Ok(DaemonState::Running) {
                if Instant::now() > until {
                    return Err(OpsError::invalid(
                        "bench-switch",
                        "the run did not start within 10 s",
                    ));
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            std::thread::sleep(Duration::from_millis(1000));
            let (mut lat, mut sent, mut comp) = (Vec::new(), Vec::new(), Vec::new());
            for i in 0..switches {
                let order = SwitchOrder {
                    gains: if i % 2 == 0 { b } else { a },
                    options: ControlOptions::default(),
                    at_s: None,
                    transfer: Transfer::Bumpless,
                };
                let before = conn.daemon_status()?.switch.count;
                let sent_ns = timing::monotonic_ns();
                conn.daemon_ok(switch_request(&order), "the switch")?;
                let r = wait_switched(&conn, before, Duration::from_secs(5))?;
                sent.push(r.applied_ns.saturating_sub(sent_ns) as f64 / arm::PERIOD_NS as f64);
                lat.push(
                    r.applied_ns.saturating_sub(r.requested_ns) as f64 / arm::PERIOD_NS as f64,
                );
                comp.push(r.compute_ns as f64 / 1e3);
                std::thread::sleep(spacing);
            }
            Ok((lat, sent, comp))
        });
        let run = ipc::run(sys.connection(), &a, &scenario, settings, false, stop)?;
        let (lat, sent, comp) = switcher
            .join()
            .map_err(|_| OpsError::invalid("bench-switch", "the switching thread panicked"))??;
        let d = sys.connection().daemon_status()?;
        Ok(SwitchBench {
            switches: lat.len(),
            latency_periods: lat,
            sent_latency_periods: sent,
            switch_compute_us: comp,
            compute: d.timing[figure::COMPUTE].into(),
            overruns: run.timing.overruns,
            missing_samples: run.timing.missing_samples,
            outcome: run.outcome.as_str(),
        })
    })
}
