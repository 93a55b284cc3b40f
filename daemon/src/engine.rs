//! The cycle thread: the 1 kHz loop with its ports, at real-time priority. Each cycle is
//! wait → read → update → write: the trigger policy ([`crate::trigger`]) decides the wait,
//! [`Cycle::update`] is the pure update, and this module reads and writes the ports, keeps the
//! state deadline and takes the safe action (zero torque, flagged) when a run must end.
//!
//! It never allocates, locks, blocks on I/O or formats: commands come through a wait-free ring,
//! and everything it has to say (acks, run ends, timing records) goes out through rings to the
//! supervisor, which logs and answers.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use arm::PERIOD_NS;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use shm_schema::*;
use timing::{sleep_until_ns, Clock, Monotonic};

use crate::cycle::{Cycle, CycleRecord, Wake};
use crate::messages::{FromCycle, Refusal, Shared, ToCycle};
use crate::trigger::{StatePoller, StateWatch, TimerTrigger, Wait};
use crate::DaemonError;

/// How often the loop looks for commands when no run is in progress, ns.
pub const IDLE_POLL_NS: u64 = 1_000_000;

/// The loop's settings.
#[derive(Clone, Copy, Debug)]
pub struct EngineConfig {
    pub trigger: Trigger,
    pub phase_ns: u64,
    pub spin_ns: u64,
    /// No fresh state for this long (periods) during a run → fault.
    pub state_periods: u64,
    /// The first state of a run must come within this, ns.
    pub first_state_ns: u64,
}

/// The ports, created on the cycle thread (iceoryx2 ports stay on the thread that made them).
pub struct Ports {
    _node: Node<ipc::Service>,
    state_sub: Subscriber<ipc::Service, JointState, ()>,
    torque_pub: Publisher<ipc::Service, TorqueCommand, ()>,
    telemetry_pub: Publisher<ipc::Service, Telemetry, ()>,
}

impl Ports {
    pub fn open(names: &Names) -> Result<Self, DaemonError> {
        let node = node(&names.daemon_cycle_node())?;
        Ok(Ports {
            state_sub: joint_state_subscriber(&node, names)?,
            torque_pub: torque_publisher(&node, names)?,
            telemetry_pub: telemetry_publisher(&node, names)?,
            _node: node,
        })
    }

    /// Makes the connections to every port that appeared since the last call.
    fn connect(&self) {
        let _ = self.torque_pub.update_connections();
        let _ = self.telemetry_pub.update_connections();
        let _ = self.state_sub.update_connections();
    }
}

/// The rings to and from the supervisor.
pub struct Links {
    pub inbox: rtrb::Consumer<ToCycle>,
    pub outbox: rtrb::Producer<FromCycle>,
    pub records: rtrb::Producer<CycleRecord>,
    /// Each telemetry sample again, for the supervisor to relay to the watchers: a push into
    /// a preallocated ring is all the cycle does for them (no connection set-up when a
    /// watcher attaches, whatever their number). A full ring drops the sample (a gap the
    /// watchers see in `seq`).
    pub watch: rtrb::Producer<Telemetry>,
    /// Each torque command again, for the same relay.
    pub watch_torque: rtrb::Producer<TorqueCommand>,
    pub shared: Arc<Shared>,
}

struct Run {
    id: u64,
    timer: Option<TimerTrigger>,
    watch: StateWatch,
    /// The state the last cycle used (the timer trigger re-uses it when no new one came).
    last_state: Option<JointState>,
    /// The plant's last state when it aborted the run (its aborted message, numbered one
    /// above): the run ended there, whether this loop read that state or not.
    plant_ended_at: Option<u64>,
}

/// Why a slice of cycles returned.
enum Slice {
    /// The time budget is used up; the run goes on.
    Budget,
    /// The run must end with this cause; `said` when its last cycle already sent the safe
    /// torque and the closing sample (a completed run, or a fault the update caught).
    End {
        cause: Cause,
        fault: bool,
        said: bool,
    },
}

