//! Service names, the one place each service's settings are fixed (so every process opens it
//! with the same attributes), and [`TransportError`], which names what went wrong by matching
//! iceoryx2's error variants.

use core::time::Duration;

use iceoryx2::node::{Node, NodeCreationFailure, NodeView};
use iceoryx2::port::client::Client;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::builder::request_response::{
    RequestResponseCreateError, RequestResponseOpenError, RequestResponseOpenOrCreateError,
};
use iceoryx2::service::port_factory::client::ClientCreateError;
use iceoryx2::service::port_factory::server::ServerCreateError;

use crate::*;

/// Telemetry buffer per subscriber of the run service: a whole 60 s run (60 001 samples, the
/// latency benchmark) fits, so the run's client, if it falls behind for a while, loses nothing.
pub const TELEMETRY_BUFFER: usize = 65_536;
/// Subscribers of the run's telemetry: the run's client and its own recorder (`run --mcap`);
/// a client finding the places taken cleans up after dead ones first. Watchers use
/// [`telemetry_watcher`] instead, so they never take these.
pub const TELEMETRY_RUN_SUBSCRIBERS: usize = 2;
/// Buffer per watcher of the live telemetry (`top`, `exporter`, `record`, `foxglove`):
/// half a second at 1 kHz; a watcher that falls further behind loses the oldest samples
/// (the sequence numbers show it), and the daemon never waits for it.
pub const WATCH_BUFFER: usize = 512;
/// Run events a subscriber holds (a run's start and its switches between two drains).
pub const RUN_EVENT_BUFFER: usize = 64;
/// Subscribers of the joint states and of the torques: the two services, the run's client,
/// recorders.
pub const STREAM_SUBSCRIBERS: usize = 8;
/// Watchers the live telemetry takes at once.
pub const MAX_WATCHERS: usize = 32;
/// Clients per control service: every watcher asks for status too.
pub const MAX_CONTROL_CLIENTS: usize = MAX_WATCHERS + 8;
/// Nodes per service: every watcher, the runs' clients and the two services.
const MAX_NODES: usize = MAX_WATCHERS + 16;
/// Publishers per stream: its one publisher, and a second while a restarted one takes over.
const MAX_PUBLISHERS: usize = 2;
const FULL_HINT: &str = "close a watcher (top, exporter, record, foxglove), or let fofpidd clean up after processes that died (it does between runs)";
/// Largest joint-state buffer a subscriber may ask for: an observer (the client, in free
/// coupling) keeps a whole run.
pub const STATE_BUFFER: usize = 16_384;
/// Torque buffer of the plant's subscriber (it only wants the newest).
pub const TORQUE_BUFFER: usize = 16;
/// How long a client waits for a reply before saying the peer is not answering.
pub const REPLY_TIMEOUT: Duration = Duration::from_secs(1);

