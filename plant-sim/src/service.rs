//! The plant process's task wrapper: publishes the joint state every period and applies the
//! latest torque, coupled to the daemon in `lockstep` (wait for the torque answering each
//! state) or `free` (own 1 kHz clock, hold the last torque, count late and missing commands).

use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use nalgebra::Vector3;
use shm_schema::clock::{monotonic_ns, sleep_until_ns};
use shm_schema::*;

use crate::{ArmParams, Disturbance, Plant, TS};

const PERIOD_NS: u64 = 1_000_000;
/// Lockstep: give up on a torque that has not come after this long.
const TORQUE_TIMEOUT_NS: u64 = 2_000_000_000;
/// Busy-poll for a torque this long before sleeping between polls.
const SPIN_NS: u64 = 300_000;

/// One run's set-up, as `SETUP` delivers it.
#[derive(Clone, Copy, Debug)]
struct RunSetup {
    run_id: u64,
    sync: SyncMode,
    pace: Pace,
    plant: ArmParams,
    disturbance: Disturbance,
    q0: [f64; 3],
    dq0: [f64; 3],
    ticks: u64,
}

pub struct PlantService {
    _node: Node<ipc::Service>,
    state_pub: Publisher<ipc::Service, JointState, ()>,
    torque_sub: Subscriber<ipc::Service, TorqueCommand, ()>,
    server: Server<ipc::Service, PlantRequest, (), PlantReply, ()>,
    state: u32,
    setup: Option<RunSetup>,
    tick: u64,
    late: u64,
    missing: u64,
    shutdown: bool,
    message: String,
}

impl PlantService {
    pub fn new(names: &Names) -> Result<Self, String> {
        let node = node(&format!("plant-sim-{}", names.namespace))?;
        Ok(PlantService {
            state_pub: joint_state_publisher(&node, names)?,
            torque_sub: torque_subscriber(&node, names)?,
            server: plant_server(&node, names)?,
            _node: node,
            state: plant_state::IDLE,
            setup: None,
            tick: 0,
            late: 0,
            missing: 0,
            shutdown: false,
            message: String::new(),
        })
    }

    pub fn serve(&mut self, stop: &AtomicBool) -> Result<(), String> {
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
    fn poll_commands(&mut self) -> Result<bool, String> {
        let mut start = false;
        while let Some(req) = self
            .server
            .receive()
            .map_err(|e| format!("command server: {e:?}"))?
        {
            let (reply, s) = self.handle(req.payload());
            start |= s;
            req.send_copy(reply)
                .map_err(|e| format!("command reply: {e:?}"))?;
        }
        Ok(start)
    }

    fn reply(&self, ok: bool, msg: &str) -> PlantReply {
        let mut r = PlantReply {
            ok: ok as u32,
            state: self.state,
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
        match req.kind {
            plant_cmd::STATUS => (self.reply(true, ""), false),
            plant_cmd::SETUP => match validate(req) {
                Ok(setup) => {
                    self.setup = Some(setup);
                    self.state = plant_state::READY;
                    self.tick = 0;
                    self.late = 0;
                    self.missing = 0;
                    self.message = format!("ready for run {}", setup.run_id);
                    (self.reply(true, ""), false)
                }
                Err(e) => (self.reply(false, &e), false),
            },
            plant_cmd::START => {
                if self.state != plant_state::READY {
                    return (self.reply(false, "not set up: send SETUP before START"), false);
                }
                self.state = plant_state::RUNNING;
                (self.reply(true, "running"), true)
            }
            plant_cmd::STOP => {
                if self.state == plant_state::RUNNING {
                    self.state = plant_state::DONE;
                }
                self.message = "stopped".into();
                (self.reply(true, "stopped"), false)
            }
            plant_cmd::SHUTDOWN => {
                self.shutdown = true;
                (self.reply(true, "shutting down"), false)
            }
            k => (self.reply(false, &format!("unknown command kind {k}; valid: 0 status, 1 setup, 2 start, 3 stop, 4 shutdown")), false),
        }
    }

    fn publish(
        &self,
        setup: &RunSetup,
        plant: &Plant,
        k: u64,
        round_trip_ns: u64,
    ) -> Result<u64, String> {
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
            flags: if k == setup.ticks { STATE_FINAL } else { 0 },
            _reserved: 0,
        };
        self.state_pub
            .send_copy(msg)
            .map_err(|e| format!("joint state publish: {e:?}"))?;
        Ok(now)
    }

    /// Newest torque of this run in the buffer.
    fn latest_torque(&self, run_id: u64) -> Result<Option<TorqueCommand>, String> {
        let mut latest = None;
        while let Some(c) = self
            .torque_sub
            .receive()
            .map_err(|e| format!("torque: {e:?}"))?
        {
            if c.run_id == run_id {
                latest = Some(*c.payload());
            }
        }
        Ok(latest)
    }

    fn run(&mut self, stop: &AtomicBool) -> Result<(), String> {
        let Some(setup) = self.setup else {
            return Ok(());
        };
        let mut plant = Plant::new(setup.plant, setup.disturbance);
        plant.reset(Vector3::from(setup.q0), Vector3::from(setup.dq0));
        while self
            .torque_sub
            .receive()
            .map_err(|e| format!("torque: {e:?}"))?
            .is_some()
        {}
        let mut round_trip = 0;
        let mut held = Vector3::zeros();
        let mut have_torque = false;
        let mut deadline = monotonic_ns();
        let mut last_command_poll = deadline;
        for k in 0..=setup.ticks {
            self.tick = k;
            let published = self.publish(&setup, &plant, k, round_trip)?;
            if k == setup.ticks {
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
                            if self.state != plant_state::RUNNING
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
                            self.state = plant_state::DONE;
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
                        if self.state != plant_state::RUNNING
                            || stop.load(Ordering::Relaxed)
                            || self.shutdown
                        {
                            return Ok(());
                        }
                    }
                }
            }
        }
        self.state = plant_state::DONE;
        self.message = format!("run {} complete: {} ticks", setup.run_id, setup.ticks);
        Ok(())
    }
}

fn validate(req: &PlantRequest) -> Result<RunSetup, String> {
    let sync = SyncMode::from_u32(req.sync).ok_or("sync must be 0 (lockstep) or 1 (free)")?;
    let pace = Pace::from_u32(req.pace).ok_or("pace must be 0 (realtime) or 1 (asap)")?;
    let finite = |name: &str, v: &[f64]| {
        if v.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(format!("{name} must be finite, got {v:?}"))
        }
    };
    finite("q0", &req.q0)?;
    finite("dq0", &req.dq0)?;
    if !(req.m3 > 0.0 && req.m3.is_finite()) {
        return Err(format!("m3 must be a positive mass in kg, got {}", req.m3));
    }
    finite(
        "disturbance",
        &[req.disturbance_amplitude, req.disturbance_omega],
    )?;
    if req.ticks == 0 || req.ticks > 100_000_000 {
        return Err(format!("ticks must be 1..=100000000, got {}", req.ticks));
    }
    let disturbance = if req.disturbance_amplitude == 0.0 {
        Disturbance::None
    } else {
        Disturbance::Sine {
            amplitude: req.disturbance_amplitude,
            omega: req.disturbance_omega,
        }
    };
    Ok(RunSetup {
        run_id: req.run_id,
        sync,
        pace,
        plant: ArmParams::with_m3(req.m3),
        disturbance,
        q0: req.q0,
        dq0: req.dq0,
        ticks: req.ticks,
    })
}
