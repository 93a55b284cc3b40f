//! `fofpidctl exporter`: Prometheus text exposition (format 0.0.4) of a [`Monitor`], served at
//! `/metrics` by a process of its own, so the daemon gains no HTTP server and no work.

use std::fmt::Write as _;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use shm_schema::{DaemonState, PlantState};

use crate::monitor::Monitor;
use crate::{OpsError, Result};

/// Histogram bucket bounds, seconds: 1 µs to 10 ms, 1-2-5 steps.
pub const BUCKETS_S: [f64; 13] = [
    1e-6, 2e-6, 5e-6, 1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2,
];

fn counter(out: &mut String, name: &str, help: &str, v: u64) {
    let _ = writeln!(
        out,
        "# HELP {name} {help}\n# TYPE {name} counter\n{name} {v}"
    );
}

fn gauge(out: &mut String, name: &str, help: &str, v: f64) {
    let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} gauge\n{name} {v}");
}

/// Appends `h` to `out` as a Prometheus histogram `name` in seconds (cumulative buckets,
/// `_sum` from `sum_ns`, `_count`).
pub fn histogram(
    out: &mut String,
    name: &str,
    help: &str,
    h: &timing::TimingHistogram,
    sum_ns: f64,
) {
    let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} histogram");
    let h = h.histogram();
    for le in BUCKETS_S {
        let le_ns = (le * 1e9) as u64;
        // Values recorded at or below the bound (HDR buckets are narrower than these).
        let n = if h.is_empty() {
            0
        } else {
            h.count_between(0, le_ns)
        };
        let _ = writeln!(out, "{name}_bucket{{le=\"{le:e}\"}} {n}");
    }
    let _ = writeln!(out, "{name}_bucket{{le=\"+Inf\"}} {}", h.len());
    let _ = writeln!(out, "{name}_sum {}", sum_ns * 1e-9);
    let _ = writeln!(out, "{name}_count {}", h.len());
}

