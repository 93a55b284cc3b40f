//! What `top` and `exporter` watch: the daemon's and plant's status replies and the telemetry
//! the daemon already publishes, folded into counters, per-second and since-start timing
//! histograms, a wake-up sparkline and the latest joint errors. Nothing is added to the
//! cycle: a monitor is one more watcher of the live telemetry (which the daemon's supervisor
//! thread relays) and an occasional status request.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use shm_schema::{
    figure, DaemonReply, DaemonState, PlantReply, Telemetry, TELEMETRY_FAULT, TELEMETRY_STALE,
};
use timing::{Summary, TimingHistogram};

use crate::connection::Connection;
use crate::Result;

/// How often a watcher drains its buffer: the 512 samples of [`shm_schema::WATCH_BUFFER`]
/// last 51 such polls at 1 kHz, and one wake-up per 10 ms (not per millisecond) keeps the
/// watchers off the cores the cycle runs on.
pub const WATCH_POLL: std::time::Duration = std::time::Duration::from_millis(10);

/// Sparkline length (points).
pub const SPARK_POINTS: usize = 120;
/// How many samples each sparkline point covers (it shows their maximum).
pub const SPARK_STRIDE: u64 = 25;

/// Everything a monitor has seen, ready to show.
pub struct Monitor {
    conn: Connection,
    pub namespace: String,
    pub daemon: Option<DaemonReply>,
    pub daemon_error: Option<String>,
    pub plant: Option<PlantReply>,
    pub plant_error: Option<String>,
    /// Since this monitor started: wake-up latency, compute, state age, round trip (ns).
    pub since_start: [TimingHistogram; 4],
    /// Sum of each figure's values since start, ns (for Prometheus' `_sum`).
    pub sums_ns: [f64; 4],
    window: [TimingHistogram; 4],
    /// The last complete second.
    pub last_second: [Summary; 4],
    window_start: Instant,
    window_samples: u64,
    /// Telemetry samples a second, over the last complete second.
    pub cycles_per_s: f64,
    pub samples_total: u64,
    pub stale_total: u64,
    pub faults_total: u64,
    pub runs_total: u64,
    pub gaps_total: u64,
    last: Option<(u64, u64)>,
    /// Wake-up latency, µs: the largest of every [`SPARK_STRIDE`] samples.
    pub spark: VecDeque<u64>,
    spark_acc: (u64, u64),
    pub last_e: [f64; 3],
    pub last_run: Option<u64>,
    pub started: Instant,
}

impl Monitor {
    pub fn open(namespace: &str) -> Result<Monitor> {
        let conn = Connection::open(namespace)?;
        conn.watch()?;
        Ok(Monitor {
            conn,
            namespace: namespace.to_string(),
            daemon: None,
            daemon_error: None,
            plant: None,
            plant_error: None,
            since_start: std::array::from_fn(|_| TimingHistogram::new()),
            sums_ns: [0.0; 4],
            window: std::array::from_fn(|_| TimingHistogram::new()),
            last_second: [Summary::default(); 4],
            window_start: Instant::now(),
            window_samples: 0,
            cycles_per_s: 0.0,
            samples_total: 0,
            stale_total: 0,
            faults_total: 0,
            runs_total: 0,
            gaps_total: 0,
            last: None,
            spark: VecDeque::with_capacity(SPARK_POINTS),
            spark_acc: (0, 0),
            last_e: [0.0; 3],
            last_run: None,
            started: Instant::now(),
        })
    }

    /// Folds one telemetry sample in.
    pub fn sample(&mut self, t: &Telemetry) {
        self.samples_total += 1;
        self.window_samples += 1;
        match self.last {
            Some((run, seq)) if run == t.run_id => {
                if t.seq > seq + 1 {
                    self.gaps_total += 1;
                }
            }
            _ => {
                self.runs_total += 1;
                self.last_run = Some(t.run_id);
            }
        }
        self.last = Some((t.run_id, t.seq));
        if t.flags & TELEMETRY_STALE != 0 {
            self.stale_total += 1;
        }
        if t.flags & TELEMETRY_FAULT != 0 {
            self.faults_total += 1;
        }
        let values = [
            Some(t.wake_latency_ns),
            Some(t.compute_ns as i64),
            Some(t.state_age_ns),
            (t.round_trip_ns > 0).then_some(t.round_trip_ns as i64),
        ];
        for (i, v) in values.into_iter().enumerate() {
            if let Some(v) = v {
                self.since_start[i].record(v);
                self.window[i].record(v);
                self.sums_ns[i] += v.max(0) as f64;
            }
        }
        if t.e.iter().all(|x| x.is_finite()) {
            self.last_e = t.e;
        }
        let us = (t.wake_latency_ns.max(0) / 1000) as u64;
        self.spark_acc = (self.spark_acc.0.max(us), self.spark_acc.1 + 1);
        if self.spark_acc.1 >= SPARK_STRIDE {
            if self.spark.len() == SPARK_POINTS {
                self.spark.pop_front();
            }
            self.spark.push_back(self.spark_acc.0);
            self.spark_acc = (0, 0);
        }
    }

