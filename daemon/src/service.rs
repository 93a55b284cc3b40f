//! The daemon's task wrapper: iceoryx2 ports, the lifecycle (unconfigured → idle → running →
//! idle, or fault) and the command server around the cycle. Each cycle is wait → read →
//! update → write: the trigger policy ([`crate::trigger`]) decides the wait, [`Cycle::update`]
//! is the pure update, and this module does the I/O.

use std::sync::atomic::{AtomicBool, Ordering};

use arm::PERIOD_NS;
use control::{ControlOptions, Controller, ControllerId};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shm_schema::*;
use timing::{sleep_until_ns, Clock, Monotonic};

use crate::cycle::{Cycle, Wake};
use crate::trigger::{StatePoller, TimerTrigger, Wait};
use crate::DaemonError;

/// How often an idle daemon looks for commands, ns.
pub const IDLE_POLL_NS: u64 = 5_000_000;
/// Largest Grünwald–Letnikov memory a `load` may ask for, samples.
pub const MAX_GL_MEMORY: u32 = control::operators::MAX_GL_MEMORY as u32;

/// Settings fixed at start-up.
#[derive(Clone, Copy, Debug)]
pub struct DaemonConfig {
    /// Trigger for free coupling; lockstep runs are always driven by each state.
    pub trigger: Trigger,
    /// Timer trigger: delay of the daemon's deadline after the plant's state publish, ns.
    pub phase_ns: u64,
    /// Waiting for a state: busy-poll this long after a cycle before sleeping, ns.
    pub spin_ns: u64,
    pub realtime: bool,
    pub max_gl_memory: u32,
}

/// The last state change, kept as data and formatted only when a status reply is built
/// (never in the cycle).
#[derive(Clone, Copy, Debug)]
enum Event {
    Started,
    Loaded(ControllerId),
    Running { run_id: u64 },
    Completed { run_id: u64 },
    Fault { seq: u64 },
    Stopped,
}

impl Event {
    fn describe(&self) -> String {
        match self {
            Event::Started => "started; no controller loaded".into(),
            Event::Loaded(id) => format!("loaded {id}"),
            Event::Running { run_id } => format!("running run {run_id}"),
            Event::Completed { run_id } => format!("run {run_id} complete"),
            Event::Fault { seq } => {
                format!(
                    "fault: joint state {seq} is not finite or beyond ±10 rad; torque set to zero"
                )
            }
            Event::Stopped => "stopped".into(),
        }
    }
}

pub struct Daemon {
    node: Node<ipc::Service>,
    state_sub: Subscriber<ipc::Service, JointState, ()>,
    torque_pub: Publisher<ipc::Service, TorqueCommand, ()>,
    telemetry_pub: Publisher<ipc::Service, Telemetry, ()>,
    server: Server<ipc::Service, DaemonRequest, (), DaemonReply, ()>,
    config: DaemonConfig,
    poller: StatePoller,
    state: DaemonState,
    cycle: Option<Cycle>,
    /// The current run's timer (free coupling with the timer trigger), else `None`.
    timer: Option<TimerTrigger>,
    /// The state the last cycle used (the timer trigger re-uses it when no new one came).
    last_state: Option<JointState>,
    /// Cycles run since the process started (the `Cycle` restarts its own count on `load`).
    cycles_before: u64,
    shutdown: bool,
    event: Event,
}

