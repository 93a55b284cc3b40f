//! `fofpidd`, the controller daemon: the process around the control core. Two threads:
//!
//! - the cycle thread ([`engine`]), at SCHED_FIFO: its 1 kHz cycle is wait → read → update →
//!   write, with the wait as policy in [`trigger`] (timer deadlines, bounded state polling, the
//!   state deadline) and the update in [`cycle`] (pure: controller and feedback linearisation
//!   on a clock passed in). It never allocates, locks, logs or blocks.
//! - the [`supervisor`]: commands, leases, statistics, logging, systemd.
//!
//! They talk through wait-free rings ([`messages`]). [`config`] reads and checks the TOML
//! configuration.
//!
//! To put a real arm behind it, nothing here changes: the arm's driver publishes
//! `NS/joint_state` and subscribes to `NS/torque` as `plant-sim` does (see `shm-schema`).

pub mod config;
pub mod cycle;
pub mod engine;
pub mod load;
pub mod messages;
pub mod supervisor;
pub mod trigger;

use std::sync::Arc;
use std::time::Duration;

use shm_schema::{Names, TransportError};

use crate::config::Config;
use crate::engine::{Engine, EngineConfig, Links, Ports};
use crate::messages::Shared;
use crate::supervisor::{Supervisor, SupervisorConfig, SupervisorLinks};

/// How the read-back names the thread that runs the 1 kHz cycle.
pub const CYCLE_THREAD: &str = "cycle thread";

/// What can stop the daemon.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    #[error("fofpidd is already running in namespace `{namespace}`{}; stop it first (or use another --namespace)", pid.map(|p| format!(", pid {p}")).unwrap_or_default())]
    AlreadyRunning { namespace: String, pid: Option<u32> },
    #[error("{0}")]
    Thread(String),
    #[error(transparent)]
    Config(#[from] svc::ConfigError),
    #[error(transparent)]
    Nominal(#[from] hardware::PlantFileError),
}

/// The daemon, started: the cycle thread running, the supervisor ready to serve.
pub struct Started {
    pub supervisor: Supervisor,
    /// The real-time set-up in force, read back once the cycle thread ran its part.
    pub rt: svc::rt::Readback,
    /// Dead iceoryx2 nodes cleaned on start.
    pub cleaned: usize,
}

/// What the process did before [`start`]: `mlockall` (if asked) and the
/// `/dev/cpu_dma_latency` request (if asked).
pub struct ProcessRt<'a> {
    pub lock: Option<Result<(), std::io::Error>>,
    pub dma: Option<&'a Result<svc::rt::CpuDmaLatency, String>>,
}

/// Opens the services (refusing a second instance in the namespace), cleans what dead
/// processes left, starts the cycle thread at real-time priority and reads back what
/// real-time set-up is in force.
pub fn start(cfg: &Config, process: ProcessRt<'_>) -> Result<Started, DaemonError> {
    let names = Names::new(&cfg.namespace)?;
    let nominal = match &cfg.nominal {
        Some(p) => Some(hardware::PlantDesc::read_nominal(p)?),
        None => None,
    };
    let node_name = names.daemon_node();
    let node = shm_schema::node(&node_name)?;
    let (cleaned, _) = svc::instance::cleanup_dead_nodes(&node);
    let server = shm_schema::daemon_server(&node, &names).map_err(|e| {
        if e.is_already_served() {
            DaemonError::AlreadyRunning {
                namespace: names.namespace.clone(),
                pid: svc::instance::running_pid(&node_name),
            }
        } else {
            e.into()
        }
    })?;
    let (to_cycle, inbox) = rtrb::RingBuffer::new(16);
    let (outbox, from_cycle) = rtrb::RingBuffer::new(64);
    // A few seconds of records: the supervisor drains them every millisecond.
    let (records_tx, records) = rtrb::RingBuffer::new(8192);
    let (watch_tx, watch) = rtrb::RingBuffer::new(8192);
    let watch_pub = shm_schema::telemetry_watch_publisher(&node, &names)?;
    let (watch_torque_tx, watch_torque) = rtrb::RingBuffer::new(8192);
    let watch_torque_pub = shm_schema::torque_watch_publisher(&node, &names)?;
    let run_event_pub = shm_schema::run_event_publisher(&node, &names)?;
    // Clients wake the supervisor after a request; without the event, it answers at its poll.
    let wake = shm_schema::daemon_wake_listener(&node, &names)
        .map_err(|e| tracing::warn!("no wake-up event, commands wait for the 1 ms poll: {e}"))
        .ok();
    let shared = Arc::new(Shared::default());
    let engine_cfg = EngineConfig {
        trigger: cfg.trigger,
        phase_ns: cfg.phase_us * 1000,
        spin_ns: cfg.spin_us * 1000,
        state_periods: cfg.state_periods,
        first_state_ns: cfg.first_state_ms * 1_000_000,
    };
    let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel(1);
    let (priority, cpu) = (cfg.priority, cfg.cpu.map(usize::from));
    let links = Links {
        inbox,
        outbox,
        records: records_tx,
        watch: watch_tx,
        watch_torque: watch_torque_tx,
        shared: shared.clone(),
    };
    let thread_names = names.clone();
    let thread = std::thread::Builder::new()
        .name("fofpidd-cycle".into())
        .spawn(move || {
            let applied = svc::rt::apply_to_thread(priority, cpu);
            match Ports::open(&thread_names) {
                Ok(ports) => {
                    let _ = ready_tx.send(Ok(applied));
                    Engine::new(ports, links, engine_cfg).run();
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                }
            }
        })
        .map_err(|e| DaemonError::Thread(format!("cannot start the cycle thread: {e}")))?;
    let mut applied = ready_rx
        .recv_timeout(Duration::from_secs(10))
        .map_err(|_| DaemonError::Thread("the cycle thread did not start within 10 s".into()))??;
    applied.lock = process.lock;
    let rt = svc::rt::Readback::read(
        svc::rt::RtRequest {
            priority,
            lock_memory: cfg.lock_memory,
            cpu,
        },
        &applied,
        cfg.cpu_dma_latency_us.map(|us| us as u32),
        process.dma,
    );
    let supervisor = Supervisor::new(
        node,
        server,
        SupervisorLinks {
            to_cycle,
            from_cycle,
            records,
            watch,
            watch_pub,
            run_event_pub,
            wake,
            watch_torque,
            watch_torque_pub,
            shared,
        },
        SupervisorConfig {
            trigger: cfg.trigger,
            rt: rt.to_wire(CYCLE_THREAD),
            max_gl_memory: cfg.max_gl_memory as u32,
            client_timeout: Duration::from_millis(cfg.client_ms),
            allow_inject: cfg.allow_inject,
            nominal,
            plant_node: names.plant_node(),
            fallback: match &cfg.fallback {
                None => None,
                Some(f) => {
                    let id: control::ControllerId = f
                        .controller
                        .parse()
                        .map_err(|e| DaemonError::Thread(format!("fallback.controller: {e}")))?;
                    Some(crate::supervisor::FallbackConfig {
                        gains: control::GainSet::resolve(&f.gains, id)
                            .map_err(|e| DaemonError::Thread(format!("fallback.gains: {e}")))?,
                        hold: f.hold,
                        saturated_periods: u32::try_from(f.saturated_ms).unwrap_or(u32::MAX),
                    })
                }
            },
        },
        thread,
    );
    Ok(Started {
        supervisor,
        rt,
        cleaned,
    })
}
