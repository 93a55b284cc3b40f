//! The supervisor: the daemon's non-real-time thread. It serves `NS/daemon/control`, checks
//! and builds what a command asks for (gains are decoded and controllers allocated here, never
//! on the cycle thread), keeps the timing statistics from the cycle's records, renews or
//! expires the run's lease, logs, and speaks the systemd protocol.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use control::{ControlOptions, Controller, ControllerId, GainSet};
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use shm_schema::*;
use svc::notify::Notifier;
use timing::TimingHistogram;

use crate::cycle::{Cycle, CycleRecord, Fallback, Staged};
use crate::messages::{FromCycle, Refusal, Shared, ToCycle};
use crate::DaemonError;

/// How long the supervisor waits for the cycle thread to carry out a command.
pub const ACK_TIMEOUT: Duration = Duration::from_millis(500);
/// How often the supervisor looks at everything.
const POLL: Duration = Duration::from_millis(1);

/// What the supervisor needs to know of the configuration.
#[derive(Clone, Debug)]
pub struct SupervisorConfig {
    pub trigger: Trigger,
    /// The real-time set-up in force, as read back at start.
    pub rt: RtState,
    pub max_gl_memory: u32,
    pub client_timeout: Duration,
    pub allow_inject: bool,
    /// The feedback linearisation's arm model for every controller loaded (`--nominal`);
    /// `None`: Table I's.
    pub nominal: Option<arm::ArmParams>,
    /// plant-sim's node in the namespace served (to find its process when its states stop).
    pub plant_node: String,
    /// The controller that takes over when the loaded one fails (`[fallback]`).
    pub fallback: Option<FallbackConfig>,
}

/// `[fallback]`: its gain set, whether it holds the arm, and when saturation hands over.
#[derive(Clone, Debug)]
pub struct FallbackConfig {
    pub gains: GainSet,
    pub hold: bool,
    /// Periods at the torque limit before it takes over; 0: never for saturation.
    pub saturated_periods: u32,
}

/// The last thing that happened, kept as data and formatted when asked.
#[derive(Clone, Copy, Debug)]
enum Event {
    Started,
    Loaded(ControllerId),
    Running {
        run_id: u64,
    },
    Ended {
        run_id: u64,
        fault: bool,
        record: FaultRecord,
    },
    Stopped,
}

impl Event {
    fn describe(&self) -> String {
        match *self {
            Event::Started => "started; no controller loaded".into(),
            Event::Loaded(id) => format!("loaded {id}"),
            Event::Running { run_id } => format!("running run {run_id}"),
            Event::Ended {
                run_id,
                record,
                fault,
            } => match record.cause() {
                Cause::None => format!("run {run_id} complete"),
                c => {
                    let waited = match c {
                        Cause::StateTimeout | Cause::FirstStateTimeout => format!(
                            " ({:.1} ms without a fresh state)",
                            record.waited_ns as f64 / 1e6
                        ),
                        _ => String::new(),
                    };
                    format!(
                        "{}run {run_id} ended at state {}: {}{}{waited}",
                        if fault { "fault: " } else { "" },
                        record.seq,
                        c.describe(),
                        record.detail(),
                    )
                }
            },
            Event::Stopped => "stopped".into(),
        }
    }
}

pub struct Supervisor {
    _node: Node<ipc::Service>,
    server: Server<ipc::Service, DaemonRequest, (), DaemonReply, ()>,
    to_cycle: rtrb::Producer<ToCycle>,
    from_cycle: rtrb::Consumer<FromCycle>,
    records: rtrb::Consumer<CycleRecord>,
    watch: rtrb::Consumer<Telemetry>,
    watch_pub: iceoryx2::port::publisher::Publisher<ipc::Service, Telemetry, ()>,
    watch_torque: rtrb::Consumer<TorqueCommand>,
    watch_torque_pub: iceoryx2::port::publisher::Publisher<ipc::Service, TorqueCommand, ()>,
    run_event_pub: iceoryx2::port::publisher::Publisher<ipc::Service, RunEvent, ()>,
    wake: Option<shm_schema::WakeListener>,
    shared: Arc<Shared>,
    cfg: SupervisorConfig,
    hist: [TimingHistogram; 4],
    event: Event,
    /// Of the last run's end on a state deadline: whether the plant was late or gone.
    peer_note: Option<String>,
    fault: FaultRecord,
    lease: Option<(u64, Instant)>,
    notifier: Notifier,
    thread: Option<JoinHandle<()>>,
    shutdown: bool,
    /// The state last seen and since when (CLOCK_MONOTONIC ns).
    seen_state: (u32, u64),
    /// What the cycle runs (gain set and options), for `set`; and what a staged switch
    /// will run once it is carried out.
    running: Option<(GainSet, ControlOptions)>,
    staged: Option<(GainSet, ControlOptions)>,
    /// The last switch of the current or last run.
    switch: SwitchRecord,
    /// The run the fallback took over in, and what happened.
    fallback_note: (u64, String),
}