/// What went wrong with the transport, by iceoryx2 error variant, never by its text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransportError {
    #[error("namespace `{0}` is not allowed: use 1-64 characters from A-Z a-z 0-9 - _")]
    Namespace(String),
    #[error("node name `{0}` is not valid for iceoryx2")]
    NodeName(String),
    #[error("permission denied: the iceoryx2 files in {root} belong to user `{owner}`, and this user (`{me}`) may not use them; run fofpidctl as that user (e.g. `sudo -u {owner} fofpidctl ...`; see \"Run it as a service\" in the README) [{kind:?}]")]
    Permission {
        node: String,
        kind: NodeCreationFailure,
        root: String,
        owner: String,
        me: String,
    },
    #[error("cannot create iceoryx2 node `{node}`: {kind:?}")]
    Node {
        node: String,
        kind: NodeCreationFailure,
    },
    #[error("service `{service}`: a peer uses an incompatible protocol ({what}); this program speaks protocol v{PROTOCOL_VERSION}: run matching versions of fofpidd, plant-sim and fofpidctl")]
    IncompatiblePeer { service: String, what: &'static str },
    #[error("permission denied: {who} in namespace `{namespace}` runs as user `{owner}` (pid {pid}), and iceoryx2 0.10 keeps each process's files for its owner alone (0600), so it cannot answer user `{me}`: run fofpidctl as that user (`sudo -u {owner} fofpidctl ...`; see \"Run it as a service\" in the README)")]
    PeerUser {
        who: &'static str,
        namespace: String,
        pid: u32,
        owner: String,
        me: String,
    },
    #[error("service `{service}`: permission denied; run as the services' user or group")]
    ServicePermission { service: String },
    #[error("service `{service}` is already served by another process (another instance is running in this namespace)")]
    AlreadyServed { service: String },
    #[error(
        "service `{service}`: too many {what} are connected (it takes at most {limit}); {hint}"
    )]
    Full {
        service: String,
        what: &'static str,
        limit: usize,
        hint: &'static str,
    },
    #[error("service `{service}` could not be opened or created: {detail}")]
    Service { service: String, detail: String },
    #[error("{what}: send failed ({error:?})")]
    Send {
        what: &'static str,
        error: SendError,
    },
    #[error("{what}: loan failed ({error:?})")]
    Loan {
        what: &'static str,
        error: LoanError,
    },
    #[error("{what}: receive failed ({error:?})")]
    Receive {
        what: &'static str,
        error: ReceiveError,
    },
}

impl TransportError {
    /// Whether this error means the service is already served in this namespace.
    pub fn is_already_served(&self) -> bool {
        matches!(self, TransportError::AlreadyServed { .. })
    }
}

fn pubsub_error(service: &str, e: PublishSubscribeOpenOrCreateError) -> TransportError {
    use PublishSubscribeCreateError as C;
    use PublishSubscribeOpenError as O;
    use PublishSubscribeOpenOrCreateError as E;
    let service = service.to_string();
    match e {
        E::PublishSubscribeOpenError(O::IncompatibleTypes) => TransportError::IncompatiblePeer {
            service,
            what: "payload type",
        },
        E::PublishSubscribeOpenError(
            O::IncompatibleAttributes
            | O::IncompatibleMessagingPattern
            | O::IncompatibleOverflowBehavior
            | O::DoesNotSupportRequestedMinBufferSize
            | O::DoesNotSupportRequestedAmountOfPublishers
            | O::DoesNotSupportRequestedAmountOfSubscribers
            | O::DoesNotSupportRequestedAmountOfNodes,
        ) => TransportError::IncompatiblePeer {
            service,
            what: "service settings",
        },
        E::PublishSubscribeOpenError(O::InsufficientPermissions)
        | E::PublishSubscribeCreateError(C::InsufficientPermissions) => {
            TransportError::ServicePermission { service }
        }
        E::PublishSubscribeOpenError(O::ExceedsMaxNumberOfNodes) => TransportError::Full {
            service,
            what: "nodes",
            limit: MAX_NODES,
            hint: FULL_HINT,
        },
        other => TransportError::Service {
            service,
            detail: format!("{other:?}"),
        },
    }
}

fn reqres_error(service: &str, e: RequestResponseOpenOrCreateError) -> TransportError {
    use RequestResponseCreateError as C;
    use RequestResponseOpenError as O;
    use RequestResponseOpenOrCreateError as E;
    let service = service.to_string();
    match e {
        E::RequestResponseOpenError(O::IncompatibleRequestOrResponseType) => {
            TransportError::IncompatiblePeer {
                service,
                what: "request or response type",
            }
        }
        E::RequestResponseOpenError(
            O::IncompatibleAttributes
            | O::IncompatibleMessagingPattern
            | O::IncompatibleOverflowBehaviorForRequests
            | O::IncompatibleOverflowBehaviorForResponses
            | O::IncompatibleBehaviorForFireAndForgetRequests
            | O::DoesNotSupportRequestedAmountOfServers
            | O::DoesNotSupportRequestedAmountOfClients
            | O::DoesNotSupportRequestedAmountOfNodes,
        ) => TransportError::IncompatiblePeer {
            service,
            what: "service settings",
        },
        E::RequestResponseOpenError(O::InsufficientPermissions)
        | E::RequestResponseCreateError(C::InsufficientPermissions) => {
            TransportError::ServicePermission { service }
        }
        E::RequestResponseOpenError(O::ExceedsMaxNumberOfNodes) => TransportError::Full {
            service,
            what: "nodes",
            limit: MAX_NODES,
            hint: FULL_HINT,
        },
        other => TransportError::Service {
            service,
            detail: format!("{other:?}"),
        },
    }
}