pub struct Engine {
    ports: Ports,
    links: Links,
    cfg: EngineConfig,
    poller: StatePoller,
    cycle: Option<Box<Cycle>>,
    run: Option<Run>,
    clock: Monotonic,
}

impl Engine {
    pub fn new(ports: Ports, links: Links, cfg: EngineConfig) -> Self {
        Engine {
            poller: StatePoller::new(cfg.spin_ns),
            ports,
            links,
            cfg,
            cycle: None,
            run: None,
            clock: Monotonic,
        }
    }

    fn tell(&mut self, m: FromCycle) {
        // The ring is sized for every message a burst of commands can cause; a full ring
        // means the supervisor is gone, and there is nobody left to tell.
        let _ = self.links.outbox.push(m);
    }

    /// The loop: commands between cycles, cycles while a run is in progress.
    pub fn run(mut self) {
        loop {
            self.links.shared.heartbeat.fetch_add(1, Ordering::Relaxed);
            while let Ok(cmd) = self.links.inbox.pop() {
                if let ToCycle::Shutdown { cause } = cmd {
                    self.end_run(cause, false);
                    self.tell(FromCycle::Stopped);
                    return;
                }
                self.command(cmd);
            }
            if self.run.is_some() {
                if self.run_for(PERIOD_NS).is_err() {
                    // A port failed: the run cannot go on; the plant's own deadline takes
                    // over if even the safe torque cannot be sent.
                    self.end_run(Cause::DaemonSafe, true);
                }
            } else {
                sleep_until_ns(self.clock.now_ns() + IDLE_POLL_NS);
            }
        }
    }

    fn command(&mut self, cmd: ToCycle) {
        match cmd {
            ToCycle::Load(new) => {
                if self.run.is_some() {
                    self.tell(FromCycle::Retired(new));
                    self.tell(FromCycle::Done(Err(Refusal::RunInProgress)));
                    return;
                }
                let id = new.controller().id();
                if let Some(old) = self.cycle.replace(new) {
                    self.tell(FromCycle::Retired(old));
                }
                let sh = &self.links.shared;
                sh.controller.store(id.code(), Ordering::Relaxed);
                sh.fallback_active.store(0, Ordering::Relaxed);
                sh.set_state(DaemonState::Idle);
                self.tell(FromCycle::Done(Ok(())));
            }
            ToCycle::Start { run_id, sync } => {
                if self.run.is_some() {
                    return self.tell(FromCycle::Done(Err(Refusal::RunInProgress)));
                }
                let Some(c) = self.cycle.as_mut() else {
                    return self.tell(FromCycle::Done(Err(Refusal::NoController)));
                };
                c.start(run_id);
                // Drop states of earlier runs still in the buffer.
                while let Ok(Some(_)) = self.ports.state_sub.receive() {}
                // Connect to the ports that appeared since the last run (the run's client's
                // telemetry subscriber above all) before the run's clock starts: otherwise
                // the first cycle's publish does it, milliseconds late.
                self.ports.connect();
                let timer = sync == SyncMode::Free && self.cfg.trigger == Trigger::Timer;
                self.run = Some(Run {
                    id: run_id,
                    timer: timer.then(|| TimerTrigger::new(self.cfg.phase_ns)),
                    watch: StateWatch::new(
                        self.cfg.state_periods * PERIOD_NS,
                        self.cfg.first_state_ns,
                    ),
                    last_state: None,
                    plant_ended_at: None,
                });
                let sh = &self.links.shared;
                sh.run_id.store(run_id, Ordering::Relaxed);
                sh.sync.store(sync.to_wire(), Ordering::Relaxed);
                sh.overruns.store(0, Ordering::Relaxed);
                sh.set_state(DaemonState::Running);
                self.tell(FromCycle::Done(Ok(())));
            }
            ToCycle::Stop { cause } => {
                self.end_run(cause, false);
                if self.cycle.is_some() {
                    self.links.shared.set_state(DaemonState::Idle);
                }
                self.tell(FromCycle::Done(Ok(())));
            }
            ToCycle::Switch(next) => self.stage(next, self.run.is_some()),
            ToCycle::PoisonOutput => match self.cycle.as_mut().filter(|_| self.run.is_some()) {
                Some(c) => {
                    c.poison_next_output();
                    self.tell(FromCycle::Done(Ok(())));
                }
                None => self.tell(FromCycle::Done(Err(Refusal::NoRun))),
            },
            ToCycle::Stall { ms } => {
                self.tell(FromCycle::Done(Ok(())));
                sleep_until_ns(self.clock.now_ns() + ms * 1_000_000);
            }
            ToCycle::Shutdown { .. } => {}
        }
    }