/// The supervisor's ends of the rings.
pub struct SupervisorLinks {
    pub to_cycle: rtrb::Producer<ToCycle>,
    pub from_cycle: rtrb::Consumer<FromCycle>,
    pub records: rtrb::Consumer<CycleRecord>,
    /// The cycle's telemetry again, relayed here to the watchers' service.
    pub watch: rtrb::Consumer<Telemetry>,
    pub watch_pub: iceoryx2::port::publisher::Publisher<ipc::Service, Telemetry, ()>,
    /// The cycle's torque commands again, relayed the same way.
    pub watch_torque: rtrb::Consumer<TorqueCommand>,
    pub watch_torque_pub: iceoryx2::port::publisher::Publisher<ipc::Service, TorqueCommand, ()>,
    /// What the cycle runs: each run's start and every switch (`NS/daemon/run_events`).
    pub run_event_pub: iceoryx2::port::publisher::Publisher<ipc::Service, RunEvent, ()>,
    /// Clients notify it after a request: the wait between polls ends at once.
    pub wake: Option<shm_schema::WakeListener>,
    pub shared: Arc<Shared>,
}

impl Supervisor {
    pub fn new(
        node: Node<ipc::Service>,
        server: Server<ipc::Service, DaemonRequest, (), DaemonReply, ()>,
        links: SupervisorLinks,
        cfg: SupervisorConfig,
        thread: JoinHandle<()>,
    ) -> Self {
        Supervisor {
            _node: node,
            server,
            to_cycle: links.to_cycle,
            from_cycle: links.from_cycle,
            records: links.records,
            watch: links.watch,
            watch_pub: links.watch_pub,
            watch_torque: links.watch_torque,
            watch_torque_pub: links.watch_torque_pub,
            run_event_pub: links.run_event_pub,
            wake: links.wake,
            shared: links.shared,
            cfg,
            hist: std::array::from_fn(|_| TimingHistogram::new()),
            seen_state: (u32::MAX, timing::monotonic_ns()),
            event: Event::Started,
            peer_note: None,
            fault: FaultRecord::default(),
            lease: None,
            notifier: Notifier::from_env(),
            thread: Some(thread),
            shutdown: false,
            running: None,
            staged: None,
            switch: SwitchRecord::default(),
            fallback_note: (u64::MAX, String::new()),
        }
    }

    pub fn notifier(&self) -> &Notifier {
        &self.notifier
    }