impl Daemon {
    pub fn new(names: &Names, config: DaemonConfig) -> Result<Self, DaemonError> {
        let node = node(&format!("fofpidd-{}", names.namespace))?;
        Ok(Daemon {
            // The server first: a second daemon in the namespace is refused here.
            server: daemon_server(&node, names)?,
            state_sub: joint_state_subscriber(&node, names)?,
            torque_pub: torque_publisher(&node, names)?,
            telemetry_pub: telemetry_publisher(&node, names)?,
            node,
            poller: StatePoller::new(config.spin_ns),
            config,
            state: DaemonState::Unconfigured,
            cycle: None,
            timer: None,
            last_state: None,
            cycles_before: 0,
            shutdown: false,
            event: Event::Started,
        })
    }

    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// Serves until `stop` is set or a `shutdown` command arrives.
    pub fn serve(&mut self, stop: &AtomicBool) -> Result<(), DaemonError> {
        while !stop.load(Ordering::Relaxed) && !self.shutdown {
            self.poll_commands()?;
            if self.state == DaemonState::Running {
                self.run_for(PERIOD_NS, stop)?;
            } else {
                sleep_until_ns(Monotonic.now_ns() + IDLE_POLL_NS);
            }
        }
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

    fn reply(&self, ok: bool, msg: &str) -> DaemonReply {
        let mut r = DaemonReply {
            ok: ok as u32,
            state: self.state.to_wire(),
            trigger: self.config.trigger.to_wire(),
            realtime: self.config.realtime as u32,
            ..Default::default()
        };
        if let Some(c) = &self.cycle {
            r.controller = c.controller().id().to_wire();
            r.run_id = c.run_id();
            r.cycles = self.cycles_before + c.cycles();
            r.overruns = c.overruns();
            r.timing = c.summaries();
        }
        let text = if msg.is_empty() {
            self.event.describe()
        } else {
            msg.to_string()
        };
        set_message(&mut r.message, &text);
        r
    }

    fn handle(&mut self, req: &DaemonRequest) -> DaemonReply {
        if req.protocol != PROTOCOL_VERSION {
            return self.reply(
                false,
                &format!(
                    "protocol mismatch: request is v{}, fofpidd speaks v{PROTOCOL_VERSION}",
                    req.protocol
                ),
            );
        }
        let kind = match req.kind() {
            Ok(k) => k,
            Err(e) => return self.reply(false, &e.to_string()),
        };
        match kind {
            DaemonCommand::Status => self.reply(true, ""),
            DaemonCommand::Load => {
                if self.state == DaemonState::Running {
                    return self.reply(
                        false,
                        "a run is in progress: stop it (`fofpidctl stop`) before loading another controller",
                    );
                }
                match req.decode_load(self.config.max_gl_memory) {
                    Ok((gains, options)) => self.load(&gains.gains, options),
                    Err(e) => self.reply(false, &e.to_string()),
                }
            }
            DaemonCommand::Start => {
                let sync = match req.sync() {
                    Ok(s) => s,
                    Err(e) => return self.reply(false, &e.to_string()),
                };
                match (self.state, self.cycle.as_mut()) {
                    (DaemonState::Running, _) => self.reply(false, "a run is already in progress"),
                    (_, None) => self.reply(false, "no controller loaded: send LOAD first"),
                    (_, Some(c)) => {
                        c.start(req.run_id);
                        // Drop states of earlier runs still in the buffer.
                        while let Ok(Some(_)) = self.state_sub.receive() {}
                        let timer = sync == SyncMode::Free && self.config.trigger == Trigger::Timer;
                        self.timer = timer.then(|| TimerTrigger::new(self.config.phase_ns));
                        self.last_state = None;
                        self.state = DaemonState::Running;
                        self.event = Event::Running { run_id: req.run_id };
                        self.reply(true, "")
                    }
                }
            }
            DaemonCommand::Stop => {
                if self.cycle.is_some() {
                    self.state = DaemonState::Idle;
                }
                self.event = Event::Stopped;
                self.reply(true, "")
            }
            DaemonCommand::Shutdown => {
                self.shutdown = true;
                self.reply(true, "shutting down")
            }
        }
    }

    fn load(&mut self, gains: &control::Gains, options: ControlOptions) -> DaemonReply {
        let ctrl = Controller::new(gains, arm::TS, options);
        let id = ctrl.id();
        self.cycles_before += self.cycle.as_ref().map_or(0, Cycle::cycles);
        self.cycle = Some(Cycle::new(ctrl));
        self.state = DaemonState::Idle;
        self.event = Event::Loaded(id);
        self.reply(true, "")
    }

    fn run_id(&self) -> u64 {
        self.cycle.as_ref().map_or(0, Cycle::run_id)
    }

    /// Newest state of the current run in the buffer, if any.
    #[inline]
    fn latest_state(&self) -> Result<Option<JointState>, DaemonError> {
        let run_id = self.run_id();
        let mut latest = None;
        while let Some(s) = self
            .state_sub
            .receive()
            .map_err(|error| TransportError::Receive {
                what: "joint state",
                error,
            })?
        {
            if s.run_id == run_id {
                latest = Some(*s.payload());
            }
        }
        Ok(latest)
    }

    /// Waits for a new state of the run, spinning only within the poller's bounds; `None`
    /// when `until` passes first.
    fn wait_for_state(&self, until: u64) -> Result<Option<(JointState, Wake)>, DaemonError> {
        let clock = Monotonic;
        let spin_until = clock.now_ns() + self.config.spin_ns;
        // States come once a period: expect the next one a period after the last.
        let expected = self.last_state.map(|s| s.publish_ns + PERIOD_NS);
        loop {
            if let Some(s) = self.latest_state()? {
                let now = clock.now_ns();
                let wake = Wake {
                    read_ns: now,
                    latency_ns: now as i64 - s.publish_ns as i64,
                };
                return Ok(Some((s, wake)));
            }
            let now = clock.now_ns();
            if now >= until {
                return Ok(None);
            }
            match self.poller.wait(now, spin_until, expected) {
                Wait::Spin => std::hint::spin_loop(),
                Wait::SleepUntil(t) => sleep_until_ns(t),
            }
        }
    }

    /// Runs cycles for about `budget_ns`, then returns so commands are served.
    fn run_for(&mut self, budget_ns: u64, stop: &AtomicBool) -> Result<(), DaemonError> {
        let clock = Monotonic;
        let until = clock.now_ns() + budget_ns;
        while self.state == DaemonState::Running && !stop.load(Ordering::Relaxed) {
            // Wait, and read.
            let got = match self.timer.and_then(|t| t.deadline()) {
                Some(deadline) => {
                    sleep_until_ns(deadline);
                    let woke = clock.now_ns();
                    // No new state since the last cycle: a stale cycle on the last one.
                    self.latest_state()?.or(self.last_state).map(|s| {
                        let wake = Wake {
                            read_ns: woke,
                            latency_ns: woke as i64 - deadline as i64,
                        };
                        (s, wake)
                    })
                }
                None => self.wait_for_state(until)?,
            };
            let Some((s, wake)) = got else {
                return Ok(());
            };
            // Update, and write.
            self.cycle_once(&s, wake, &clock)?;
            let now = clock.now_ns();
            if let Some(timer) = self.timer.as_mut() {
                if timer.deadline().is_none() {
                    timer.arm(s.publish_ns);
                } else {
                    let missed = timer.advance(now);
                    if let Some(c) = self.cycle.as_mut() {
                        c.add_overruns(missed);
                    }
                }
            }
            if now >= until {
                return Ok(());
            }
        }
        Ok(())
    }

    #[inline]
    fn cycle_once(
        &mut self,
        s: &JointState,
        wake: Wake,
        clock: &impl Clock,
    ) -> Result<(), DaemonError> {
        let Some(cycle) = self.cycle.as_mut() else {
            return Ok(());
        };
        self.last_state = Some(*s);
        let out = cycle.update(s, wake, clock);
        if let Some(mut cmd) = out.torque {
            cmd.publish_ns = clock.now_ns();
            self.torque_pub
                .send_copy(cmd)
                .map_err(|error| TransportError::Send {
                    what: "torque",
                    error,
                })?;
        }
        self.telemetry_pub
            .send_copy(out.telemetry)
            .map_err(|error| TransportError::Send {
                what: "telemetry",
                error,
            })?;
        if out.bad_state {
            self.state = DaemonState::Fault;
            self.event = Event::Fault { seq: s.seq };
        } else if out.telemetry.flags & TELEMETRY_FINAL != 0 {
            self.state = DaemonState::Idle;
            self.event = Event::Completed { run_id: s.run_id };
        }
        Ok(())
    }
}