    /// Ends the run in progress with `cause`: the safe torque (zero, flagged) to the plant, a
    /// closing telemetry sample, then [`Engine::close_run`].
    fn end_run(&mut self, cause: Cause, fault: bool) {
        let (Some(run), Some(cycle)) = (self.run.as_ref(), self.cycle.as_mut()) else {
            self.run = None;
            return;
        };
        let last = run.last_state.unwrap_or(JointState {
            run_id: run.id,
            ..Default::default()
        });
        let mut cmd = cycle.safe_torque(last.seq, cause);
        cmd.publish_ns = self.clock.now_ns();
        // Best effort: if even these cannot be sent, the plant's own deadline takes over.
        let _ = self.ports.torque_pub.send_copy(cmd);
        let _ = self.links.watch_torque.push(cmd);
        let flag = if fault {
            TELEMETRY_FAULT
        } else {
            TELEMETRY_ABORTED
        };
        let mut closing = cycle.closing_sample(&last, flag, cause);
        closing.publish_ns = self.clock.now_ns();
        let _ = self.ports.telemetry_pub.send_copy(closing);
        let _ = self.links.watch.push(closing);
        self.close_run(cause, fault);
    }

    /// Stages a switch in the cycle (refused unless `running`).
    fn stage(&mut self, next: crate::cycle::Staged, running: bool) {
        let Some(c) = self.cycle.as_mut().filter(|_| running) else {
            self.tell(FromCycle::RetiredController(next.controller));
            return self.tell(FromCycle::Done(Err(Refusal::NoRun)));
        };
        if let Some(old) = c.stage(next) {
            self.tell(FromCycle::RetiredController(old.controller));
        }
        self.tell(FromCycle::Done(Ok(())));
    }

    /// Hands the controllers the cycle no longer uses to the supervisor, to be freed there.
    fn send_retired(&mut self) {
        while let Some(c) = self.cycle.as_mut().and_then(|c| c.take_retired()) {
            self.tell(FromCycle::RetiredController(c));
        }
    }

    /// Records how the run ended, sets `fault` or `idle`, and tells the supervisor.
    fn close_run(&mut self, cause: Cause, fault: bool) {
        let Some(run) = self.run.take() else {
            return;
        };
        if let Some(c) = self.cycle.as_mut() {
            c.abandon_switch();
        }
        self.send_retired();
        let (joint, value) = match cause {
            Cause::BadState | Cause::BadOutput => {
                self.cycle.as_ref().map_or((0, 0.0), |c| c.fault_detail())
            }
            _ => (0, 0.0),
        };
        let record = FaultRecord {
            cause: cause.to_wire(),
            joint,
            value,
            run_id: run.id,
            seq: run
                .plant_ended_at
                .or(run.last_state.map(|s| s.seq))
                .unwrap_or(0),
            at_ns: self.clock.now_ns(),
            last_ok_ns: run.watch.last_fresh_ns(),
            waited_ns: run.watch.waited_ns(),
            ..Default::default()
        };
        self.links.shared.set_state(if fault {
            DaemonState::Fault
        } else {
            DaemonState::Idle
        });
        self.tell(FromCycle::RunEnded {
            run_id: run.id,
            fault,
            record,
        });
    }

