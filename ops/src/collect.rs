//! The result of a run over IPC from what the client receives, as a pure collector: telemetry
//! samples and joint states in, metrics, timing figures, the trajectory and every integrity
//! problem out. No I/O and no clock, so gaps, stale cycles and missed states are unit-tested
//! with made-up samples; [`crate::ipc`] is the polling loop around it.
//!
//! In lockstep the daemon's telemetry is the run (one sample per plant tick). In free
//! coupling the plant's own joint states are the run (it integrates every tick whatever the
//! daemon manages), and the telemetry adds the torque the daemon computed for each state.

use arm::reference;
use control::metrics::{MetricsAccumulator, RunMetrics, Verdict};
use engine::Sample;
use nalgebra::Vector3;
use shm_schema::{
    figure, Cause, JointState, Pace, SyncMode, Telemetry, TimingSummary, WireEnum, STATE_ABORTED,
    STATE_FAULT_ACTIVE, STATE_FINAL, STATE_SAFE, TELEMETRY_FAULT, TELEMETRY_FINAL,
};
use timing::TimingHistogram;

/// p50 / p99 / p99.9 / max of one timing figure, in µs.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Percentiles {
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub count: u64,
}

impl From<timing::Summary> for Percentiles {
    fn from(s: timing::Summary) -> Self {
        let us = |ns: u64| ns as f64 / 1000.0;
        Percentiles {
            p50_us: us(s.p50_ns),
            p99_us: us(s.p99_ns),
            p999_us: us(s.p999_ns),
            max_us: us(s.max_ns),
            count: s.count,
        }
    }
}

impl From<TimingSummary> for Percentiles {
    fn from(s: TimingSummary) -> Self {
        timing::Summary::from(s).into()
    }
}

/// Timing figures and data-integrity counters of one IPC run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RunTiming {
    pub sync: &'static str,
    pub pace: &'static str,
    pub trigger: &'static str,
    pub realtime: bool,
    pub wake_latency: Percentiles,
    pub compute: Percentiles,
    pub state_age: Percentiles,
    /// Lockstep only.
    pub round_trip: Option<Percentiles>,
    pub overruns: u64,
    /// Telemetry (and, in free coupling, joint-state) sequence gaps: must be 0 for the run
    /// to count.
    pub missing_samples: u64,
    /// Plant states the daemon never answered (free coupling).
    pub missed_states: u64,
    /// Cycles that re-used an already answered state (free coupling, timer trigger).
    pub stale_cycles: u64,
    /// Plant periods integrated with an older torque, or none (free coupling).
    pub late_commands: u64,
    pub missing_commands: u64,
    pub valid: bool,
    pub wall_s: f64,
}

/// The span of a run during which the plant flagged its states as shaped by a fault (one it
/// was told to inject, or one its plant file schedules: `STATE_FAULT_ACTIVE`). A fault the
/// daemon cannot see (a frozen sensor, a lost drive) leaves no trace in the telemetry; this is
/// how a run's result still names it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FaultSpan {
    pub first_state: u64,
    pub last_state: u64,
    pub from_s: f64,
    pub to_s: f64,
    /// States flagged in all.
    pub states: u64,
}

impl FaultSpan {
    pub fn describe(&self) -> String {
        format!(
            "plant-sim flagged {} states as shaped by an injected or scheduled fault, from t = {:.3} s to {:.3} s (states {}–{})",
            self.states, self.from_s, self.to_s, self.first_state, self.last_state
        )
    }
}

/// The result of one run over IPC.
#[derive(Clone, Debug)]
pub struct IpcRun {
    pub metrics: RunMetrics,
    pub timing: RunTiming,
    pub trajectory: Vec<Sample>,
    /// Why the run is invalid, if it is.
    pub problems: Vec<String>,
    /// How it ended early, if it did (a peer's fault or safe action, a stall, an interrupt).
    pub cut: Cut,
    /// When the plant's states were shaped by a fault, if they were.
    pub plant_fault: Option<FaultSpan>,
    /// The timing histograms behind `timing` (wake-up, compute, state age, round trip).
    pub histograms: [TimingHistogram; 4],
    /// The telemetry samples flagged as a switch of controller or gains: `(seq, t)`.
    pub switched_at: Vec<(u64, f64)>,
    /// The daemon's fault in this run's telemetry, if any: its cause and sample.
    pub daemon_fault: Option<(Cause, u64)>,
    /// The fallback's take-over, as fofpidd's status told it (`ipc::run` fills it in).
    pub fallback: Option<String>,
    /// The plant file plant-sim ran the run on, as its setup reply named it (`ipc::run` fills
    /// it in); `None`: the ideal arm.
    pub plant: Option<String>,
    /// The verdict ([`Outcome::of`], set by `ipc::run` once everything is known).
    pub outcome: Outcome,
}