/// Service names under one namespace prefix.
#[derive(Debug, Clone)]
pub struct Names {
    pub namespace: String,
}

impl Names {
    pub fn new(namespace: &str) -> Result<Self, TransportError> {
        let ok = !namespace.is_empty()
            && namespace.len() <= 64
            && namespace
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !ok {
            return Err(TransportError::Namespace(namespace.to_string()));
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
    /// The same telemetry for watchers, relayed by the daemon's supervisor thread.
    pub fn telemetry_watch(&self) -> String {
        self.name("telemetry/watch")
    }
    /// The joint states for watchers, relayed by a plant-sim thread apart from its loop.
    pub fn joint_state_watch(&self) -> String {
        self.name("joint_state/watch")
    }
    /// The torque commands for watchers, relayed by the daemon's supervisor thread.
    pub fn torque_watch(&self) -> String {
        self.name("torque/watch")
    }
    /// What fofpidd runs: each run's start and every switch, with the exact gains.
    pub fn run_events(&self) -> String {
        self.name("daemon/run_events")
    }
    pub fn daemon_control(&self) -> String {
        self.name("daemon/control")
    }
    /// An event a client notifies after each request to fofpidd, so its supervisor answers
    /// at once instead of at its next poll.
    pub fn daemon_wake(&self) -> String {
        self.name("daemon/wake")
    }
    pub fn plant_control(&self) -> String {
        self.name("plant/control")
    }

    // The iceoryx2 nodes of the two services: a peer's liveness, its user and a soak's count
    // of its own resources are looked up by these names.
    /// fofpidd's main node (its supervisor's ports).
    pub fn daemon_node(&self) -> String {
        format!("fofpidd-{}", self.namespace)
    }
    /// The node of fofpidd's cycle thread (its ports stay on that thread).
    pub fn daemon_cycle_node(&self) -> String {
        format!("fofpidd-{}-cycle", self.namespace)
    }
    /// plant-sim's main node (its loop's ports).
    pub fn plant_node(&self) -> String {
        format!("plant-sim-{}", self.namespace)
    }
    /// The node of plant-sim's watch relay thread.
    pub fn plant_watch_node(&self) -> String {
        format!("plant-sim-{}-watch", self.namespace)
    }
    /// Every node the two services create.
    pub fn service_nodes(&self) -> [String; 4] {
        [
            self.daemon_node(),
            self.daemon_cycle_node(),
            self.plant_node(),
            self.plant_watch_node(),
        ]
    }
}

/// The node of a `fofpidctl` process (one per process, whatever the namespace).
pub fn client_node(pid: u32) -> String {
    format!("fofpidctl-{pid}")
}

/// Creates a node with iceoryx2's signal handling off (the programs install their own) and
/// its log noise reduced to errors.
pub fn node(name: &str) -> Result<Node<ipc::Service>, TransportError> {
    set_log_level_from_env_or(LogLevel::Error);
    let node_name = NodeName::new(name).map_err(|_| TransportError::NodeName(name.to_string()))?;
    NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|kind| match kind {
            // iceoryx2 0.10 reports another user's files as an internal error.
            NodeCreationFailure::InsufficientPermissions | NodeCreationFailure::InternalError
                if !root_is_ours() =>
            {
                let root = root_path();
                TransportError::Permission {
                    node: name.to_string(),
                    kind,
                    owner: owner_of(&root),
                    me: user_name(unsafe { libc::geteuid() }),
                    root,
                }
            }
            kind => TransportError::Node {
                node: name.to_string(),
                kind,
            },
        })
}

/// The pid of another live process whose iceoryx2 node is named `name`, if there is one.
pub fn node_pid(name: &str) -> Option<u32> {
    let me = std::process::id();
    let mut found = None;
    let _ = Node::<ipc::Service>::list(iceoryx2::config::Config::global_config(), |state| {
        if let iceoryx2::node::NodeState::Alive(view) = &state {
            if let Some(d) = view.details() {
                if d.name().as_str() == name && d.process_id().value() as u32 != me {
                    found = Some(d.process_id().value() as u32);
                    return CallbackProgression::Stop;
                }
            }
        }
        CallbackProgression::Continue
    });
    found
}

/// What a service can see of its peer when the peer's messages stopped coming: whether the
/// peer's process is there and running (then its messages were late, not missing), stopped
/// (SIGSTOP, a debugger), or gone. Read from iceoryx2's node list and `/proc`; taken once,
/// when a deadline has passed, never on the cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PeerLiveness {
    /// The process is there and not stopped: its messages came late.
    Running { pid: u32 },
    /// The process is there but stopped (state `T`/`t` in `/proc/PID/stat`).
    Stopped { pid: u32 },
    /// No live node of that name: the process died or never ran.
    Gone,
}

