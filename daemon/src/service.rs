//! The daemon's task wrapper: iceoryx2 ports, the trigger (timer or state), the lifecycle
//! (unconfigured → idle → running → idle, or fault) and the command server. The control math
//! lives in [`crate::cycle`]; this module does the I/O around it.

use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shm_schema::clock::{monotonic_ns, sleep_until_ns};
use shm_schema::*;

use crate::controller::{ControlOptions, Controller};
use crate::cycle::{Cycle, CycleClock};
use crate::gains::GainSet;
use crate::operators::FractionalMethod;
use crate::structures::ControllerId;

/// Control period, ns.
pub const PERIOD_NS: u64 = 1_000_000;
/// State trigger: start spinning this long before the next state is expected, ns.
const ARRIVAL_LEAD_NS: u64 = 60_000;
/// State trigger: keep spinning this long after the expected arrival, ns.
const ARRIVAL_WINDOW_NS: u64 = 150_000;
/// How often an idle daemon looks for commands, ns.
pub const IDLE_POLL_NS: u64 = 5_000_000;

/// Settings fixed at start-up.
#[derive(Clone, Copy, Debug)]
pub struct DaemonConfig {
    /// Trigger for free coupling; lockstep runs are always driven by each state.
    pub trigger: Trigger,
    /// Timer trigger: delay of the daemon's deadline after the plant's state publish, ns.
    pub phase_ns: u64,
    /// State trigger: busy-poll this long before sleeping between polls, ns.
    pub spin_ns: u64,
    pub realtime: bool,
}

pub struct Daemon {
    node: Node<ipc::Service>,
    state_sub: Subscriber<ipc::Service, JointState, ()>,
    torque_pub: Publisher<ipc::Service, TorqueCommand, ()>,
    telemetry_pub: Publisher<ipc::Service, Telemetry, ()>,
    server: Server<ipc::Service, DaemonRequest, (), DaemonReply, ()>,
    config: DaemonConfig,
    state: DaemonState,
    cycle: Option<Cycle>,
    sync: SyncMode,
    next_deadline: Option<u64>,
    /// The state the last cycle used (timer trigger re-uses it when no new one came).
    last_state: Option<JointState>,
    /// Cycles run since the process started (the `Cycle` restarts its own count on `LOAD`).
    cycles_before: u64,
    shutdown: bool,
    /// The last state change, formatted only when a status reply is built (never in the cycle).
    event: Event,
}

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

impl Daemon {
    pub fn new(names: &Names, config: DaemonConfig) -> Result<Self, String> {
        let node = node(&format!("fofpidd-{}", names.namespace))?;
        Ok(Daemon {
            state_sub: joint_state_subscriber(&node, names)?,
            torque_pub: torque_publisher(&node, names)?,
            telemetry_pub: telemetry_publisher(&node, names)?,
            server: daemon_server(&node, names)?,
            node,
            config,
            state: DaemonState::Unconfigured,
            cycle: None,
            sync: SyncMode::Lockstep,
            next_deadline: None,
            last_state: None,
            cycles_before: 0,
            shutdown: false,
            event: Event::Started,
        })
    }

    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// Serves until `stop` is set or a `SHUTDOWN` command arrives.
    pub fn serve(&mut self, stop: &AtomicBool) -> Result<(), String> {
        while !stop.load(Ordering::Relaxed) && !self.shutdown {
            self.poll_commands()?;
            if self.state == DaemonState::Running {
                self.run_for(PERIOD_NS, stop)?;
            } else {
                sleep_until_ns(monotonic_ns() + IDLE_POLL_NS);
            }
        }
        Ok(())
    }

    fn poll_commands(&mut self) -> Result<(), String> {
        while let Some(req) = self
            .server
            .receive()
            .map_err(|e| format!("command server: {e:?}"))?
        {
            let reply = self.handle(req.payload());
            req.send_copy(reply)
                .map_err(|e| format!("command reply: {e:?}"))?;
        }
        Ok(())
    }