/// Whether the run goes on after a sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    Continue,
    /// The run's final sample has come (free coupling: the plant's final state; wait a
    /// moment for the daemon's last telemetry before finishing).
    Finished,
    /// The arm diverged at this sample (SPEC §9); the run stops.
    Diverged,
    /// A peer ended the run early (its fault, its safe action, an abort); see [`Collector::cut`].
    Cut,
}

/// How collecting ended, besides a finished or divergent run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Cut {
    /// The run ended as it should (finished or diverged).
    None,
    /// The user stopped it.
    Interrupted,
    /// Nothing arrived for too long, or a peer stopped answering; the text says what is known.
    Stalled(String),
    /// A peer ended the run: `who` (fofpidd or plant-sim), why, and at which state (the last
    /// state of the run: both peers number an event by the state it came after).
    Peer {
        who: &'static str,
        cause: Cause,
        at: u64,
        /// The daemon faulted (rather than ended the run for a reason outside it).
        fault: bool,
    },
}

impl Cut {
    /// One line for people.
    pub fn describe(&self) -> Option<String> {
        match self {
            Cut::None => None,
            Cut::Interrupted => Some("interrupted before the end of the run".into()),
            Cut::Stalled(why) => Some(why.clone()),
            Cut::Peer {
                who,
                cause,
                at,
                fault,
            } => Some(format!(
                "{who} {} at state {at}: {}",
                match (*who, fault) {
                    ("fofpidd", true) => "faulted",
                    ("fofpidd", false) => "ended the run",
                    (_, true) => "engaged its safe action",
                    _ => "aborted the run",
                },
                cause.describe()
            )),
        }
    }
}

/// What the client learns from the peers outside the sample streams.
#[derive(Clone, Copy, Debug)]
pub struct PeerFigures {
    pub sync: SyncMode,
    pub pace: Pace,
    /// The daemon's trigger in free coupling.
    pub trigger: &'static str,
    pub realtime: bool,
    /// The plant's late and missing torque counts at the end.
    pub late_commands: u64,
    pub missing_commands: u64,
    pub wall_s: f64,
}

/// Collects one run.
pub struct Collector {
    run_id: u64,
    free: bool,
    record: bool,
    metrics: MetricsAccumulator,
    hist: [TimingHistogram; 4],
    trajectory: Vec<Sample>,
    /// Free coupling: the plant's states, and the torque the daemon computed for each.
    states: Vec<JointState>,
    tau_of_state: Vec<[f64; 3]>,
    next_seq: u64,
    last_state: Option<u64>,
    gaps: u64,
    missed: u64,
    stale: u64,
    overruns: u64,
    next_state: u64,
    state_gaps: u64,
    accepted: u64,
    finished: bool,
    diverged: bool,
    cut: Cut,
    plant_fault: Option<FaultSpan>,
    switched_at: Vec<(u64, f64)>,
    daemon_fault: Option<(Cause, u64)>,
    /// The newest joint state a telemetry sample answered.
    answered_state: u64,
}

impl Collector {
    /// A collector for run `run_id` of `ticks` ticks; `record` keeps every sample.
    pub fn new(run_id: u64, sync: SyncMode, ticks: u64, record: bool) -> Self {
        let cap = if record { ticks as usize + 1 } else { 0 };
        Collector {
            run_id,
            free: sync == SyncMode::Free,
            record,
            metrics: MetricsAccumulator::new(arm::TS),
            hist: std::array::from_fn(|_| TimingHistogram::new()),
            trajectory: Vec::with_capacity(cap),
            states: Vec::with_capacity(cap),
            tau_of_state: Vec::with_capacity(cap),
            next_seq: 0,
            last_state: None,
            gaps: 0,
            missed: 0,
            stale: 0,
            overruns: 0,
            next_state: 0,
            state_gaps: 0,
            accepted: 0,
            finished: false,
            diverged: false,
            cut: Cut::None,
            plant_fault: None,
            switched_at: Vec::new(),
            daemon_fault: None,
            answered_state: 0,
        }
    }