impl PeerLiveness {
    /// Looks at the peer whose iceoryx2 node is named `node_name`.
    pub fn of(node_name: &str) -> Self {
        let Some(pid) = node_pid(node_name) else {
            return PeerLiveness::Gone;
        };
        // After the command name's closing parenthesis: the state, then (field 9) the flags.
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok();
        let fields: Vec<&str> = stat
            .as_deref()
            .and_then(|s| s.rsplit_once(')'))
            .map(|(_, after)| after.split_whitespace().collect())
            .unwrap_or_default();
        const PF_EXITING: u64 = 0x4;
        let exiting = fields
            .get(6)
            .and_then(|f| f.parse::<u64>().ok())
            .is_some_and(|f| f & PF_EXITING != 0);
        // A process killed a moment ago is still there while it exits (unmapping a large
        // locked memory takes milliseconds): a pending SIGKILL means gone, not late.
        let killed = std::fs::read_to_string(format!("/proc/{pid}/status"))
            .ok()
            .is_some_and(|s| {
                s.lines()
                    .filter(|l| l.starts_with("SigPnd:") || l.starts_with("ShdPnd:"))
                    .filter_map(|l| u64::from_str_radix(l[7..].trim(), 16).ok())
                    .any(|mask| mask & (1 << (libc::SIGKILL - 1)) != 0)
            });
        match fields.first().copied() {
            None | Some("Z" | "X") => PeerLiveness::Gone,
            _ if exiting || killed => PeerLiveness::Gone,
            Some("T" | "t") => PeerLiveness::Stopped { pid },
            Some(_) => PeerLiveness::Running { pid },
        }
    }

    /// What this means for a deadline that passed, for people: `who` is the peer's name.
    pub fn describe(self, who: &str) -> String {
        match self {
            PeerLiveness::Running { pid } => format!(
                "{who} (pid {pid}) is alive and running: it was late, not dead; if this machine \
                 is shared or virtual, its deadline may be too short for it (`fofpidctl \
                 calibrate` measures what it needs)"
            ),
            PeerLiveness::Stopped { pid } => {
                format!("{who} (pid {pid}) is stopped (SIGSTOP or a debugger)")
            }
            PeerLiveness::Gone => format!("{who} is gone: no live process of it in the namespace"),
        }
    }