    fn reply(&self, ok: bool, msg: &str) -> DaemonReply {
        let mut r = DaemonReply {
            ok: ok as u32,
            state: self.state as u32,
            trigger: self.config.trigger as u32,
            realtime: self.config.realtime as u32,
            ..Default::default()
        };
        if let Some(c) = &self.cycle {
            r.controller = c.controller().id().code();
            r.run_id = c.run_id();
            r.cycles = self.cycles_before + c.cycles;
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
        match req.kind {
            daemon_cmd::STATUS => self.reply(true, ""),
            daemon_cmd::LOAD => {
                if self.state == DaemonState::Running {
                    return self.reply(false, "a run is in progress: stop it before loading another controller");
                }
                match load(req) {
                    Ok(ctrl) => {
                        let id = ctrl.id();
                        self.cycles_before += self.cycle.as_ref().map_or(0, |c| c.cycles);
                        self.cycle = Some(Cycle::new(ctrl));
                        self.state = DaemonState::Idle;
                        self.event = Event::Loaded(id);
                        self.reply(true, "")
                    }
                    Err(e) => self.reply(false, &e),
                }
            }
            daemon_cmd::START => {
                let Some(sync) = SyncMode::from_u32(req.sync) else {
                    return self.reply(false, "sync must be 0 (lockstep) or 1 (free)");
                };
                match (self.state, self.cycle.as_mut()) {
                    (DaemonState::Running, _) => self.reply(false, "a run is already in progress"),
                    (_, None) => self.reply(false, "no controller loaded: send LOAD first"),
                    (_, Some(c)) => {
                        c.start(req.run_id);
                        // Drop states of earlier runs still in the buffer.
                        while let Ok(Some(_)) = self.state_sub.receive() {}
                        self.sync = sync;
                        self.next_deadline = None;
                        self.last_state = None;
                        self.state = DaemonState::Running;
                        self.event = Event::Running { run_id: req.run_id };
                        self.reply(true, "")
                    }
                }
            }
            daemon_cmd::STOP => {
                if self.cycle.is_some() {
                    self.state = DaemonState::Idle;
                }
                self.event = Event::Stopped;
                self.reply(true, "")
            }
            daemon_cmd::SHUTDOWN => {
                self.shutdown = true;
                self.reply(true, "shutting down")
            }
            other => self.reply(false, &format!("unknown command kind {other}; valid: 0 status, 1 load, 2 start, 3 stop, 4 shutdown")),
        }
    }

    /// Newest state of the current run in the buffer, if any.
    #[inline]
    fn latest_state(&self, run_id: u64) -> Result<Option<JointState>, String> {
        let mut latest = None;
        while let Some(s) = self
            .state_sub
            .receive()
            .map_err(|e| format!("joint state: {e:?}"))?
        {
            if s.run_id == run_id {
                latest = Some(*s.payload());
            }
        }
        Ok(latest)
    }

    /// Runs cycles for about `budget_ns`, then returns so commands are served.
    fn run_for(&mut self, budget_ns: u64, stop: &AtomicBool) -> Result<(), String> {
        let until = monotonic_ns() + budget_ns;
        let timer = self.sync == SyncMode::Free && self.config.trigger == Trigger::Timer;
        while self.state == DaemonState::Running && !stop.load(Ordering::Relaxed) {
            match (timer, self.next_deadline) {
                (true, Some(deadline)) => {
                    sleep_until_ns(deadline);
                    let woke = monotonic_ns();
                    let run_id = self.cycle.as_ref().map_or(0, Cycle::run_id);
                    let mut next = deadline + PERIOD_NS;
                    // No new state since the last cycle: a stale cycle on the last one.
                    if let Some(s) = self.latest_state(run_id)?.or(self.last_state) {
                        self.cycle_once(&s, woke, woke as i64 - deadline as i64)?;
                    }
                    let now = monotonic_ns();
                    if now > next {
                        // Late: skip the missed ticks instead of bursting to catch up.
                        let missed = (now - next) / PERIOD_NS + 1;
                        next += missed * PERIOD_NS;
                        if let Some(c) = self.cycle.as_mut() {
                            c.add_overruns(missed);
                        }
                    }
                    self.next_deadline = Some(next);
                    if now >= until {
                        return Ok(());
                    }
                }
                _ => {
                    // State trigger (and the first state of a timer-triggered run).
                    let run_id = self.cycle.as_ref().map_or(0, Cycle::run_id);
                    let spin_until = monotonic_ns() + self.config.spin_ns;
                    // States come once a period (paced plant): spin in a short window around
                    // the expected arrival instead of sleep-polling through it.
                    let expected = self.last_state.map(|s| s.publish_ns + PERIOD_NS);
                    loop {
                        if let Some(s) = self.latest_state(run_id)? {
                            let now = monotonic_ns();
                            self.cycle_once(&s, now, now as i64 - s.publish_ns as i64)?;
                            if timer {
                                self.next_deadline =
                                    Some(s.publish_ns + self.config.phase_ns + PERIOD_NS);
                            }
                            break;
                        }
                        let now = monotonic_ns();
                        if now >= until {
                            return Ok(());
                        }
                        let window = expected.is_some_and(|e| {
                            now + ARRIVAL_LEAD_NS >= e && now <= e + ARRIVAL_WINDOW_NS
                        });
                        if now < spin_until || window {
                            std::hint::spin_loop();
                        } else {
                            // Bounded spinning: a SCHED_FIFO thread must not spin unbounded.
                            // Sleep to the window's start if it is near, else poll every 20 µs.
                            let next = match expected {
                                Some(e) if e > now + ARRIVAL_LEAD_NS => {
                                    (e - ARRIVAL_LEAD_NS).min(now + 250_000)
                                }
                                _ => now + 20_000,
                            };
                            sleep_until_ns(next);
                        }
                    }
                    if monotonic_ns() >= until {
                        return Ok(());
                    }
                }
            }
        }
        Ok(())
    }

    #[inline]
    fn cycle_once(
        &mut self,
        s: &JointState,
        read_ns: u64,
        wake_latency_ns: i64,
    ) -> Result<(), String> {
        let Some(cycle) = self.cycle.as_mut() else {
            return Ok(());
        };
        self.last_state = Some(*s);
        let out = cycle.update(
            s,
            CycleClock {
                read_ns,
                wake_latency_ns,
            },
        );
        if let Some(mut cmd) = out.torque {
            cmd.publish_ns = monotonic_ns();
            self.torque_pub
                .send_copy(cmd)
                .map_err(|e| format!("torque publish: {e:?}"))?;
        }
        self.telemetry_pub
            .send_copy(out.telemetry)
            .map_err(|e| format!("telemetry publish: {e:?}"))?;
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

/// Builds the controller a `LOAD` asks for, validating every field.
fn load(req: &DaemonRequest) -> Result<Controller, String> {
    let id = ControllerId::from_code(req.controller).ok_or_else(|| {
        format!(
            "controller code {} unknown; valid 0..{}",
            req.controller,
            ControllerId::ALL.len() - 1
        )
    })?;
    let n = id.param_names().len();
    let gains = GainSet::from_values(
        id,
        [&req.gains[0][..n], &req.gains[1][..n], &req.gains[2][..n]],
    )
    .map_err(|e| e.to_string())?;
    let method = match req.method {
        method::OUSTALOUP => FractionalMethod::Oustaloup,
        method::GRUNWALD_LETNIKOV if req.gl_memory >= 1 => FractionalMethod::GrunwaldLetnikov {
            memory: req.gl_memory as usize,
        },
        method::GRUNWALD_LETNIKOV => return Err("Grünwald–Letnikov needs gl_memory >= 1".into()),
        m => {
            return Err(format!(
                "method {m} unknown; valid: 0 oustaloup, 1 grunwald-letnikov"
            ))
        }
    };
    Ok(Controller::new(
        &gains,
        plant_sim::TS,
        ControlOptions {
            method,
            feedforward: req.feedforward != 0,
        },
    ))
}