    /// How a peer ended the run early, if one did.
    pub fn cut(&self) -> &Cut {
        &self.cut
    }

    fn peer_cut(&mut self, who: &'static str, cause: u32, at: u64, fault: bool) -> Progress {
        // The plant following the daemon's safe torque is the daemon's account to give: its
        // closing sample replaces it.
        let plant_followed = matches!(
            self.cut,
            Cut::Peer {
                who: "plant-sim",
                cause: Cause::DaemonSafe,
                ..
            }
        ) && who == "fofpidd";
        if self.cut == Cut::None || plant_followed {
            self.cut = Cut::Peer {
                who,
                cause: Cause::from_wire(cause).unwrap_or(Cause::None),
                at,
                fault,
            };
        }
        Progress::Cut
    }

    /// After the plant ended the run on the daemon's safe torque: if the daemon's telemetry
    /// shows why (a state or output it refused, in that cycle), that is the run's account,
    /// not the plant's following it (in lockstep the plant's next state can be read before
    /// the daemon's sample of the same cycle).
    pub fn prefer_daemon_account(&mut self) {
        let plant_followed = matches!(
            self.cut,
            Cut::Peer {
                who: "plant-sim",
                cause: Cause::DaemonSafe,
                ..
            }
        );
        if plant_followed
            && matches!(
                self.daemon_fault,
                Some((Cause::BadState | Cause::BadOutput, _))
            )
        {
            self.cut = Cut::None;
        }
    }

    /// Samples of this run taken so far (telemetry and states); others are ignored.
    pub fn accepted(&self) -> u64 {
        self.accepted
    }

    /// Telemetry samples of this run received so far.
    pub fn telemetry_count(&self) -> u64 {
        self.next_seq
    }

    /// One telemetry sample.
    pub fn telemetry(&mut self, t: &Telemetry) -> Progress {
        if t.run_id != self.run_id || self.diverged {
            return Progress::Continue;
        }
        self.accepted += 1;
        let cause = Cause::from_wire(t.cause).unwrap_or(Cause::None);
        self.answered_state = self.answered_state.max(t.state_seq);
        if t.flags & TELEMETRY_FAULT != 0 && self.daemon_fault.is_none() {
            self.daemon_fault = Some((cause, t.seq));
        }
        // A closing sample (no cycle of its own): the run ended at the daemon.
        if shm_schema::closes_run(t.flags, t.cause) {
            if t.seq != self.next_seq {
                self.gaps += t.seq.saturating_sub(self.next_seq);
            }
            self.next_seq = t.seq + 1;
            let fault = t.flags & TELEMETRY_FAULT != 0;
            return self.peer_cut("fofpidd", t.cause, t.state_seq, fault);
        }
        if t.seq != self.next_seq {
            self.gaps += t.seq.saturating_sub(self.next_seq);
        }
        self.next_seq = t.seq + 1;
        self.overruns = t.overruns;
        if t.flags & shm_schema::TELEMETRY_SWITCH != 0 {
            self.switched_at.push((t.seq, t.t));
        }
        self.hist[figure::WAKE_LATENCY].record(t.wake_latency_ns);
        self.hist[figure::COMPUTE].record(t.compute_ns as i64);
        self.hist[figure::STATE_AGE].record(t.state_age_ns);
        if t.round_trip_ns > 0 {
            self.hist[figure::ROUND_TRIP].record(t.round_trip_ns as i64);
        }
        if self.last_state == Some(t.state_seq) {
            self.stale += 1;
            return Progress::Continue;
        }
        let expected = self.last_state.map_or(0, |s| s + 1);
        if t.state_seq != expected {
            self.missed += t.state_seq.saturating_sub(expected);
        }
        self.last_state = Some(t.state_seq);
        if self.free {
            let k = t.state_seq as usize;
            if self.record {
                if self.tau_of_state.len() <= k {
                    self.tau_of_state.resize(k + 1, [f64::NAN; 3]);
                }
                self.tau_of_state[k] = t.tau;
            }
            // A bad state shows in the plant's own states as divergence; a bad output does
            // not (the plant brakes on the safe torque), so it ends the run here.
            if t.flags & TELEMETRY_FAULT != 0 && cause == Cause::BadOutput {
                return self.peer_cut("fofpidd", t.cause, t.state_seq, true);
            }
            return Progress::Continue;
        }
        let fin = t.flags & TELEMETRY_FINAL != 0;
        // The daemon replaced a non-finite output by its safe torque; the run is the one the
        // offline loop sees, which diverges there.
        let tau = if t.flags & TELEMETRY_FAULT != 0 && cause == Cause::BadOutput {
            [f64::NAN; 3]
        } else {
            t.tau
        };
        let (e, q, dq, tau) = (
            Vector3::from(t.e),
            Vector3::from(t.q),
            Vector3::from(t.dq),
            Vector3::from(tau),
        );
        if self.record {
            self.trajectory.push(Sample {
                k: t.state_seq,
                t: t.t,
                theta_r: Vector3::from(t.theta_r),
                q,
                dq,
                e,
                tau,
            });
        }
        let p = self.push(&e, &q, &dq, (!fin).then_some(&tau), fin);
        if p == Progress::Continue && t.flags & TELEMETRY_FAULT != 0 {
            return self.peer_cut("fofpidd", t.cause, t.state_seq, true);
        }
        p
    }