    /// The loaded controller's name, `none` without one.
    fn controller_name(&self) -> &'static str {
        ControllerId::from_code(self.shared.controller.load(Ordering::Relaxed))
            .map_or("none", |c| c.as_str())
    }

    /// The last event, with what was seen of the plant if a state deadline ended the run.
    fn event_line(&self) -> String {
        let mut line = match (&self.event, &self.peer_note) {
            (Event::Ended { .. }, Some(note)) => format!("{}; {note}", self.event.describe()),
            _ => self.event.describe(),
        };
        let run_id = self.shared.run_id.load(Ordering::Relaxed);
        if self.fallback_note.0 == run_id && !self.fallback_note.1.is_empty() {
            line.push_str("; ");
            line.push_str(&self.fallback_note.1);
        }
        line
    }

    /// systemd's STATUS: the state, the last event, and the real-time set-up in force
    /// (marked degraded when part of it was refused).
    fn status_line(&self) -> String {
        let rt = &self.cfg.rt;
        format!(
            "{}: {} | {}{}",
            self.shared.state(),
            self.event_line(),
            if rt.complete != 0 {
                ""
            } else {
                "real-time DEGRADED: "
            },
            rt.summary()
        )
    }

    /// Loads a controller before serving (the configuration's `[startup]`).
    pub fn load_at_start(&mut self, gains: &control::GainSet) -> Result<(), String> {
        let options = ControlOptions::default();
        let ctrl = self.build(gains, options);
        self.load(ctrl).map_err(|m| m.to_string())?;
        self.running = Some((gains.clone(), options));
        Ok(())
    }

    /// Publishes what the cycle runs now (`running`) as a run event of `kind`.
    fn publish_run_event(&mut self, kind: RunEventKind, fill: impl FnOnce(&mut RunEvent)) {
        let Some((gains, options)) = &self.running else {
            return;
        };
        let (method, gl_memory) = match options.method {
            control::FractionalMethod::Oustaloup => (Method::Oustaloup, 0),
            control::FractionalMethod::GrunwaldLetnikov { memory } => {
                (Method::GrunwaldLetnikov, memory as u32)
            }
        };
        let mut e = RunEvent {
            kind: kind.to_wire(),
            controller: gains.controller().code(),
            gains: gains.gains.table(),
            filters: gains.gains.filters().map(|c| c.unwrap_or(0.0)),
            friction: gains.gains.friction_wire(),
            method: method.to_wire(),
            gl_memory,
            feedforward: options.feedforward as u32,
            publish_ns: timing::monotonic_ns(),
            ..Default::default()
        };
        fill(&mut e);
        if let Err(err) = self.run_event_pub.send_copy(e) {
            tracing::warn!("publishing the run event: {err:?}");
        }
    }

    /// The controller of `gains`, with the configured feedback-linearisation model.
    fn build(&self, gains: &GainSet, options: ControlOptions) -> Controller {
        let mut ctrl = Controller::new(&gains.gains, arm::TS, options);
        if let Some(m) = self.cfg.nominal {
            ctrl.set_model(m);
        }
        ctrl
    }

    /// `switch` (`gains_only`: `set`): the new controller built and checked here, staged in
    /// the cycle, which swaps it in at the state it is due.
    fn switch(&mut self, req: &DaemonRequest, gains_only: bool) -> Result<(), String> {
        let requested_ns = timing::monotonic_ns();
        let (transfer, at_tick) = crate::load::decode_switch(req)?;
        let (gains, options) = if gains_only {
            let Some((running, options)) = &self.running else {
                return Err("no controller loaded: send LOAD first".into());
            };
            // In each wire field NaN keeps the value as it runs.
            let mut table: [[f64; MAX_PARAMS]; 3] = running.gains.table();
            let n = running.controller().param_names().len();
            for (row, new) in table.iter_mut().zip(&req.gains) {
                keep_unless_nan(&mut row[..n], &new[..n]);
            }
            let mut filters = running.gains.filters().map(|c| c.unwrap_or(0.0));
            keep_unless_nan(&mut filters, &req.filters);
            let mut friction = running.gains.friction_wire();
            keep_unless_nan(friction.as_flattened_mut(), req.friction.as_flattened());
            let g = GainSet::from_table(running.controller().code(), &table, "the changed gains")
                .and_then(|g| {
                    let g = g
                        .gains
                        .with_filters(filters.map(|c| (c != 0.0).then_some(c)))
                        .with_friction_wire(friction);
                    GainSet::new(g, "the changed gains")
                })
                .map_err(|e| format!("gains: {e}"))?;
            (g, *options)
        } else {
            // A switch changes the controller and its gains; the options stay as loaded.
            let (gains, _) = crate::load::decode(req, self.cfg.max_gl_memory)?;
            let options = self
                .running
                .as_ref()
                .map_or_else(ControlOptions::default, |r| r.1);
            (gains, options)
        };
        let staged = Staged {
            controller: Box::new(self.build(&gains, options)),
            at_tick,
            transfer,
            requested_ns,
            gains_only,
        };
        let to = gains.controller();
        self.ask(ToCycle::Switch(staged)).map_err(str::to_string)?;
        self.staged = Some((gains, options));
        self.switch.pending = 1;
        tracing::info!(
            controller = to.as_str(),
            "{} staged ({transfer}), at {}",
            if gains_only {
                format!("new gains for {to}")
            } else {
                format!("switch to {to}")
            },
            at_tick.map_or("the next state".into(), |k| format!(
                "t = {:.3} s",
                k as f64 * arm::TS
            ))
        );
        Ok(())
    }

    /// Serves until `stop` (a signal) or a `shutdown` command; then ends any run safely and
    /// lets the cycle thread leave.
    pub fn serve(&mut self, stop: &AtomicBool) -> Result<(), DaemonError> {
        self.notifier.ready(&self.status_line());
        let mut cause = Cause::Superseded;
        while !self.shutdown {
            if stop.load(Ordering::Relaxed) {
                cause = Cause::Signal;
                break;
            }
            self.drain();
            self.poll_commands()?;
            self.check_lease();
            self.notifier
                .tick(self.shared.heartbeat.load(Ordering::Relaxed));
            if self.thread.as_ref().is_some_and(|t| t.is_finished()) {
                return Err(DaemonError::Thread(
                    "the cycle thread ended unexpectedly".into(),
                ));
            }
            // Until the next poll, or until a client says it sent a request.
            match &self.wake {
                Some(w) => {
                    if w.timed_wait(|_| {}, POLL).is_err() {
                        std::thread::sleep(POLL);
                    }
                }
                None => std::thread::sleep(POLL),
            }
        }
        self.notifier.stopping();
        self.finish(cause);
        Ok(())
    }

    /// Tells the cycle thread to end the run (safe torque) and leave; waits briefly for it.
    fn finish(&mut self, cause: Cause) {
        let _ = self.to_cycle.push(ToCycle::Shutdown { cause });
        let deadline = Instant::now() + Duration::from_millis(50);
        while Instant::now() < deadline {
            if let Ok(m) = self.from_cycle.pop() {
                let stopped = matches!(m, FromCycle::Stopped);
                self.apply(m);
                if stopped {
                    if let Some(t) = self.thread.take() {
                        let _ = t.join();
                    }
                    return;
                }
            } else {
                std::thread::sleep(Duration::from_micros(200));
            }
        }
        tracing::warn!("the cycle thread did not stop within 50 ms; exiting without it");
    }

    fn drain(&mut self) {
        // To the watchers: a new one costs this thread its connection, never the cycle.
        while let Ok(t) = self.watch.pop() {
            let _ = self.watch_pub.send_copy(t);
        }
        while let Ok(c) = self.watch_torque.pop() {
            let _ = self.watch_torque_pub.send_copy(c);
        }
        while let Ok(r) = self.records.pop() {
            self.hist[figure::WAKE_LATENCY].record(r.wake_latency_ns);
            self.hist[figure::COMPUTE].record(r.compute_ns as i64);
            self.hist[figure::STATE_AGE].record(r.state_age_ns);
            if r.round_trip_ns > 0 {
                self.hist[figure::ROUND_TRIP].record(r.round_trip_ns as i64);
            }
        }
        while let Ok(m) = self.from_cycle.pop() {
            self.apply(m);
        }
        let state = self.shared.state.load(Ordering::Relaxed);
        if state != self.seen_state.0 {
            self.seen_state = (state, timing::monotonic_ns());
        }
    }

    /// Applies a message of the cycle thread; returns the ack it carried, if any.
    fn apply(&mut self, m: FromCycle) -> Option<Result<(), Refusal>> {
        match m {
            FromCycle::Done(r) => return Some(r),
            FromCycle::Retired(old) => drop(old),
            FromCycle::RetiredController(old) => drop(old),
            FromCycle::Fallback(record) => {
                self.fault = record;
                let name = self.controller_name();
                let how = match &self.cfg.fallback {
                    Some(f) if f.hold => "holding the arm where it was",
                    _ => "tracking the trajectory",
                };
                let note = format!(
                    "fallback {name} took over at state {}: {}{}; the run goes on with it, {how}",
                    record.seq,
                    record.cause().describe(),
                    record.detail()
                );
                tracing::error!(
                    run_id = record.run_id,
                    cause = record.cause().as_str(),
                    controller = name,
                    "{note}"
                );
                self.fallback_note = (record.run_id, note);
                self.notifier.status(&self.status_line());
            }
            FromCycle::Switched(record) => {
                self.switch = record;
                if let Some(s) = self.staged.take() {
                    self.running = Some(s);
                }
                let run_id = self.shared.run_id.load(Ordering::Relaxed);
                self.publish_run_event(RunEventKind::Switch, |e| {
                    e.run_id = run_id;
                    e.mode = record.transfer;
                    e.ramp_periods = record.ramp_periods;
                    e.tick = (record.t / arm::TS).round() as u64;
                    e.seq = record.seq;
                });
                let name = |c| ControllerId::from_code(c).map_or("?", |c: ControllerId| c.as_str());
                let what = if record.gains_only != 0 {
                    format!("new gains for {}", name(record.to))
                } else {
                    format!("switched {} → {}", name(record.from), name(record.to))
                };
                let transfer = TransferKind::from_wire(record.transfer).map_or("?", |t| t.as_str());
                let unmatched = if record.unmatched != 0 {
                    format!(
                        "; not bumpless on joint(s) {} (no integral gain to match with)",
                        (0..3)
                            .filter(|j| record.unmatched & (1 << j) != 0)
                            .map(|j| (j + 1).to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                } else {
                    String::new()
                };
                tracing::info!(
                    controller = name(record.to),
                    "{what} ({transfer}) at sample {}, t = {:.3} s: {:.2} periods after the command, compute {:.1} µs{unmatched}",
                    record.seq,
                    record.t,
                    record.applied_ns.saturating_sub(record.requested_ns) as f64 / arm::PERIOD_NS as f64,
                    record.compute_ns as f64 / 1e3,
                );
                self.notifier.status(&self.status_line());
            }
            FromCycle::RunEnded {
                run_id,
                fault,
                record,
            } => {
                self.lease = None;
                // A switch staged and not yet due went with the run.
                self.staged = None;
                self.switch.pending = 0;
                self.event = Event::Ended {
                    run_id,
                    fault,
                    record,
                };
                if record.cause() != Cause::None {
                    self.fault = record;
                }
                // A state deadline passed: was the plant late, or is it gone? (Looked at
                // here, off the cycle thread, once per fault.)
                self.peer_note = matches!(
                    record.cause(),
                    Cause::StateTimeout | Cause::FirstStateTimeout
                )
                .then(|| shm_schema::PeerLiveness::of(&self.cfg.plant_node).describe("plant-sim"));
                let line = self.event_line();
                // Fields for the journal (RUN_ID, CAUSE, STATE, CONTROLLER) and JSON lines.
                let (cause, state) = (record.cause().as_str(), self.shared.state().as_str());
                let controller = self.controller_name();
                if fault {
                    tracing::error!(run_id, cause, state, controller, "{line}");
                } else if record.cause() == Cause::None {
                    tracing::info!(run_id, cause, state, controller, "{line}");
                } else {
                    tracing::warn!(run_id, cause, state, controller, "{line}");
                }
                self.notifier.status(&self.status_line());
                // What killed peers left (their ports; the cycle's ports drop their
                // connections to them at the next start) goes between runs, so a daemon that
                // serves for months does not collect descriptors and segments.
                svc::instance::cleanup_dead_nodes(&self._node);
            }
            FromCycle::Stopped => {}
        }
        None
    }

    /// Sends `cmd` to the cycle thread and waits (bounded) for its answer.
    fn ask(&mut self, cmd: ToCycle) -> Result<(), &'static str> {
        if self.to_cycle.push(cmd).is_err() {
            return Err("the cycle thread's command queue is full (is it stuck?)");
        }
        let deadline = Instant::now() + ACK_TIMEOUT;
        loop {
            if let Ok(m) = self.from_cycle.pop() {
                if let Some(r) = self.apply(m) {
                    return r.map_err(|e| match e {
                        Refusal::RunInProgress => {
                            "a run is in progress: stop it first (`fofpidctl stop`)"
                        }
                        Refusal::NoController => "no controller loaded: send LOAD first",
                        Refusal::NoRun => {
                            "no run in progress: `switch` and `set` change the controller of a running run; between runs, load another (`fofpidctl run --controller …`)"
                        }
                    });
                }
            } else if Instant::now() > deadline {
                return Err("the cycle thread did not answer within 500 ms (is it stuck?)");
            } else {
                std::thread::sleep(Duration::from_micros(100));
            }
        }
    }

    fn load(&mut self, ctrl: Controller) -> Result<(), &'static str> {
        let id = ctrl.id();
        let options = ctrl.options();
        let mut cycle = Box::new(Cycle::new(ctrl));
        if let Some(f) = &self.cfg.fallback {
            cycle.set_fallback(Fallback {
                controller: Box::new(self.build(&f.gains, options)),
                hold: f.hold,
                saturated_periods: f.saturated_periods,
            });
        }
        self.ask(ToCycle::Load(cycle))?;
        // The new controller's statistics start empty; the records of the old one still in
        // the ring go with it.
        while self.records.pop().is_ok() {}
        self.hist.iter_mut().for_each(TimingHistogram::reset);
        self.fault = FaultRecord::default();
        self.event = Event::Loaded(id);
        tracing::info!(controller = id.as_str(), "loaded {id}");
        self.notifier.status(&self.status_line());
        Ok(())
    }

    fn poll_commands(&mut self) -> Result<(), DaemonError> {
        while let Some(req) = self
            .server
            .receive()
            .map_err(|error| TransportError::Receive {
                what: "command",
                error,
            })?
        {
            let reply = self.handle(req.payload());
            req.send_copy(reply).map_err(|error| TransportError::Send {
                what: "command reply",
                error,
            })?;
        }
        Ok(())
    }

    fn check_lease(&mut self) {
        let Some((run_id, renewed)) = self.lease else {
            return;
        };
        if self.shared.state() != DaemonState::Running {
            self.lease = None;
            return;
        }
        if renewed.elapsed() > self.cfg.client_timeout {
            tracing::warn!(
                "run {run_id}: its client stopped renewing it for {} ms; stopping the run",
                self.cfg.client_timeout.as_millis()
            );
            self.lease = None;
            if let Err(e) = self.ask(ToCycle::Stop {
                cause: Cause::ClientGone,
            }) {
                tracing::error!("stopping the abandoned run: {e}");
            }
        }
    }

    fn reply(&mut self, ok: bool, msg: &str) -> DaemonReply {
        self.drain();
        let sh = &self.shared;
        let mut r = DaemonReply {
            ok: ok as u32,
            state: sh.state.load(Ordering::Relaxed),
            controller: sh.controller.load(Ordering::Relaxed),
            run_id: sh.run_id.load(Ordering::Relaxed),
            cycles: sh.cycles.load(Ordering::Relaxed),
            overruns: sh.overruns.load(Ordering::Relaxed),
            overruns_total: sh.overruns_total.load(Ordering::Relaxed),
            trigger: self.cfg.trigger.to_wire(),
            realtime: self.cfg.rt.realtime() as u32,
            rt: self.cfg.rt,
            switch: self.switch,
            fallback_active: sh.fallback_active.load(Ordering::Relaxed),
            sync: sh.sync.load(Ordering::Relaxed),
            timing: std::array::from_fn(|i| self.hist[i].summary().into()),
            fault: self.fault,
            heartbeat: sh.heartbeat.load(Ordering::Relaxed),
            pid: std::process::id(),
            state_since_ns: self.seen_state.1,
            ..Default::default()
        };
        let text = if msg.is_empty() {
            self.event_line()
        } else {
            msg.to_string()
        };
        set_message(&mut r.message, &text);
        r
    }

    fn handle(&mut self, req: &DaemonRequest) -> DaemonReply {
        if req.protocol != PROTOCOL_VERSION {
            let m = format!(
                "protocol mismatch: request is v{}, fofpidd speaks v{PROTOCOL_VERSION}",
                req.protocol
            );
            tracing::warn!("refused a command: {m}");
            return self.reply(false, &m);
        }
        let kind = match req.kind() {
            Ok(k) => k,
            Err(e) => {
                tracing::warn!("refused a command: {e}");
                return self.reply(false, &e.to_string());
            }
        };
        let result: Result<(), String> = match kind {
            DaemonCommand::Status => {
                // The run's client renews its lease with every status request of that run.
                if let Some((id, at)) = self.lease.as_mut() {
                    if *id == req.run_id {
                        *at = Instant::now();
                    }
                }
                tracing::debug!("status for run {} (lease {:?})", req.run_id, self.lease);
                Ok(())
            }
            DaemonCommand::Load => match crate::load::decode(req, self.cfg.max_gl_memory) {
                Err(e) => Err(e),
                Ok((gains, options)) => {
                    let ctrl = self.build(&gains, options);
                    let r = self.load(ctrl).map_err(str::to_string);
                    if r.is_ok() {
                        self.running = Some((gains, options));
                    }
                    r
                }
            },
            DaemonCommand::Switch => self.switch(req, false),
            DaemonCommand::Set => self.switch(req, true),
            DaemonCommand::Start => match req.sync() {
                Err(e) => Err(e.to_string()),
                Ok(sync) => {
                    let r = self.ask(ToCycle::Start {
                        run_id: req.run_id,
                        sync,
                    });
                    if r.is_ok() {
                        self.publish_run_event(RunEventKind::Start, |e| {
                            e.run_id = req.run_id;
                            e.mode = sync.to_wire();
                            e.scenario = req.scenario;
                            e.tick = req.ticks;
                        });
                        self.switch = SwitchRecord::default();
                        self.lease = Some((req.run_id, Instant::now()));
                        self.event = Event::Running { run_id: req.run_id };
                        tracing::info!(
                            run_id = req.run_id,
                            controller = self.controller_name(),
                            "running run {} ({sync})",
                            req.run_id
                        );
                        self.notifier.status(&self.status_line());
                    }
                    r.map_err(str::to_string)
                }
            },
            DaemonCommand::Stop => {
                let r = self.ask(ToCycle::Stop {
                    cause: Cause::Stopped,
                });
                if r.is_ok() {
                    // A stop after the run already ended (a client cleaning up after a
                    // fault) keeps the account of how it ended.
                    if !matches!(self.event, Event::Ended { .. }) {
                        self.event = Event::Stopped;
                    }
                    self.lease = None;
                }
                r.map_err(str::to_string)
            }
            DaemonCommand::Shutdown => {
                self.shutdown = true;
                tracing::info!("shutdown requested");
                return self.reply(true, "shutting down");
            }
            DaemonCommand::Inject => {
                let what = DaemonFault::decode(req.fault);
                if !self.cfg.allow_inject {
                    Err("inject is refused: start fofpidd with --allow-inject to allow fault injection".into())
                } else if let Err(e) = what {
                    Err(e.to_string())
                } else if what == Ok(DaemonFault::NanOutput) {
                    tracing::warn!("fault injection: the controller's next output is NaN");
                    self.ask(ToCycle::PoisonOutput).map_err(str::to_string)
                } else if !(1..=10_000).contains(&req.arg) {
                    Err(format!(
                        "inject: a stall of {} ms is not allowed; allowed: 1 to 10000",
                        req.arg
                    ))
                } else {
                    tracing::warn!(
                        "fault injection: stalling the cycle thread for {} ms",
                        req.arg
                    );
                    self.ask(ToCycle::Stall { ms: req.arg })
                        .map_err(str::to_string)
                }
            }
        };
        match result {
            Ok(()) => self.reply(true, ""),
            Err(m) => {
                if kind != DaemonCommand::Status {
                    tracing::warn!("refused {kind}: {m}");
                }
                self.reply(false, &m)
            }
        }
    }
}

/// `set`'s merge of one wire field: each value of `new` replaces its slot in `running`, except
/// NaN, which keeps it.
fn keep_unless_nan(running: &mut [f64], new: &[f64]) {
    for (x, v) in running.iter_mut().zip(new) {
        if !v.is_nan() {
            *x = *v;
        }
    }
}
