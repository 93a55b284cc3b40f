//! Talking to a running `fofpidd` and `plant-sim` over iceoryx2: commands with a one-second
//! answer limit, a clear message when nobody serves the namespace, and the protocol checked
//! on every reply.

use std::time::{Duration, Instant};

use iceoryx2::port::client::Client;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shm_schema::*;

use crate::{OpsError, Result};

/// An open connection to one namespace's daemon and plant.
pub struct Connection {
    pub names: Names,
    node: Node<ipc::Service>,
    daemon: Client<ipc::Service, DaemonRequest, (), DaemonReply, ()>,
    /// Notified after each request to fofpidd, so its supervisor answers at once.
    wake: Option<shm_schema::WakeNotifier>,
    plant: Client<ipc::Service, PlantRequest, (), PlantReply, ()>,
    /// Made on first use: a command-only client (`status`, `stop`) takes none of the
    /// run telemetry's few subscriber places.
    telemetry: std::cell::OnceCell<Subscriber<ipc::Service, Telemetry, ()>>,
    /// The live telemetry for watchers, made on first use.
    watch: std::cell::OnceCell<Subscriber<ipc::Service, Telemetry, ()>>,
}

fn request<Req, Rep>(
    client: &Client<ipc::Service, Req, (), Rep, ()>,
    wake: Option<&shm_schema::WakeNotifier>,
    req: Req,
    who: &'static str,
    service: String,
    namespace: &str,
) -> Result<Rep>
where
    Req: core::fmt::Debug + ZeroCopySend + Copy,
    Rep: core::fmt::Debug + ZeroCopySend + Copy,
{
    let pending = client.send_copy(req).map_err(|e| TransportError::Service {
        service: service.clone(),
        detail: format!("request not sent: {e:?}"),
    })?;
    // The server answers at its next poll anyway; the wake-up makes that now.
    if let Some(w) = wake {
        let _ = w.notify();
    }
    if pending.number_of_server_connections() == 0 {
        return Err(OpsError::NotRunning {
            who,
            namespace: namespace.to_string(),
            service,
        });
    }
    let deadline = Instant::now() + REPLY_TIMEOUT;
    loop {
        if let Some(r) = pending.receive().map_err(|error| TransportError::Receive {
            what: "reply",
            error,
        })? {
            return Ok(*r.payload());
        }
        if Instant::now() > deadline {
            return Err(OpsError::NoAnswer {
                who,
                namespace: namespace.to_string(),
                timeout_s: REPLY_TIMEOUT.as_secs(),
            });
        }
        std::thread::sleep(Duration::from_micros(100));
    }
}

fn check_protocol(version: u32, who: &'static str) -> Result<()> {
    if version != PROTOCOL_VERSION {
        return Err(OpsError::Protocol { who, version });
    }
    Ok(())
}

impl Connection {
    pub fn open(namespace: &str) -> Result<Self> {
        let names = Names::new(namespace)?;
        let node = node(&shm_schema::client_node(std::process::id()))?;
        // A peer of another user could not answer: say so now, not after a timeout.
        let ns = &names.namespace;
        shm_schema::check_peer_user(&names.daemon_node(), "fofpidd", ns)?;
        shm_schema::check_peer_user(&names.plant_node(), "plant-sim", ns)?;
        Ok(Connection {
            daemon: daemon_client(&node, &names)?,
            // Best effort: without it, fofpidd answers at its next poll (≤ 1 ms).
            wake: shm_schema::daemon_wake_notifier(&node, &names).ok(),
            plant: plant_client(&node, &names)?,
            telemetry: std::cell::OnceCell::new(),
            watch: std::cell::OnceCell::new(),
            node,
            names,
        })
    }

    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// The run's telemetry subscriber (a whole run fits its buffer), made the first time it
    /// is asked for: for the client that starts and collects a run.
    pub(crate) fn telemetry(&self) -> Result<&Subscriber<ipc::Service, Telemetry, ()>> {
        if let Some(t) = self.telemetry.get() {
            return Ok(t);
        }
        let t = match telemetry_subscriber(&self.node, &self.names) {
            // A client that died keeps its place until someone cleans up after it: do it.
            Err(TransportError::Full { .. }) => {
                svc::instance::cleanup_dead_nodes(&self.node);
                telemetry_subscriber(&self.node, &self.names)?
            }
            r => r?,
        };
        Ok(self.telemetry.get_or_init(|| t))
    }

