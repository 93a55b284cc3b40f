//! The plant process's task wrapper: publishes the joint state every period and applies the
//! latest torque, coupled to the daemon in `lockstep` (wait for the torque answering each
//! state) or `free` (own 1 kHz clock, hold the last torque, count late and missing commands).
//!
//! Like real drives it does not trust its controller: no torque for its deadline (3 ms by
//! default, counted in its own running time), or the daemon's safe command, engages its safe
//! action (holding brakes by default, or zero torque) and flags every state it publishes while
//! that lasts. In lockstep that aborts the run; in free coupling the run goes on braked until
//! commands return. A run whose client stops renewing it, a `stop` or a signal ends it with
//! a last state flagged aborted.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use arm::{PERIOD_NS, TS};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use nalgebra::Vector3;
use shm_schema::wire::RunSetup;
use shm_schema::*;
use svc::notify::Notifier;
use timing::poll::{TORQUE_POLL_NS, TORQUE_SPIN_NS};
use timing::{monotonic_ns, sleep_until_ns, PeerDeadline};

use crate::config::Config;
use crate::PlantError;
use hardware::{Fault, FaultKind, HardwarePlant, PlantDesc};

/// How often an idle plant looks for commands.
const IDLE_POLL_NS: u64 = 2 * PERIOD_NS;

pub struct PlantService {
    _node: Node<ipc::Service>,
    /// Each published state again, for [`WatchRelay`]: the loop only pushes into a
    /// preallocated ring (a full one drops the state: a gap the watchers see).
    watch: std::cell::RefCell<rtrb::Producer<JointState>>,
    _relay: WatchRelay,
    /// The arm and hardware models every run uses.
    desc: PlantDesc,
    /// Faults injected since the last tick, for the run in progress.
    injected: Vec<Fault>,
    /// A plant file the current run's setup asked for (instead of `desc`), with its path as
    /// the setup carried it.
    run_plant: Option<(PlantDesc, [u8; PLANT_PATH_LEN])>,
    /// The file behind `desc` (plant-sim's `--plant`, absolute), as replies name it
    /// ([`PlantReply::plant_path`]); empty: the ideal arm.
    own_plant: [u8; PLANT_PATH_LEN],
    state_pub: Publisher<ipc::Service, JointState, ()>,
    torque_sub: Subscriber<ipc::Service, TorqueCommand, ()>,
    server: Server<ipc::Service, PlantRequest, (), PlantReply, ()>,
    cfg: Config,
    state: PlantState,
    setup: Option<RunSetup>,
    tick: u64,
    late: u64,
    missing: u64,
    /// The safe action engaged now.
    safe: Option<SafeAction>,
    fault: FaultRecord,
    /// When the run's client last renewed it.
    lease: Option<Instant>,
    shutdown: bool,
    message: String,
    notifier: Notifier,
    /// The real-time set-up in force (read back at start), for replies and STATUS.
    rt: RtState,
    loops: u64,
    /// When commands were last looked at during a run.
    last_poll_ns: u64,
    /// The daemon's node, looked at when its torques stop coming (late, stopped or gone).
    daemon_node: String,
}

/// Whether the plant may apply `c`: every torque finite. Anything else published on the
/// torque service (by a broken or hostile local process) is not a torque: it is skipped, as
/// if it had not come, and the torque deadline takes over if nothing better follows.
pub fn usable_torque(c: &TorqueCommand) -> bool {
    c.tau.iter().all(|t| t.is_finite())
}

/// How waiting for the torque answering a lockstep state ended.
enum Answer {
    Torque([f64; 3]),
    /// The run must end here with this cause.
    End(Cause),
}

