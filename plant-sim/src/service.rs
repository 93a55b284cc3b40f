//! The plant process's task wrapper: publishes the joint state every period and applies the
//! latest torque, coupled to the daemon in `lockstep` (wait for the torque answering each
//! state) or `free` (own 1 kHz clock, hold the last torque, count late and missing commands).

use std::sync::atomic::{AtomicBool, Ordering};

use arm::{Plant, PERIOD_NS, TS};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use nalgebra::Vector3;
use shm_schema::wire::RunSetup;
use shm_schema::*;
use timing::{monotonic_ns, sleep_until_ns};

use crate::PlantError;

/// Lockstep: give up on a torque that has not come after this long.
const TORQUE_TIMEOUT_NS: u64 = 2_000_000_000;
/// Busy-poll for a torque this long before sleeping between polls.
const SPIN_NS: u64 = 300_000;

pub struct PlantService {
    _node: Node<ipc::Service>,
    state_pub: Publisher<ipc::Service, JointState, ()>,
    torque_sub: Subscriber<ipc::Service, TorqueCommand, ()>,
    server: Server<ipc::Service, PlantRequest, (), PlantReply, ()>,
    state: PlantState,
    setup: Option<RunSetup>,
    tick: u64,
    late: u64,
    missing: u64,
    shutdown: bool,
    message: String,
}

impl PlantService {
    pub fn new(names: &Names) -> Result<Self, PlantError> {
        let node = node(&format!("plant-sim-{}", names.namespace))?;
        Ok(PlantService {
            // The server first: a second plant in the namespace is refused here.
            server: plant_server(&node, names)?,
            state_pub: joint_state_publisher(&node, names)?,
            torque_sub: torque_subscriber(&node, names)?,
            _node: node,
            state: PlantState::Idle,
            setup: None,
            tick: 0,
            late: 0,
            missing: 0,
            shutdown: false,
            message: String::new(),
        })
    }

    pub fn serve(&mut self, stop: &AtomicBool) -> Result<(), PlantError> {
        while !stop.load(Ordering::Relaxed) && !self.shutdown {
            let start = self.poll_commands()?;
            if start {
                self.run(stop)?;
            } else {
                // Idle: look for commands every 5 ms.
                sleep_until_ns(monotonic_ns() + 5 * PERIOD_NS);
            }
        }
        Ok(())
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
            return (self.reply(false, &m), false);
        }
        let kind = match req.kind() {
            Ok(k) => k,
            Err(e) => return (self.reply(false, &e.to_string()), false),
        };
        match kind {
            PlantCommand::Status => (self.reply(true, ""), false),
            PlantCommand::Setup => match req.decode_setup() {
                Ok(setup) => {
                    self.setup = Some(setup);
                    self.state = PlantState::Ready;
                    self.tick = 0;
                    self.late = 0;
                    self.missing = 0;
                    self.message = format!("ready for run {}", setup.run_id);
                    (self.reply(true, ""), false)
                }
                Err(e) => (self.reply(false, &e.to_string()), false),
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
        }
    }

    fn publish(
        &self,
        setup: &RunSetup,
        plant: &Plant,
        k: u64,
        round_trip_ns: u64,
    ) -> Result<u64, PlantError> {
        let s = plant.state();
        let now = monotonic_ns();
        let msg = JointState {
            run_id: setup.run_id,
            seq: k,
            t: k as f64 * TS,
            q: s.q.into(),
            dq: s.dq.into(),
            publish_ns: now,
            prev_round_trip_ns: round_trip_ns,
            flags: if k == setup.scenario.ticks {
                STATE_FINAL
            } else {
                0
            },
            _reserved: 0,
        };
        self.state_pub
            .send_copy(msg)
            .map_err(|error| TransportError::Send {
                what: "joint state",
                error,
            })?;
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
            if c.run_id == run_id {
                latest = Some(*c.payload());
            }
        }
        Ok(latest)
    }

    fn run(&mut self, stop: &AtomicBool) -> Result<(), PlantError> {
        let Some(setup) = self.setup else {
            return Ok(());
        };
        let mut plant: Plant = setup.scenario.plant();
        // Drop torques of earlier runs still in the buffer.
        while let Ok(Some(_)) = self.torque_sub.receive() {}
        let mut round_trip = 0;
        let mut held = Vector3::zeros();
        let mut have_torque = false;
        let mut deadline = monotonic_ns();
        let mut last_command_poll = deadline;
        for k in 0..=setup.scenario.ticks {
            self.tick = k;
            let published = self.publish(&setup, &plant, k, round_trip)?;
            if k == setup.scenario.ticks {
                break;
            }
            match setup.sync {
                SyncMode::Lockstep => {
                    let spin_until = published + SPIN_NS;
                    let tau = loop {
                        if let Some(c) = self.latest_torque(setup.run_id)? {
                            if c.answers_seq == k {
                                round_trip = monotonic_ns() - published;
                                break Some(c.tau);
                            }
                        }
                        let now = monotonic_ns();
                        if now - last_command_poll > PERIOD_NS {
                            last_command_poll = now;
                            self.poll_commands()?;
                            if self.state != PlantState::Running
                                || stop.load(Ordering::Relaxed)
                                || self.shutdown
                            {
                                break None;
                            }
                        }
                        if now - published > TORQUE_TIMEOUT_NS {
                            self.message = format!(
                                "no torque answered state {k} within 2 s: run {} aborted",
                                setup.run_id
                            );
                            self.state = PlantState::Done;
                            break None;
                        }
                        if now < spin_until {
                            std::hint::spin_loop();
                        } else {
                            sleep_until_ns(now + 20_000);
                        }
                    };
                    let Some(tau) = tau else { return Ok(()) };
                    plant.step(&Vector3::from(tau));
                    if setup.pace == Pace::Realtime {
                        deadline += PERIOD_NS;
                        sleep_until_ns(deadline);
                    }
                }
                SyncMode::Free => {
                    deadline += PERIOD_NS;
                    sleep_until_ns(deadline);
                    match self.latest_torque(setup.run_id)? {
                        Some(c) => {
                            if c.answers_seq != k {
                                self.late += 1;
                            }
                            held = Vector3::from(c.tau);
                            have_torque = true;
                        }
                        None if have_torque => self.late += 1,
                        None => self.missing += 1,
                    }
                    plant.step(&held);
                    let now = monotonic_ns();
                    if now - last_command_poll > 10 * PERIOD_NS {
                        last_command_poll = now;
                        self.poll_commands()?;
                        if self.state != PlantState::Running
                            || stop.load(Ordering::Relaxed)
                            || self.shutdown
                        {
                            return Ok(());
                        }
                    }
                }
            }
        }
        self.state = PlantState::Done;
        self.message = format!(
            "run {} complete: {} ticks",
            setup.run_id, setup.scenario.ticks
        );
        Ok(())
    }
}
