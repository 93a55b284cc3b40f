//! Service names and the one place each service's settings are fixed, so every process opens
//! it with the same attributes.

use core::time::Duration;

use iceoryx2::node::Node;
use iceoryx2::port::client::Client;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::*;

/// Telemetry buffer per subscriber: a whole 60 s run (60 001 samples, the latency benchmark)
/// fits, so a client that falls behind for a while loses nothing.
pub const TELEMETRY_BUFFER: usize = 65_536;
/// Largest joint-state buffer a subscriber may ask for: an observer (the client, in free
/// coupling) keeps a whole run.
pub const STATE_BUFFER: usize = 16_384;
/// Torque buffer.
pub const TORQUE_BUFFER: usize = 16;

/// Service names under one namespace prefix.
#[derive(Debug, Clone)]
pub struct Names {
    pub namespace: String,
}

impl Names {
    pub fn new(namespace: &str) -> Result<Self, String> {
        let ok = !namespace.is_empty()
            && namespace.len() <= 64
            && namespace
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !ok {
            return Err(format!(
                "namespace `{namespace}` is not allowed: use 1-64 characters from A-Z a-z 0-9 - _"
            ));
        }
        Ok(Names {
            namespace: namespace.to_string(),
        })
    }
    fn name(&self, leaf: &str) -> String {
        format!("{}/{}", self.namespace, leaf)
    }
    pub fn joint_state(&self) -> String {
        self.name("joint_state")
    }
    pub fn torque(&self) -> String {
        self.name("torque")
    }
    pub fn telemetry(&self) -> String {
        self.name("telemetry")
    }
    pub fn daemon_control(&self) -> String {
        self.name("daemon/control")
    }
    pub fn plant_control(&self) -> String {
        self.name("plant/control")
    }
}

/// A readable error for a failure to open or create a service; `IncompatibleTypes` means a
/// peer built from another protocol version.
pub fn open_error(service: &str, e: impl core::fmt::Debug) -> String {
    let text = format!("{e:?}");
    if text.contains("IncompatibleTypes") || text.contains("IncompatibleAttributes") {
        format!(
            "service `{service}`: a peer uses an incompatible protocol ({text}); this program speaks protocol v{PROTOCOL_VERSION}: run matching versions of fofpidd, plant-sim and fofpidctl"
        )
    } else {
        format!("service `{service}`: {text}")
    }
}

/// Creates a node with iceoryx2's signal handling off (the programs install their own) and
/// its log noise reduced to errors.
pub fn node(name: &str) -> Result<Node<ipc::Service>, String> {
    set_log_level_from_env_or(LogLevel::Error);
    let node_name = NodeName::new(name).map_err(|e| format!("node name `{name}`: {e:?}"))?;
    NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| format!("cannot create iceoryx2 node `{name}`: {e:?}"))
}

fn service_name(s: &str) -> Result<ServiceName, String> {
    ServiceName::new(s).map_err(|e| format!("service name `{s}`: {e:?}"))
}

type PubSub<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;

macro_rules! pubsub {
    ($open:ident, $fn_pub:ident, $fn_sub:ident, $ty:ty, $name:ident, $max_buffer:expr, $sub_buffer:expr, $max_subs:expr) => {
        /// Opens (or creates) the service with the settings every process shares.
        fn $open(
            node: &Node<ipc::Service>,
            names: &Names,
        ) -> Result<(PubSub<$ty>, String), String> {
            let n = names.$name();
            let svc = node
                .service_builder(&service_name(&n)?)
                .publish_subscribe::<$ty>()
                .subscriber_max_buffer_size($max_buffer)
                .history_size(0)
                .max_publishers(2)
                .max_subscribers($max_subs)
                .max_nodes(16)
                .enable_safe_overflow(true)
                .open_or_create()
                .map_err(|e| open_error(&n, e))?;
            Ok((svc, n))
        }
        pub fn $fn_pub(
            node: &Node<ipc::Service>,
            names: &Names,
        ) -> Result<Publisher<ipc::Service, $ty, ()>, String> {
            let (svc, n) = $open(node, names)?;
            svc.publisher_builder()
                .create()
                .map_err(|e| open_error(&n, e))
        }
        /// A subscriber with the default buffer for its role.
        pub fn $fn_sub(
            node: &Node<ipc::Service>,
            names: &Names,
        ) -> Result<Subscriber<ipc::Service, $ty, ()>, String> {
            let (svc, n) = $open(node, names)?;
            svc.subscriber_builder()
                .buffer_size($sub_buffer)
                .create()
                .map_err(|e| open_error(&n, e))
        }
    };
}

pubsub!(
    open_joint_state,
    joint_state_publisher,
    joint_state_subscriber,
    JointState,
    joint_state,
    STATE_BUFFER,
    16,
    8
);
pubsub!(
    open_torque,
    torque_publisher,
    torque_subscriber,
    TorqueCommand,
    torque,
    TORQUE_BUFFER,
    TORQUE_BUFFER,
    8
);
pubsub!(
    open_telemetry,
    telemetry_publisher,
    telemetry_subscriber,
    Telemetry,
    telemetry,
    TELEMETRY_BUFFER,
    TELEMETRY_BUFFER,
    4
);

/// A joint-state subscriber that keeps a whole run (an observer such as the client).
pub fn joint_state_observer(
    node: &Node<ipc::Service>,
    names: &Names,
) -> Result<Subscriber<ipc::Service, JointState, ()>, String> {
    let (svc, n) = open_joint_state(node, names)?;
    svc.subscriber_builder()
        .buffer_size(STATE_BUFFER)
        .create()
        .map_err(|e| open_error(&n, e))
}

type ReqRes<Req, Rep> =
    iceoryx2::service::port_factory::request_response::PortFactory<ipc::Service, Req, (), Rep, ()>;

macro_rules! reqres {
    ($open:ident, $fn_server:ident, $fn_client:ident, $req:ty, $rep:ty, $name:ident) => {
        /// Opens (or creates) the service with the settings every process shares.
        fn $open(
            node: &Node<ipc::Service>,
            names: &Names,
        ) -> Result<(ReqRes<$req, $rep>, String), String> {
            let n = names.$name();
            let svc = node
                .service_builder(&service_name(&n)?)
                .request_response::<$req, $rep>()
                .max_servers(1)
                .max_clients(8)
                .max_nodes(16)
                .open_or_create()
                .map_err(|e| open_error(&n, e))?;
            Ok((svc, n))
        }
        pub fn $fn_server(
            node: &Node<ipc::Service>,
            names: &Names,
        ) -> Result<Server<ipc::Service, $req, (), $rep, ()>, String> {
            let (svc, n) = $open(node, names)?;
            svc.server_builder().create().map_err(|e| open_error(&n, e))
        }
        pub fn $fn_client(
            node: &Node<ipc::Service>,
            names: &Names,
        ) -> Result<Client<ipc::Service, $req, (), $rep, ()>, String> {
            let (svc, n) = $open(node, names)?;
            svc.client_builder().create().map_err(|e| open_error(&n, e))
        }
    };
}

reqres!(
    open_daemon_control,
    daemon_server,
    daemon_client,
    DaemonRequest,
    DaemonReply,
    daemon_control
);
reqres!(
    open_plant_control,
    plant_server,
    plant_client,
    PlantRequest,
    PlantReply,
    plant_control
);

/// How long a client waits for a reply before saying the peer is not answering.
pub const REPLY_TIMEOUT: Duration = Duration::from_secs(1);