/// The thread that relays the loop's joint states to the watchers' service
/// (`NS/joint_state/watch`): a watcher attaching costs this thread its connection, never the
/// plant's loop. SCHED_OTHER whatever the loop runs at.
struct WatchRelay {
    stop: std::sync::Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl WatchRelay {
    fn start(names: &Names, mut states: rtrb::Consumer<JointState>) -> Result<Self, PlantError> {
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel(1);
        let (names, halt) = (names.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("plant-sim-watch".into())
            .spawn(move || {
                // The loop's thread may already be SCHED_FIFO: this one must not be.
                let param = libc::sched_param { sched_priority: 0 };
                // SAFETY: sets this thread's own policy; `param` is valid for the call.
                unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
                let opened = node(&names.plant_watch_node())
                    .and_then(|n| Ok((joint_state_watch_publisher(&n, &names)?, n)));
                let (publisher, _node) = match opened {
                    Ok(x) => {
                        let _ = ready_tx.send(Ok(()));
                        x
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                while !halt.load(Ordering::Relaxed) {
                    while let Ok(s) = states.pop() {
                        let _ = publisher.send_copy(s);
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
            })
            .map_err(|e| PlantError::Thread(format!("cannot start the watch relay: {e}")))?;
        match ready_rx.recv_timeout(Duration::from_secs(10)) {
            Ok(Ok(())) => Ok(WatchRelay {
                stop,
                thread: Some(thread),
            }),
            Ok(Err(e)) => Err(e.into()),
            Err(_) => Err(PlantError::Thread(
                "the watch relay did not start within 10 s".into(),
            )),
        }
    }
}

impl Drop for WatchRelay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// `--plant`'s path made absolute, as plant-sim's replies carry it
/// ([`shm_schema::PlantReply`]'s `plant_path`); refused when it does not fit, rather than cut.
pub fn plant_path_field(p: &std::path::Path) -> Result<[u8; PLANT_PATH_LEN], PlantError> {
    let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let text = abs.display().to_string();
    if text.len() > PLANT_PATH_LEN {
        return Err(PlantError::PlantPathTooLong {
            len: text.len(),
            path: text,
        });
    }
    let mut field = [0; PLANT_PATH_LEN];
    set_message(&mut field, &text);
    Ok(field)
}

impl PlantService {
    pub fn new(names: &Names, cfg: Config, desc: PlantDesc) -> Result<Self, PlantError> {
        let node_name = names.plant_node();
        let node = node(&node_name)?;
        svc::instance::cleanup_dead_nodes(&node);
        // The server first: a second plant in the namespace is refused here.
        let server = plant_server(&node, names).map_err(|e| {
            if e.is_already_served() {
                PlantError::AlreadyRunning {
                    namespace: names.namespace.clone(),
                    pid: svc::instance::running_pid(&node_name),
                }
            } else {
                e.into()
            }
        })?;
        let (watch, states) = rtrb::RingBuffer::new(8192);
        let relay = WatchRelay::start(names, states)?;
        let own_plant = match &cfg.plant {
            Some(p) => plant_path_field(p)?,
            None => [0; PLANT_PATH_LEN],
        };
        Ok(PlantService {
            watch: std::cell::RefCell::new(watch),
            _relay: relay,
            server,
            state_pub: joint_state_publisher(&node, names)?,
            torque_sub: torque_subscriber(&node, names)?,
            _node: node,
            cfg,
            desc,
            injected: Vec::with_capacity(16),
            run_plant: None,
            own_plant,
            state: PlantState::Idle,
            setup: None,
            tick: 0,
            late: 0,
            missing: 0,
            safe: None,
            fault: FaultRecord::default(),
            lease: None,
            shutdown: false,
            message: String::new(),
            notifier: Notifier::from_env(),
            rt: RtState::default(),
            loops: 0,
            last_poll_ns: 0,
            daemon_node: names.daemon_node(),
        })
    }

    pub fn notifier(&self) -> &Notifier {
        &self.notifier
    }

    /// The real-time set-up in force, as the process read it back (for `status` and STATUS).
    pub fn set_rt(&mut self, rt: RtState) {
        self.rt = rt;
    }

    /// systemd's STATUS: `what`, then the real-time set-up in force (marked degraded when
    /// part of it was refused).
    fn status_line(&self, what: &str) -> String {
        format!(
            "{what} | {}{}",
            if self.rt.complete != 0 {
                ""
            } else {
                "real-time DEGRADED: "
            },
            self.rt.summary()
        )
    }

    /// Serves until `stop` (a signal) or a `shutdown` command.
    pub fn serve(&mut self, stop: &AtomicBool) -> Result<(), PlantError> {
        self.notifier.ready(&self.status_line("idle"));
        while !stop.load(Ordering::Relaxed) && !self.shutdown {
            let start = self.poll_commands()?;
            self.beat();
            if start {
                self.notifier.status(&self.status_line("running"));
                self.run(stop)?;
                self.notifier.status(&self.status_line(&self.message));
                // What killed peers left (their ports, the connections to them) goes now,
                // between runs, so a plant that serves for months does not collect it.
                svc::instance::cleanup_dead_nodes(&self._node);
            } else {
                sleep_until_ns(monotonic_ns() + IDLE_POLL_NS);
            }
        }
        self.notifier.stopping();
        Ok(())
    }

    /// The loop made progress: the watchdog may be pinged.
    fn beat(&mut self) {
        self.loops += 1;
        self.notifier.tick(self.loops);
    }

    /// Serves pending commands; true when a `START` arrived.
    fn poll_commands(&mut self) -> Result<bool, PlantError> {
        let mut start = false;
        while let Some(req) = self
            .server
            .receive()
            .map_err(|error| TransportError::Receive {
                what: "command",
                error,
            })?
        {
            let (reply, s) = self.handle(req.payload());
            start |= s;
            req.send_copy(reply).map_err(|error| TransportError::Send {
                what: "command reply",
                error,
            })?;
        }
        Ok(start)
    }

    fn reply(&self, ok: bool, msg: &str) -> PlantReply {
        let mut r = PlantReply {
            ok: ok as u32,
            state: self.state.to_wire(),
            run_id: self.setup.map_or(0, |s| s.run_id),
            tick: self.tick,
            late: self.late,
            missing: self.missing,
            safe: self.safe.map_or(0, SafeAction::to_wire),
            pid: std::process::id(),
            fault: self.fault,
            rt: self.rt,
            plant_path: self.run_plant.map_or(self.own_plant, |(_, path)| path),
            ..Default::default()
        };
        set_message(
            &mut r.message,
            if msg.is_empty() { &self.message } else { msg },
        );
        r
    }

    fn handle(&mut self, req: &PlantRequest) -> (PlantReply, bool) {
        if req.protocol != PROTOCOL_VERSION {
            let m = format!(
                "protocol mismatch: request is v{}, plant-sim speaks v{PROTOCOL_VERSION}",
                req.protocol
            );
            tracing::warn!("refused a command: {m}");
            return (self.reply(false, &m), false);
        }
        let kind = match req.kind() {
            Ok(k) => k,
            Err(e) => {
                tracing::warn!("refused a command: {e}");
                return (self.reply(false, &e.to_string()), false);
            }
        };
        match kind {
            PlantCommand::Status => {
                if self.state == PlantState::Running
                    && self.setup.is_some_and(|s| s.run_id == req.run_id)
                {
                    self.lease = Some(Instant::now());
                }
                (self.reply(true, ""), false)
            }
            PlantCommand::Setup => match req.decode_setup() {
                Ok(setup) => {
                    // A plant file for this run only, read now so a bad one refuses the setup.
                    let path = message(&req.plant_path);
                    self.run_plant = None;
                    if !path.is_empty() {
                        match PlantDesc::read(std::path::Path::new(&path)) {
                            Ok(d) => {
                                tracing::info!("run {}: plant {}", setup.run_id, d.describe());
                                self.run_plant = Some((d, req.plant_path));
                            }
                            Err(e) => {
                                tracing::warn!("refused setup: {e}");
                                return (self.reply(false, &e.to_string()), false);
                            }
                        }
                    }
                    self.setup = Some(setup);
                    self.state = PlantState::Ready;
                    self.tick = 0;
                    self.late = 0;
                    self.missing = 0;
                    self.message = format!("ready for run {}", setup.run_id);
                    (self.reply(true, ""), false)
                }
                Err(e) => {
                    tracing::warn!("refused setup: {e}");
                    (self.reply(false, &e.to_string()), false)
                }
            },
            PlantCommand::Start => {
                if self.state != PlantState::Ready {
                    return (
                        self.reply(false, "not set up: send SETUP before START"),
                        false,
                    );
                }
                self.state = PlantState::Running;
                (self.reply(true, "running"), true)
            }
            PlantCommand::Stop => {
                if self.state == PlantState::Running {
                    self.state = PlantState::Done;
                }
                self.message = "stopped".into();
                (self.reply(true, "stopped"), false)
            }
            PlantCommand::Shutdown => {
                self.shutdown = true;
                (self.reply(true, "shutting down"), false)
            }
            PlantCommand::Inject => {
                let Some(kind) = FaultKind::from_code(req.fault_kind) else {
                    return (self.reply(false, "unknown fault kind"), false);
                };
                if req.fault_joint > 2
                    || req.fault_for_s.is_nan()
                    || req.fault_for_s <= 0.0
                    || !req.fault_value.is_finite()
                {
                    return (
                        self.reply(
                            false,
                            "fault joint must be 0-2, duration positive, value finite",
                        ),
                        false,
                    );
                }
                if self.state != PlantState::Running && self.state != PlantState::Ready {
                    return (
                        self.reply(
                            false,
                            "no run set up or in progress: inject acts on the current run; schedule faults for later runs with [[fault]] in the plant file",
                        ),
                        false,
                    );
                }
                let f = Fault {
                    kind,
                    joint: req.fault_joint as usize,
                    at_s: req.fault_at_s,
                    for_s: req.fault_for_s,
                    value: req.fault_value,
                };
                self.injected.push(f);
                let msg = format!("injected {}", f.describe());
                tracing::warn!("{msg}");
                (self.reply(true, &msg), false)
            }
        }
    }

    /// Publishes measurement `(q, q̇)` of tick `k` (what the sensors report, not the true state).
    fn publish(
        &self,
        setup: &RunSetup,
        m: &(Vector3<f64>, Vector3<f64>),
        k: u64,
        round_trip_ns: u64,
        extra: u32,
        cause: Cause,
    ) -> Result<u64, PlantError> {
        let now = monotonic_ns();
        let mut flags = extra;
        if k == setup.scenario.ticks && extra & STATE_ABORTED == 0 {
            flags |= STATE_FINAL;
        }
        let mut cause = cause;
        if self.safe.is_some() {
            flags |= STATE_SAFE;
            if cause == Cause::None {
                cause = self.fault.cause();
            }
        }
        let msg = JointState {
            run_id: setup.run_id,
            seq: k,
            t: k as f64 * TS,
            q: m.0.into(),
            dq: m.1.into(),
            publish_ns: now,
            prev_round_trip_ns: round_trip_ns,
            flags,
            cause: cause.to_wire(),
        };
        self.state_pub
            .send_copy(msg)
            .map_err(|error| TransportError::Send {
                what: "joint state",
                error,
            })?;
        if let Ok(mut w) = self.watch.try_borrow_mut() {
            let _ = w.push(msg);
        }
        Ok(now)
    }

    /// Newest torque of this run in the buffer.
    fn latest_torque(&self, run_id: u64) -> Result<Option<TorqueCommand>, PlantError> {
        let mut latest = None;
        while let Some(c) = self
            .torque_sub
            .receive()
            .map_err(|error| TransportError::Receive {
                what: "torque",
                error,
            })?
        {
            if c.run_id == run_id && usable_torque(c.payload()) {
                latest = Some(*c.payload());
            }
        }
        Ok(latest)
    }

    /// Engages the safe action at state `k` (the last state published) for `cause`, and
    /// records it.
    /// Returns what was seen of the daemon when the torque deadline passed ("; fofpidd … is
    /// alive and running: it was late …"), empty for any other cause.
    fn engage(
        &mut self,
        run_id: u64,
        k: u64,
        cause: Cause,
        last_ok_ns: u64,
        waited_ns: u64,
    ) -> String {
        if self.safe.is_some() {
            return String::new();
        }
        let action = self.cfg.safe_action;
        self.safe = Some(action);
        // A run's record is its first safe action (free coupling may engage again after the
        // torques came back, e.g. on the daemon's safe torque at a stop).
        if self.fault.run_id == run_id {
            return String::new();
        }
        self.fault = FaultRecord {
            cause: cause.to_wire(),
            run_id,
            seq: k,
            at_ns: monotonic_ns(),
            last_ok_ns,
            waited_ns,
            ..Default::default()
        };
        // Late or gone? Looked at once, when the deadline passed.
        let peer = if cause == Cause::TorqueTimeout {
            format!(
                "; {}",
                PeerLiveness::of(&self.daemon_node).describe("fofpidd")
            )
        } else {
            String::new()
        };
        tracing::warn!(
            run_id,
            cause = cause.as_str(),
            state = k,
            "run {run_id}, state {k}: safe action `{action}` engaged: {} ({:.1} ms without a torque){peer}",
            cause.describe(),
            waited_ns as f64 / 1e6
        );
        peer
    }

    /// Looks at commands, the lease and the stop flag during a run; the cause if it must end.
    fn interrupted(&mut self, stop: &AtomicBool) -> Result<Option<Cause>, PlantError> {
        self.last_poll_ns = monotonic_ns();
        self.poll_commands()?;
        self.beat();
        if stop.load(Ordering::Relaxed) {
            return Ok(Some(Cause::Signal));
        }
        if self.shutdown {
            return Ok(Some(Cause::Superseded));
        }
        if self.state != PlantState::Running {
            return Ok(Some(Cause::Stopped));
        }
        if self
            .lease
            .is_some_and(|t| t.elapsed() > Duration::from_millis(self.cfg.client_ms))
        {
            return Ok(Some(Cause::ClientGone));
        }
        Ok(None)
    }

    /// Waits for the torque answering state `k` (lockstep).
    fn await_torque(
        &mut self,
        setup: &RunSetup,
        k: u64,
        published: u64,
        stop: &AtomicBool,
    ) -> Result<Answer, PlantError> {
        // The torque deadline: fofpidd's state deadline's policy (own stalls do not count).
        let deadline_ns = self.cfg.torque_ms * 1_000_000;
        let mut torque = PeerDeadline::new(deadline_ns, deadline_ns);
        torque.start(published);
        let spin_until = published + TORQUE_SPIN_NS;
        loop {
            if let Some(c) = self.latest_torque(setup.run_id)? {
                if c.status & STATUS_SAFE != 0 {
                    let cause = Cause::from_wire(c.cause).unwrap_or(Cause::DaemonSafe);
                    self.engage(
                        setup.run_id,
                        k,
                        Cause::DaemonSafe,
                        published,
                        torque.waited_ns(),
                    );
                    self.message = format!(
                        "run {} aborted at state {k}: the daemon commanded its safe torque ({})",
                        setup.run_id,
                        cause.describe()
                    );
                    return Ok(Answer::End(Cause::DaemonSafe));
                }
                if c.answers_seq == k {
                    return Ok(Answer::Torque(c.tau));
                }
            }
            let now = monotonic_ns();
            torque.looked(now);
            if torque.expired().is_some() {
                let waited = torque.waited_ns();
                let peer = self.engage(setup.run_id, k, Cause::TorqueTimeout, published, waited);
                self.message = format!(
                    "run {} aborted at state {k}: no torque answered it within {} ms{peer}",
                    setup.run_id, self.cfg.torque_ms,
                );
                return Ok(Answer::End(Cause::TorqueTimeout));
            }
            if now.saturating_sub(self.last_poll_ns) > PERIOD_NS {
                if let Some(cause) = self.interrupted(stop)? {
                    return Ok(Answer::End(cause));
                }
            }
            if now < spin_until {
                std::hint::spin_loop();
            } else {
                sleep_until_ns(now + TORQUE_POLL_NS);
            }
        }
    }

    fn run(&mut self, stop: &AtomicBool) -> Result<(), PlantError> {
        let Some(setup) = self.setup else {
            return Ok(());
        };
        // The scenario on the file's arm, with its sensors and drives; fresh every run (the
        // noise starts again from the seed).
        let desc = self.run_plant.map_or(self.desc, |(d, _)| d);
        let mut hw = HardwarePlant::new(&desc, &desc.apply(&setup.scenario));
        // Drop torques of earlier runs still in the buffer.
        while let Ok(Some(_)) = self.torque_sub.receive() {}
        // Connect to the ports that appeared since the last run (the client's observer, a
        // new daemon) now, before the run's clock starts: otherwise the first publish does
        // it, and that costs milliseconds on a loaded machine.
        let _ = self.state_pub.update_connections();
        let _ = self.torque_sub.update_connections();
        self.safe = None;
        self.lease = Some(Instant::now());
        self.last_poll_ns = monotonic_ns();
        let deadline_ns = self.cfg.torque_ms * 1_000_000;
        let mut round_trip = 0;
        let mut held = Vector3::zeros();
        let mut have_torque = false;
        // Free coupling: each period without a fresh torque is a period of waiting.
        let mut torque = PeerDeadline::new(deadline_ns, deadline_ns);
        let mut last_fresh_ns = monotonic_ns();
        torque.start(last_fresh_ns);
        let mut next_tick = monotonic_ns();
        let mut end: Option<Cause> = None;
        let ticks = setup.scenario.ticks;
        let mut k = 0;
        // Every message numbers a run's events by the state they came after: the last state
        // published (fofpidd's messages give the same number for the same event).
        let mut last_published = 0;
        let mut last_m = (Vector3::zeros(), Vector3::zeros());
        while k <= ticks {
            self.tick = k;
            for mut f in self.injected.drain(..) {
                // No start given: now.
                if f.at_s.is_nan() || f.at_s < 0.0 {
                    f.at_s = hw.t();
                }
                if !hw.faults.add(f) {
                    tracing::warn!(
                        "run {}: fault list full, {} dropped",
                        setup.run_id,
                        f.describe()
                    );
                }
            }
            last_m = hw.measure();
            let mut hw_flags = 0;
            if hw.measured() {
                hw_flags |= STATE_MEASURED;
            }
            if hw.fault_active() {
                hw_flags |= STATE_FAULT_ACTIVE;
            }
            if hw.dropout() && k < ticks {
                // A dropout: nothing published this period; the drives hold the last torque.
                hw.step(&held);
                // A dropout lasts its time on the wall clock, also in an as-fast-as-possible run.
                next_tick = if setup.sync == SyncMode::Free || setup.pace == Pace::Realtime {
                    next_tick + PERIOD_NS
                } else {
                    monotonic_ns() + PERIOD_NS
                };
                sleep_until_ns(next_tick);
                if k % 10 == 9 {
                    if let Some(cause) = self.interrupted(stop)? {
                        end = Some(cause);
                        break;
                    }
                }
                k += 1;
                continue;
            }
            let published = self.publish(&setup, &last_m, k, round_trip, hw_flags, Cause::None)?;
            last_published = k;
            if k == ticks {
                break;
            }
            match setup.sync {
                SyncMode::Lockstep => match self.await_torque(&setup, k, published, stop)? {
                    Answer::Torque(tau) => {
                        round_trip = monotonic_ns() - published;
                        held = Vector3::from(tau);
                        hw.step(&held);
                        if setup.pace == Pace::Realtime {
                            next_tick += PERIOD_NS;
                            sleep_until_ns(next_tick);
                        }
                        // Commands, lease and signals once a millisecond, between periods.
                        if monotonic_ns().saturating_sub(self.last_poll_ns) > PERIOD_NS {
                            if let Some(cause) = self.interrupted(stop)? {
                                end = Some(cause);
                                break;
                            }
                        }
                    }
                    Answer::End(cause) => {
                        end = Some(cause);
                        break;
                    }
                },
                SyncMode::Free => {
                    next_tick += PERIOD_NS;
                    sleep_until_ns(next_tick);
                    match self.latest_torque(setup.run_id)? {
                        Some(c) if c.status & STATUS_SAFE != 0 => {
                            let waited = torque.waited_ns();
                            self.engage(setup.run_id, k, Cause::DaemonSafe, last_fresh_ns, waited);
                        }
                        Some(c) => {
                            if c.answers_seq != k {
                                self.late += 1;
                            }
                            held = Vector3::from(c.tau);
                            have_torque = true;
                            last_fresh_ns = monotonic_ns();
                            torque.heard(last_fresh_ns);
                            if self.safe.take().is_some() {
                                tracing::info!(
                                    "run {}, state {k}: torques are back; safe action released",
                                    setup.run_id
                                );
                            }
                        }
                        None => {
                            if have_torque {
                                self.late += 1;
                            } else {
                                self.missing += 1;
                            }
                            torque.missed_tick(monotonic_ns(), PERIOD_NS);
                        }
                    }
                    if torque.expired().is_some() {
                        let waited = torque.waited_ns();
                        self.engage(setup.run_id, k, Cause::TorqueTimeout, last_fresh_ns, waited);
                    }
                    match self.safe {
                        Some(SafeAction::Brake) => {
                            hw.plant.hold();
                        }
                        Some(SafeAction::ZeroTorque) => {
                            hw.step_unpowered();
                        }
                        None => {
                            hw.step(&held);
                        }
                    }
                    if k % 10 == 9 {
                        if let Some(cause) = self.interrupted(stop)? {
                            end = Some(cause);
                            break;
                        }
                    }
                }
            }
            k += 1;
        }
        match end {
            None => {
                self.state = PlantState::Done;
                self.message = format!("run {} complete: {ticks} ticks", setup.run_id);
            }
            Some(cause) => {
                // A last message, flagged, numbered after the last state (so it is fresh to
                // the daemon): whoever still listens learns why.
                let k = last_published;
                let _ = self.publish(&setup, &last_m, k + 1, 0, STATE_ABORTED, cause);
                if !matches!(cause, Cause::TorqueTimeout | Cause::DaemonSafe) {
                    self.message = format!(
                        "run {} aborted at state {k}: {}",
                        setup.run_id,
                        cause.describe()
                    );
                }
                if self.fault.run_id != setup.run_id {
                    self.fault = FaultRecord {
                        cause: cause.to_wire(),
                        run_id: setup.run_id,
                        seq: k,
                        at_ns: monotonic_ns(),
                        ..Default::default()
                    };
                }
                if self.state == PlantState::Running {
                    self.state = PlantState::Done;
                }
                tracing::warn!(
                    run_id = setup.run_id,
                    cause = cause.as_str(),
                    state = k,
                    "{}",
                    self.message
                );
            }
        }
        self.lease = None;
        Ok(())
    }
}