    /// Wire form for [`crate::FaultRecord::peer`]: 0 not looked at, 1 running, 2 stopped, 3 gone.
    pub fn to_wire(self) -> u32 {
        match self {
            PeerLiveness::Running { .. } => 1,
            PeerLiveness::Stopped { .. } => 2,
            PeerLiveness::Gone => 3,
        }
    }
}

/// Refuses at once when `who`'s node (`node_name`) belongs to a process of another user:
/// iceoryx2 0.10 creates every file for its owner alone, so the peer could not open this
/// process's request segment and would never answer (root included: its own files are
/// root's, 0600). Without the check the only symptom is a timeout.
pub fn check_peer_user(
    node_name: &str,
    who: &'static str,
    namespace: &str,
) -> Result<(), TransportError> {
    use std::os::unix::fs::MetadataExt;
    let Some(pid) = node_pid(node_name) else {
        return Ok(());
    };
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    match std::fs::metadata(format!("/proc/{pid}")) {
        Ok(m) if m.uid() != me => Err(TransportError::PeerUser {
            who,
            namespace: namespace.to_string(),
            pid,
            owner: user_name(m.uid()),
            me: user_name(me),
        }),
        _ => Ok(()),
    }
}

/// Where iceoryx2 keeps its files (its config's root path).
fn root_path() -> String {
    iceoryx2::config::Config::global_config()
        .global
        .root_path()
        .to_string()
}

/// Whether this user owns iceoryx2's root directory (or it does not exist yet, or we are root).
fn root_is_ours() -> bool {
    use std::os::unix::fs::MetadataExt;
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    me == 0
        || std::fs::metadata(root_path())
            .map(|m| m.uid() == me)
            .unwrap_or(true)
}

fn owner_of(path: &str) -> String {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(path).map_or_else(|_| "?".into(), |m| user_name(m.uid()))
}

/// The user's name, or `#UID` (as sudo takes it) when it has none.
fn user_name(uid: u32) -> String {
    let mut buf = vec![0u8; 4096];
    let mut pwd: libc::passwd = unsafe { std::mem::zeroed() };
    let mut out: *mut libc::passwd = std::ptr::null_mut();
    // SAFETY: getpwuid_r writes into `pwd` and `buf`, both valid and sized as passed.
    let rc = unsafe {
        libc::getpwuid_r(
            uid,
            &mut pwd,
            buf.as_mut_ptr() as *mut libc::c_char,
            buf.len(),
            &mut out,
        )
    };
    if rc == 0 && !out.is_null() {
        // SAFETY: on success pw_name points into `buf`, NUL-terminated.
        let name = unsafe { std::ffi::CStr::from_ptr(pwd.pw_name) };
        name.to_string_lossy().into_owned()
    } else {
        format!("#{uid}")
    }
}

fn service_name(s: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(s).map_err(|_| TransportError::Service {
        service: s.to_string(),
        detail: "not a valid service name".into(),
    })
}

type PubSub<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;

fn publisher_error(service: &str, e: PublisherCreateError) -> TransportError {
    match e {
        PublisherCreateError::ExceedsMaxSupportedPublishers => TransportError::Full {
            service: service.into(),
            what: "publishers",
            limit: MAX_PUBLISHERS,
            hint: "another fofpidd or plant-sim serves this namespace",
        },
        other => TransportError::Service {
            service: service.into(),
            detail: format!("{other:?}"),
        },
    }
}

fn subscriber_error(service: &str, limit: usize, e: SubscriberCreateError) -> TransportError {
    match e {
        SubscriberCreateError::ExceedsMaxSupportedSubscribers => TransportError::Full {
            service: service.into(),
            what: "subscribers",
            limit,
            hint: FULL_HINT,
        },
        other => TransportError::Service {
            service: service.into(),
            detail: format!("{other:?}"),
        },
    }
}