/// The metrics text of `m`.
pub fn render(m: &Monitor) -> String {
    let mut o = String::new();
    let d = m.daemon;
    gauge(
        &mut o,
        "fofpid_daemon_up",
        "1 when fofpidd answered the last status request",
        d.map_or(0.0, |_| 1.0),
    );
    gauge(
        &mut o,
        "fofpid_plant_up",
        "1 when plant-sim answered the last status request",
        m.plant.map_or(0.0, |_| 1.0),
    );
    counter(
        &mut o,
        "fofpid_cycles_total",
        "Cycles fofpidd has run since it started (never falls while it runs)",
        d.map_or(0, |d| d.cycles),
    );
    counter(
        &mut o,
        "fofpid_overruns_total",
        "Ticks fofpidd skipped because a cycle was late, since fofpidd started (never falls while it runs)",
        d.map_or(0, |d| d.overruns_total),
    );
    gauge(
        &mut o,
        "fofpid_run_overruns",
        "Ticks fofpidd skipped because a cycle was late, in the current (or last) run",
        d.map_or(0.0, |d| d.overruns as f64),
    );
    counter(
        &mut o,
        "fofpid_stale_cycles_total",
        "Cycles that re-used an already answered state, seen by this exporter",
        m.stale_total,
    );
    counter(
        &mut o,
        "fofpid_faults_total",
        "Runs that ended with fofpidd in fault, seen by this exporter",
        m.faults_total,
    );
    counter(
        &mut o,
        "fofpid_runs_total",
        "Runs seen by this exporter (distinct run ids in the telemetry)",
        m.runs_total,
    );
    counter(
        &mut o,
        "fofpid_telemetry_samples_total",
        "Telemetry samples received by this exporter",
        m.samples_total,
    );
    counter(
        &mut o,
        "fofpid_telemetry_gaps_total",
        "Places where the telemetry sequence jumped (samples lost to this exporter)",
        m.gaps_total,
    );
    let state = m.daemon_state();
    let _ = writeln!(
        o,
        "# HELP fofpid_daemon_state 1 for fofpidd's current state\n# TYPE fofpid_daemon_state gauge"
    );
    for s in DaemonState::ALL {
        let _ = writeln!(
            o,
            "fofpid_daemon_state{{state=\"{}\"}} {}",
            s.as_str(),
            u8::from(state == Some(*s))
        );
    }
    gauge(
        &mut o,
        "fofpid_daemon_state_age_seconds",
        "Seconds since fofpidd entered its current state",
        m.state_age_s().unwrap_or(0.0),
    );
    let plant = m.plant.and_then(|p| p.state().ok());
    let _ = writeln!(
        o,
        "# HELP fofpid_plant_state 1 for plant-sim's current state\n# TYPE fofpid_plant_state gauge"
    );
    for s in PlantState::ALL {
        let _ = writeln!(
            o,
            "fofpid_plant_state{{state=\"{}\"}} {}",
            s.as_str(),
            u8::from(plant == Some(*s))
        );
    }
    for (i, (name, help)) in [
        (
            "fofpid_wake_latency_seconds",
            "Cycle wake-up latency (timer: actual minus scheduled; state trigger: detection minus publish)",
        ),
        ("fofpid_compute_seconds", "Time to compute the torque"),
        (
            "fofpid_round_trip_seconds",
            "Lockstep round trip, state publish to torque received, as the plant measured it",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let fig = [0, 1, 3][i];
        histogram(&mut o, name, help, &m.since_start[fig], m.sums_ns[fig]);
    }
    o
}

/// Serves `/metrics` at `listen` until `stop`; the monitor refreshes the peers' status every
/// `refresh` and drains the live telemetry every [`crate::monitor::WATCH_POLL`]. Prints the
/// address it listens on.
pub fn serve(
    namespace: &str,
    listen: SocketAddr,
    refresh: Duration,
    stop: &AtomicBool,
) -> Result<()> {
    let server = tiny_http::Server::http(listen).map_err(|e| {
        OpsError::invalid(format!("--listen {listen}"), format!("cannot listen: {e}"))
    })?;
    let addr = server
        .server_addr()
        .to_ip()
        .map_or_else(|| listen.to_string(), |a| a.to_string());
    println!("serving Prometheus metrics at http://{addr}/metrics");
    let mut m = Monitor::open(namespace)?;
    m.refresh();
    let text = Arc::new(Mutex::new(render(&m)));
    std::thread::scope(|s| {
        let t = text.clone();
        let server = &server;
        s.spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                let Ok(Some(req)) = server.recv_timeout(Duration::from_millis(100)) else {
                    continue;
                };
                let response = match req.url() {
                    "/metrics" => {
                        let body = t.lock().map(|b| b.clone()).unwrap_or_default();
                        tiny_http::Response::from_string(body).with_header(
                            tiny_http::Header::from_bytes(
                                &b"Content-Type"[..],
                                &b"text/plain; version=0.0.4; charset=utf-8"[..],
                            )
                            .expect("a valid header"),
                        )
                    }
                    "/" => tiny_http::Response::from_string(
                        "fofpidctl exporter: metrics at /metrics\n",
                    ),
                    _ => tiny_http::Response::from_string("not found: try /metrics\n")
                        .with_status_code(404),
                };
                let _ = req.respond(response);
            }
        });
        let mut last = Instant::now();
        let mut rendered = Instant::now();
        let mut fresh = false;
        while !stop.load(Ordering::Relaxed) {
            fresh |= m.poll() > 0;
            if last.elapsed() >= refresh {
                m.refresh();
                last = Instant::now();
                fresh = true;
            }
            // The text at most ten times a second: a scrape interval is seconds.
            if fresh && rendered.elapsed() >= Duration::from_millis(100) {
                if let Ok(mut b) = text.lock() {
                    *b = render(&m);
                }
                rendered = Instant::now();
                fresh = false;
            }
            std::thread::sleep(crate::monitor::WATCH_POLL);
        }
    });
    Ok(())
}