    /// One joint state, as the plant published it. In free coupling the states are the run;
    /// in lockstep only their flags count (the plant's safe action or abort).
    pub fn state(&mut self, s: &JointState) -> Progress {
        if s.run_id != self.run_id {
            return Progress::Continue;
        }
        let over = self.finished || self.diverged;
        // A state the daemon answered still counts for the fault span once the run is over
        // (in lockstep the telemetry of the last state can come before the state itself).
        if s.flags & STATE_FAULT_ACTIVE != 0 && (!over || s.seq <= self.answered_state) {
            let span = self.plant_fault.get_or_insert(FaultSpan {
                first_state: s.seq,
                last_state: s.seq,
                from_s: s.t,
                to_s: s.t,
                states: 0,
            });
            span.last_state = s.seq;
            span.to_s = s.t;
            span.states += 1;
        }
        if over {
            return Progress::Continue;
        }
        if s.flags & STATE_ABORTED != 0 {
            let safe = s.flags & STATE_SAFE != 0;
            // The aborted message is numbered one above the run's last state.
            return self.peer_cut("plant-sim", s.cause, s.seq.saturating_sub(1), safe);
        }
        if !self.free {
            return Progress::Continue;
        }
        if s.flags & STATE_SAFE != 0 {
            return self.peer_cut("plant-sim", s.cause, s.seq, true);
        }
        self.accepted += 1;
        if s.seq != self.next_state {
            self.state_gaps += s.seq.saturating_sub(self.next_state);
        }
        self.next_state = s.seq + 1;
        let q = Vector3::from(s.q);
        let dq = Vector3::from(s.dq);
        let e = q - reference::theta(s.t);
        if self.record {
            self.states.push(*s);
        }
        self.push(&e, &q, &dq, None, s.flags & STATE_FINAL != 0)
    }

    fn push(
        &mut self,
        e: &Vector3<f64>,
        q: &Vector3<f64>,
        dq: &Vector3<f64>,
        tau: Option<&Vector3<f64>>,
        fin: bool,
    ) -> Progress {
        if self.metrics.push(e, q, dq, tau) == Verdict::Diverged {
            self.diverged = true;
            return Progress::Diverged;
        }
        if fin {
            self.finished = true;
            return Progress::Finished;
        }
        Progress::Continue
    }

    /// Whether the run's final sample came.
    pub fn completed(&self) -> bool {
        self.finished
    }

    /// Whether the run reached its end (finished or diverged), or a peer ended it.
    pub fn ended(&self) -> bool {
        self.finished || self.diverged || self.cut != Cut::None
    }