    /// Newest state of the current run in the buffer, if any.
    #[inline]
    fn latest_state(&self, run_id: u64) -> Result<Option<JointState>, DaemonError> {
        let mut latest = None;
        while let Some(s) =
            self.ports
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

    /// The wait of every cycle, both triggers: the state this cycle runs on and when it was
    /// read, or `None` when `until` passes first or the state deadline expires (then
    /// `run.watch` says so). Freshness is decided here, once, and the watch kept here.
    ///
    /// - Timer (free coupling, armed): sleeps to the tick's deadline and looks once; with no
    ///   fresh state the cycle runs stale on the last one, and the tick counts one period.
    /// - State (lockstep, or before the timer is armed): looks until a fresh state comes,
    ///   spinning only within the poller's bounds.
    fn wait(&self, run: &mut Run, until: u64) -> Result<Option<(JointState, Wake)>, DaemonError> {
        let clock = self.clock;
        let tick = run.timer.and_then(|t| t.deadline());
        if let Some(deadline) = tick {
            sleep_until_ns(deadline);
        }
        let spin_until = clock.now_ns() + self.cfg.spin_ns;
        // States come once a period: expect the next one a period after the last.
        let expected = run.last_state.map(|s| s.publish_ns + PERIOD_NS);
        loop {
            let now = clock.now_ns();
            let fresh = self
                .latest_state(run.id)?
                .filter(|s| run.watch.is_fresh(s.seq));
            // The wake-up's latency: from the tick's deadline, or from the state's publish.
            let wake = |s: &JointState| Wake {
                read_ns: now,
                latency_ns: now as i64 - tick.unwrap_or(s.publish_ns) as i64,
            };
            if let Some(s) = fresh {
                run.watch.fresh(s.seq, s.publish_ns, now);
                return Ok(Some((s, wake(&s))));
            }
            if tick.is_some() {
                run.watch.stale_tick(now);
                return Ok(run.last_state.map(|s| (s, wake(&s))));
            }
            run.watch.observe(now);
            if now >= until || run.watch.expired().is_some() {
                return Ok(None);
            }
            match self.poller.wait(now, spin_until, expected) {
                Wait::Spin => std::hint::spin_loop(),
                Wait::SleepUntil(t) => sleep_until_ns(t),
            }
        }
    }

    /// Runs cycles for about `budget_ns`, then returns so commands are looked at.
    fn run_for(&mut self, budget_ns: u64) -> Result<(), DaemonError> {
        let until = self.clock.now_ns() + budget_ns;
        let Some(mut run) = self.run.take() else {
            return Ok(());
        };
        let slice = self.run_slice(&mut run, until);
        self.run = Some(run);
        match slice? {
            Slice::Budget => {}
            Slice::End { cause, fault, said } => {
                if said {
                    self.close_run(cause, fault);
                } else {
                    self.end_run(cause, fault);
                }
            }
        }
        Ok(())
    }

    fn run_slice(&mut self, run: &mut Run, until: u64) -> Result<Slice, DaemonError> {
        let clock = self.clock;
        loop {
            // Wait, and read.
            let got = self.wait(run, until)?;
            if let Some(cause) = run.watch.expired() {
                return Ok(Slice::End {
                    cause,
                    fault: true,
                    said: false,
                });
            }
            let Some((s, wake)) = got else {
                return Ok(Slice::Budget);
            };
            // The plant's aborted message comes after its last state, numbered one above it:
            // the run ends at that state, the number plant-sim's own messages give.
            if s.flags & STATE_ABORTED != 0 {
                run.plant_ended_at = Some(s.seq.saturating_sub(1));
                return Ok(Slice::End {
                    cause: Cause::PlantAborted,
                    fault: false,
                    said: false,
                });
            }
            run.last_state = Some(s);
            // A switch that came while this cycle waited is staged now, so it is due at this
            // very state (a ring's peek and pop: no allocation, no lock).
            if matches!(self.links.inbox.peek(), Ok(ToCycle::Switch(_))) {
                if let Ok(ToCycle::Switch(next)) = self.links.inbox.pop() {
                    self.stage(next, true);
                }
            }
            // Update, and write.
            let Some(cycle) = self.cycle.as_mut() else {
                return Ok(Slice::Budget);
            };
            let mut out = cycle.update(&s, wake, &clock);
            let overruns = cycle.overruns();
            let switch = out.switched.then(|| cycle.last_switch());
            let fallback = out.fallback.map(|cause| {
                let (joint, value) = cycle.fault_detail();
                FaultRecord {
                    cause: cause.to_wire(),
                    joint,
                    value,
                    run_id: run.id,
                    seq: s.seq,
                    at_ns: wake.read_ns,
                    fallback: 1,
                    ..Default::default()
                }
            });
            if out.fault.is_some() {
                out.telemetry.flags |= TELEMETRY_FAULT;
            }
            if let Some(mut cmd) = out.torque {
                cmd.publish_ns = clock.now_ns();
                self.send_torque(cmd)?;
            }
            self.send_telemetry(out.telemetry)?;
            let _ = self.links.records.push(out.record);
            if let Some(record) = switch {
                self.links
                    .shared
                    .controller
                    .store(record.to, Ordering::Relaxed);
                self.tell(FromCycle::Switched(record));
            }
            if let Some(record) = fallback {
                let sh = &self.links.shared;
                sh.fallback_active.store(1, Ordering::Relaxed);
                if let Some(c) = self.cycle.as_ref() {
                    sh.controller
                        .store(c.controller().id().code(), Ordering::Relaxed);
                }
                self.tell(FromCycle::Fallback(record));
            }
            self.send_retired();
            self.links.shared.cycles.fetch_add(1, Ordering::Relaxed);
            if let Some(cause) = out.fault {
                return Ok(Slice::End {
                    cause,
                    fault: true,
                    said: true,
                });
            }
            if out.telemetry.flags & TELEMETRY_FINAL != 0 {
                return Ok(Slice::End {
                    cause: Cause::None,
                    fault: false,
                    said: true,
                });
            }
            let now = clock.now_ns();
            if let Some(timer) = run.timer.as_mut() {
                if timer.deadline().is_none() {
                    timer.arm(s.publish_ns);
                } else {
                    let missed = timer.advance(now);
                    if missed > 0 {
                        if let Some(c) = self.cycle.as_mut() {
                            c.add_overruns(missed);
                        }
                        let sh = &self.links.shared;
                        sh.overruns.store(overruns + missed, Ordering::Relaxed);
                        sh.overruns_total.fetch_add(missed, Ordering::Relaxed);
                    }
                }
            }
            // A command waiting (a switch above all) is taken between two cycles, not at the
            // end of the slice: staged now, it is due at the very next state.
            if now >= until || !self.links.inbox.is_empty() {
                return Ok(Slice::Budget);
            }
        }
    }

    fn send_torque(&mut self, cmd: TorqueCommand) -> Result<(), DaemonError> {
        self.ports
            .torque_pub
            .send_copy(cmd)
            .map_err(|error| TransportError::Send {
                what: "torque",
                error,
            })?;
        let _ = self.links.watch_torque.push(cmd);
        Ok(())
    }

    fn send_telemetry(&mut self, mut t: Telemetry) -> Result<(), DaemonError> {
        t.publish_ns = self.clock.now_ns();
        self.ports
            .telemetry_pub
            .send_copy(t)
            .map_err(|error| TransportError::Send {
                what: "telemetry",
                error,
            })?;
        let _ = self.links.watch.push(t);
        Ok(())
    }
}