macro_rules! pubsub {
    ($open:ident, $fn_pub:ident, $fn_sub:ident, $ty:ty, $name:ident, $max_buffer:expr, $sub_buffer:expr, $max_subs:expr) => {
        /// Opens (or creates) the service with the settings every process shares.
        fn $open(
            node: &Node<ipc::Service>,
            names: &Names,
        ) -> Result<(PubSub<$ty>, String), TransportError> {
            let n = names.$name();
            let svc = node
                .service_builder(&service_name(&n)?)
                .publish_subscribe::<$ty>()
                .subscriber_max_buffer_size($max_buffer)
                .history_size(0)
                .max_publishers(MAX_PUBLISHERS)
                .max_subscribers($max_subs)
                .max_nodes(MAX_NODES)
                .enable_safe_overflow(true)
                .open_or_create()
                .map_err(|e| pubsub_error(&n, e))?;
            Ok((svc, n))
        }
        pub fn $fn_pub(
            node: &Node<ipc::Service>,
            names: &Names,
        ) -> Result<Publisher<ipc::Service, $ty, ()>, TransportError> {
            let (svc, n) = $open(node, names)?;
            svc.publisher_builder()
                .create()
                .map_err(|e| publisher_error(&n, e))
        }
        /// A subscriber with the default buffer for its role.
        pub fn $fn_sub(
            node: &Node<ipc::Service>,
            names: &Names,
        ) -> Result<Subscriber<ipc::Service, $ty, ()>, TransportError> {
            let (svc, n) = $open(node, names)?;
            svc.subscriber_builder()
                .buffer_size($sub_buffer)
                .create()
                .map_err(|e| subscriber_error(&n, $max_subs, e))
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
    STREAM_SUBSCRIBERS
);
pubsub!(
    open_torque,
    torque_publisher,
    torque_subscriber,
    TorqueCommand,
    torque,
    STATE_BUFFER,
    TORQUE_BUFFER,
    STREAM_SUBSCRIBERS
);
pubsub!(
    open_telemetry,
    telemetry_publisher,
    telemetry_subscriber,
    Telemetry,
    telemetry,
    TELEMETRY_BUFFER,
    TELEMETRY_BUFFER,
    TELEMETRY_RUN_SUBSCRIBERS
);
pubsub!(
    open_joint_state_watch,
    joint_state_watch_publisher,
    joint_state_watcher,
    JointState,
    joint_state_watch,
    WATCH_BUFFER,
    WATCH_BUFFER,
    MAX_WATCHERS
);
pubsub!(
    open_torque_watch,
    torque_watch_publisher,
    torque_watcher,
    TorqueCommand,
    torque_watch,
    WATCH_BUFFER,
    WATCH_BUFFER,
    MAX_WATCHERS
);
pubsub!(
    open_telemetry_watch,
    telemetry_watch_publisher,
    telemetry_watcher,
    Telemetry,
    telemetry_watch,
    WATCH_BUFFER,
    WATCH_BUFFER,
    MAX_WATCHERS
);

pubsub!(
    open_run_events,
    run_event_publisher,
    run_event_subscriber,
    RunEvent,
    run_events,
    RUN_EVENT_BUFFER,
    RUN_EVENT_BUFFER,
    MAX_WATCHERS
);

/// A torque subscriber with a large buffer, for an observer (a recorder) that drains it once
/// a millisecond while a lockstep run goes as fast as it can.
pub fn torque_observer(
    node: &Node<ipc::Service>,
    names: &Names,
) -> Result<Subscriber<ipc::Service, TorqueCommand, ()>, TransportError> {
    let (svc, n) = open_torque(node, names)?;
    svc.subscriber_builder()
        .buffer_size(STATE_BUFFER)
        .create()
        .map_err(|e| subscriber_error(&n, STREAM_SUBSCRIBERS, e))
}

/// A joint-state subscriber that keeps a whole run (an observer such as the client).
pub fn joint_state_observer(
    node: &Node<ipc::Service>,
    names: &Names,
) -> Result<Subscriber<ipc::Service, JointState, ()>, TransportError> {
    let (svc, n) = open_joint_state(node, names)?;
    svc.subscriber_builder()
        .buffer_size(STATE_BUFFER)
        .create()
        .map_err(|e| subscriber_error(&n, STREAM_SUBSCRIBERS, e))
}

type ReqRes<Req, Rep> =
    iceoryx2::service::port_factory::request_response::PortFactory<ipc::Service, Req, (), Rep, ()>;

macro_rules! reqres {
    ($open:ident, $fn_server:ident, $fn_client:ident, $req:ty, $rep:ty, $name:ident) => {
        /// Opens (or creates) the service with the settings every process shares.
        fn $open(
            node: &Node<ipc::Service>,
            names: &Names,
        ) -> Result<(ReqRes<$req, $rep>, String), TransportError> {
            let n = names.$name();
            let svc = node
                .service_builder(&service_name(&n)?)
                .request_response::<$req, $rep>()
                .max_servers(1)
                .max_clients(MAX_CONTROL_CLIENTS)
                .max_nodes(MAX_NODES)
                .open_or_create()
                .map_err(|e| reqres_error(&n, e))?;
            Ok((svc, n))
        }
        /// The one server of the service; a second one means another instance is running.
        pub fn $fn_server(
            node: &Node<ipc::Service>,
            names: &Names,
        ) -> Result<Server<ipc::Service, $req, (), $rep, ()>, TransportError> {
            let (svc, n) = $open(node, names)?;
            svc.server_builder().create().map_err(|e| match e {
                ServerCreateError::ExceedsMaxSupportedServers => {
                    TransportError::AlreadyServed { service: n }
                }
                other => TransportError::Service {
                    service: n,
                    detail: format!("{other:?}"),
                },
            })
        }
        pub fn $fn_client(
            node: &Node<ipc::Service>,
            names: &Names,
        ) -> Result<Client<ipc::Service, $req, (), $rep, ()>, TransportError> {
            let (svc, n) = $open(node, names)?;
            svc.client_builder().create().map_err(|e| match e {
                ClientCreateError::ExceedsMaxSupportedClients => TransportError::Full {
                    service: n,
                    what: "clients",
                    limit: MAX_CONTROL_CLIENTS,
                    hint: FULL_HINT,
                },
                other => TransportError::Service {
                    service: n,
                    detail: format!("{other:?}"),
                },
            })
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

/// fofpidd's supervisor waits on this between polls of its control service.
pub type WakeListener = iceoryx2::port::listener::Listener<ipc::Service>;
/// A client notifies it after each request to fofpidd.
pub type WakeNotifier = iceoryx2::port::notifier::Notifier<ipc::Service>;

fn open_daemon_wake(
    node: &Node<ipc::Service>,
    names: &Names,
) -> Result<
    (
        iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
        String,
    ),
    TransportError,
> {
    let n = names.daemon_wake();
    let svc = node
        .service_builder(&service_name(&n)?)
        .event()
        .max_listeners(2)
        .max_notifiers(MAX_CONTROL_CLIENTS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| TransportError::Service {
            service: n.clone(),
            detail: format!("{e:?}"),
        })?;
    Ok((svc, n))
}

/// The supervisor's side of `NS/daemon/wake`.
pub fn daemon_wake_listener(
    node: &Node<ipc::Service>,
    names: &Names,
) -> Result<WakeListener, TransportError> {
    let (svc, n) = open_daemon_wake(node, names)?;
    svc.listener_builder()
        .create()
        .map_err(|e| TransportError::Service {
            service: n,
            detail: format!("{e:?}"),
        })
}

/// A client's side of `NS/daemon/wake`.
pub fn daemon_wake_notifier(
    node: &Node<ipc::Service>,
    names: &Names,
) -> Result<WakeNotifier, TransportError> {
    let (svc, n) = open_daemon_wake(node, names)?;
    svc.notifier_builder()
        .create()
        .map_err(|e| TransportError::Service {
            service: n,
            detail: format!("{e:?}"),
        })
}