    /// The peer whose messages a deadline waited for, when a peer ended the run on a deadline
    /// (`plant-sim` for the daemon's state deadline, `fofpidd` for the plant's torque
    /// deadline): the caller looks at that process to say whether it was late or dead.
    pub fn late_peer(&self) -> Option<&'static str> {
        match self.cut {
            Cut::Peer {
                cause: Cause::StateTimeout | Cause::FirstStateTimeout,
                ..
            } => Some("plant-sim"),
            Cut::Peer {
                cause: Cause::TorqueTimeout,
                ..
            } => Some("fofpidd"),
            _ => None,
        }
    }

    /// The run's result; `cut` says how collecting stopped if the run did not end.
    pub fn finish(self, cut: Cut, peers: PeerFigures) -> IpcRun {
        let mut problems = Vec::new();
        // A peer's own account comes first; the loop's (stall, interrupt) only if none.
        let cut = if self.cut != Cut::None {
            self.cut.clone()
        } else {
            cut
        };
        if let Some(why) = cut.describe() {
            problems.push(why);
        }
        let reached_end = self.finished || self.diverged;
        if !reached_end && cut == Cut::None {
            problems.push("the run did not reach its final sample".to_string());
        }
        if self.gaps > 0 {
            problems.push(format!(
                "{} telemetry samples missing (sequence gaps)",
                self.gaps
            ));
        }
        if self.state_gaps > 0 {
            problems.push(format!(
                "{} joint states missing (sequence gaps)",
                self.state_gaps
            ));
        }
        if !self.free && self.missed > 0 {
            problems.push(format!(
                "{} plant states never answered by the daemon in lockstep",
                self.missed
            ));
        }
        if !self.free && self.stale > 0 {
            problems.push(format!("{} stale cycles in lockstep", self.stale));
        }
        let valid = reached_end && problems.is_empty();
        let mut trajectory = self.trajectory;
        if self.free && self.record {
            trajectory = self
                .states
                .iter()
                .map(|st| {
                    let q = Vector3::from(st.q);
                    let theta_r = reference::theta(st.t);
                    let tau = self
                        .tau_of_state
                        .get(st.seq as usize)
                        .copied()
                        .unwrap_or([f64::NAN; 3]);
                    Sample {
                        k: st.seq,
                        t: st.t,
                        theta_r,
                        q,
                        dq: Vector3::from(st.dq),
                        e: q - theta_r,
                        tau: Vector3::from(tau),
                    }
                })
                .collect();
        }
        let timing = RunTiming {
            sync: peers.sync.as_str(),
            pace: peers.pace.as_str(),
            trigger: if self.free { peers.trigger } else { "state" },
            realtime: peers.realtime,
            wake_latency: self.hist[figure::WAKE_LATENCY].summary().into(),
            compute: self.hist[figure::COMPUTE].summary().into(),
            state_age: self.hist[figure::STATE_AGE].summary().into(),
            round_trip: (!self.free).then(|| self.hist[figure::ROUND_TRIP].summary().into()),
            overruns: self.overruns,
            missing_samples: self.gaps + self.state_gaps,
            missed_states: self.missed,
            stale_cycles: self.stale,
            late_commands: peers.late_commands,
            missing_commands: peers.missing_commands,
            valid,
            wall_s: peers.wall_s,
        };
        let mut run = IpcRun {
            metrics: self.metrics.finish(),
            timing,
            trajectory,
            problems,
            cut,
            plant_fault: self.plant_fault,
            histograms: self.hist,
            switched_at: self.switched_at,
            daemon_fault: self.daemon_fault,
            fallback: None,
            plant: None,
            outcome: Outcome::Invalid,
        };
        run.outcome = Outcome::of(&run);
        run
    }
}

/// The timing table `run` and `status` print: p50 / p99 / p99.9 / max in µs.
pub fn timing_table(rows: &[(&str, Option<Percentiles>)]) -> String {
    let mut s = format!(
        "  {:<16} {:>9} {:>9} {:>9} {:>9} {:>8}\n",
        "timing (µs)", "p50", "p99", "p99.9", "max", "count"
    );
    for (name, p) in rows {
        match p {
            Some(p) if p.count > 0 => {
                s += &format!(
                    "  {:<16} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>8}\n",
                    name, p.p50_us, p.p99_us, p.p999_us, p.max_us, p.count
                )
            }
            _ => s += &format!("  {:<16} {:>9}\n", name, "n/a"),
        }
    }
    s
}