    /// Drains the telemetry buffer; returns how many samples came.
    pub fn poll(&mut self) -> usize {
        self.poll_each(|_| {})
    }

    /// Drains the telemetry buffer, folding each sample in and handing it to `f`; returns
    /// how many samples came.
    pub fn poll_each(&mut self, mut f: impl FnMut(&Telemetry)) -> usize {
        let mut n = 0;
        if let Ok(sub) = self.conn.watch() {
            let mut got = Vec::new();
            while let Ok(Some(s)) = sub.receive() {
                got.push(*s.payload());
            }
            for t in &got {
                self.sample(t);
                f(t);
            }
            n = got.len();
        }
        if self.window_start.elapsed() >= Duration::from_secs(1) {
            let dt = self.window_start.elapsed().as_secs_f64();
            self.cycles_per_s = self.window_samples as f64 / dt;
            self.last_second = std::array::from_fn(|i| self.window[i].summary());
            for h in &mut self.window {
                h.reset();
            }
            self.window_samples = 0;
            self.window_start = Instant::now();
        }
        n
    }

    /// Asks both peers for their status (each answers within a second or is reported gone).
    pub fn refresh(&mut self) {
        match self.conn.daemon_status() {
            Ok(d) => {
                self.daemon = Some(d);
                self.daemon_error = None;
            }
            Err(e) => {
                self.daemon = None;
                self.daemon_error = Some(e.to_string());
            }
        }
        match self.conn.plant_status() {
            Ok(p) => {
                self.plant = Some(p);
                self.plant_error = None;
            }
            Err(e) => {
                self.plant = None;
                self.plant_error = Some(e.to_string());
            }
        }
    }

    pub fn daemon_state(&self) -> Option<DaemonState> {
        self.daemon.and_then(|d| d.state().ok())
    }

    /// Seconds since the daemon entered its state.
    pub fn state_age_s(&self) -> Option<f64> {
        let d = self.daemon?;
        (d.state_since_ns > 0)
            .then(|| timing::monotonic_ns().saturating_sub(d.state_since_ns) as f64 * 1e-9)
    }

    pub fn controller(&self) -> &'static str {
        self.daemon
            .and_then(|d| control::ControllerId::from_code(d.controller))
            .map_or("none", |c| c.as_str())
    }

    /// One line for logs and pipes (`top --plain`).
    pub fn plain_line(&self) -> String {
        let state = self
            .daemon_state()
            .map_or_else(|| "down".to_string(), |s| s.as_str().to_string());
        let plant = self
            .plant
            .and_then(|p| p.state().ok())
            .map_or("down", |s| s.as_str());
        let us = |ns: u64| ns as f64 / 1000.0;
        let mut s = format!(
            "fofpidd {state} ({:.0} s) controller {} run {} | plant {plant} | {:.0} cycles/s",
            self.state_age_s().unwrap_or(0.0),
            self.controller(),
            self.daemon.map_or(0, |d| d.run_id),
            self.cycles_per_s
        );
        for (i, name) in [(0, "wake"), (1, "compute"), (3, "round-trip")] {
            let w = self.last_second[i];
            let a = self.since_start[i].summary();
            s += &format!(
                " | {name} µs 1s p50 {:.1} p99 {:.1} max {:.1} all p99 {:.1} max {:.1}",
                us(w.p50_ns),
                us(w.p99_ns),
                us(w.max_ns),
                us(a.p99_ns),
                us(a.max_ns)
            );
        }
        s += &format!(
            " | overruns {} stale {} faults {} runs {} gaps {} | e [{:+.2e} {:+.2e} {:+.2e}] rad",
            self.daemon.map_or(0, |d| d.overruns),
            self.stale_total,
            self.faults_total,
            self.runs_total,
            self.gaps_total,
            self.last_e[0],
            self.last_e[1],
            self.last_e[2]
        );
        if let Some(e) = &self.daemon_error {
            s += &format!(" | {e}");
        }
        s
    }

    /// The figures' names, in [`figure`] order.
    pub fn names() -> [&'static str; 4] {
        figure::NAMES
    }
}