    /// The live telemetry for a watcher (half a second of buffer; a watcher that falls
    /// further behind loses samples, and says so), made the first time it is asked for.
    pub fn watch(&self) -> Result<&Subscriber<ipc::Service, Telemetry, ()>> {
        if let Some(t) = self.watch.get() {
            return Ok(t);
        }
        let t = telemetry_watcher(&self.node, &self.names)?;
        Ok(self.watch.get_or_init(|| t))
    }

    pub fn daemon(&self, req: DaemonRequest) -> Result<DaemonReply> {
        let r = request(
            &self.daemon,
            self.wake.as_ref(),
            req,
            "fofpidd",
            self.names.daemon_control(),
            &self.names.namespace,
        )?;
        check_protocol(r.protocol, "fofpidd")?;
        Ok(r)
    }

    pub fn plant(&self, req: PlantRequest) -> Result<PlantReply> {
        let r = request(
            &self.plant,
            None,
            req,
            "plant-sim",
            self.names.plant_control(),
            &self.names.namespace,
        )?;
        check_protocol(r.protocol, "plant-sim")?;
        Ok(r)
    }

    /// A daemon command that must be carried out.
    pub fn daemon_ok(&self, req: DaemonRequest, what: &'static str) -> Result<DaemonReply> {
        let r = self.daemon(req)?;
        if r.ok == 0 {
            return Err(OpsError::Refused {
                who: "fofpidd",
                what,
                message: r.message(),
            });
        }
        Ok(r)
    }

    /// A plant command that must be carried out.
    pub fn plant_ok(&self, req: PlantRequest, what: &'static str) -> Result<PlantReply> {
        let r = self.plant(req)?;
        if r.ok == 0 {
            return Err(OpsError::Refused {
                who: "plant-sim",
                what,
                message: r.message(),
            });
        }
        Ok(r)
    }

    pub fn daemon_status(&self) -> Result<DaemonReply> {
        self.daemon(DaemonRequest::command(DaemonCommand::Status))
    }

    pub fn plant_status(&self) -> Result<PlantReply> {
        self.plant(PlantRequest::command(PlantCommand::Status))
    }

    /// Stops whatever run both are in (each answer, or why there is none).
    pub fn stop_both(&self) -> (Result<DaemonReply>, Result<PlantReply>) {
        (
            self.daemon(DaemonRequest::command(DaemonCommand::Stop)),
            self.plant(PlantRequest::command(PlantCommand::Stop)),
        )
    }

    pub fn shutdown_both(&self) -> (Result<DaemonReply>, Result<PlantReply>) {
        (
            self.daemon(DaemonRequest::command(DaemonCommand::Shutdown)),
            self.plant(PlantRequest::command(PlantCommand::Shutdown)),
        )
    }
}

/// The `load` of `gains` with `options`: the controller's code and gain table, and the
/// options' wire form.
pub fn load_request(gains: &control::Gains, options: control::ControlOptions) -> DaemonRequest {
    let (method, gl_memory) = match options.method {
        control::FractionalMethod::Oustaloup => (shm_schema::Method::Oustaloup, 0),
        control::FractionalMethod::GrunwaldLetnikov { memory } => (
            shm_schema::Method::GrunwaldLetnikov,
            u32::try_from(memory).unwrap_or(u32::MAX),
        ),
    };
    DaemonRequest::load(
        gains.controller().code(),
        gains.table(),
        gains.filters().map(|c| c.unwrap_or(0.0)),
        gains.friction_wire(),
        shm_schema::wire::LoadOptions {
            method,
            gl_memory,
            feedforward: options.feedforward,
        },
    )
}