/// The timing section of a `run`.
pub fn run_timing_table(t: &RunTiming) -> String {
    let mut s = format!(
        "  coupling {} / pace {} / trigger {} / SCHED_FIFO {}; wall time {:.2} s\n",
        t.sync,
        t.pace,
        t.trigger,
        if t.realtime { "on" } else { "off" },
        t.wall_s
    );
    s += &timing_table(&[
        ("wake-up latency", Some(t.wake_latency)),
        ("compute", Some(t.compute)),
        ("state age", Some(t.state_age)),
        ("round trip", t.round_trip),
    ]);
    s += &format!(
        "  overruns {}  missing telemetry samples {}  missed states {}  stale cycles {}  late commands {}  missing commands {}\n",
        t.overruns, t.missing_samples, t.missed_states, t.stale_cycles, t.late_commands, t.missing_commands
    );
    s += if t.valid {
        "  measurement complete: no sample lost, no stall, no interrupt\n"
    } else {
        "  measurement INCOMPLETE: the run does not count\n"
    };
    s
}

/// A run's verdict, for people and for CI gates: each has its own exit code
/// (`fofpidctl run`), documented in the README.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// Complete, nothing went wrong.
    Valid,
    /// Complete, and the plant's own states diverged (SPEC §9) with no fault of either side
    /// or of the plant's making: the controller is unstable. Counts, as in the paper.
    Divergent,
    /// Complete, but the plant flagged states as shaped by an injected or scheduled fault
    /// (the daemon could not see it): the result is not the controller's alone.
    UnderFault,
    /// Complete, but the configured fallback controller took over from the loaded one.
    Fallback,
    /// Either side faulted (a bad state or output refused, a deadline missed, a safe action):
    /// the run ended early, or its states were refused.
    Fault,
    /// Not a measurement: samples lost, interrupted, a peer stalled or gone without a fault
    /// record, the run cut short.
    Invalid,
}

impl Outcome {
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Valid => "valid",
            Outcome::Divergent => "divergent",
            Outcome::UnderFault => "under-fault",
            Outcome::Fallback => "fallback",
            Outcome::Fault => "fault",
            Outcome::Invalid => "invalid",
        }
    }

    /// The process exit code `fofpidctl run` ends with (1 and 2 stay for errors before a
    /// run and for usage).
    pub fn exit_code(self) -> u8 {
        match self {
            Outcome::Valid | Outcome::Divergent => 0,
            Outcome::Invalid => 3,
            Outcome::Fault => 4,
            Outcome::UnderFault => 5,
            Outcome::Fallback => 6,
        }
    }

    /// Whether the run counts as a result of the controller (VALID, or a true divergence).
    pub fn counts(self) -> bool {
        matches!(self, Outcome::Valid | Outcome::Divergent)
    }

    /// The verdict of a collected run. A fault of either side wins over everything; a state
    /// the daemon refused counts as the arm's own divergence only when the plant did not
    /// shape it.
    pub fn of(run: &IpcRun) -> Outcome {
        let peer_fault = matches!(run.cut, Cut::Peer { fault: true, .. });
        let shaped = run.plant_fault.is_some();
        let refused_state = run.daemon_fault.is_some_and(|(c, _)| c == Cause::BadState);
        if peer_fault || run.daemon_fault.is_some_and(|(c, _)| c != Cause::BadState) {
            return Outcome::Fault;
        }
        if refused_state && (shaped || !run.metrics.divergent) {
            return Outcome::Fault;
        }
        if !run.timing.valid {
            return Outcome::Invalid;
        }
        if run.metrics.divergent {
            return if shaped {
                Outcome::Fault
            } else {
                Outcome::Divergent
            };
        }
        if run.fallback.is_some() {
            return Outcome::Fallback;
        }
        if shaped {
            return Outcome::UnderFault;
        }
        Outcome::Valid
    }
}
