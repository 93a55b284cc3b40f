//! The ROS 2 messages the bridge speaks, field for field in the order of their `.msg`
//! definitions (CDR, ROS 2's wire encoding, is the fields in order). Their DDS type names are
//! ROS 2's: `sensor_msgs::msg::dds_::JointState_` for `sensor_msgs/msg/JointState`, and so on;
//! [`TYPES`] lists what each topic carries.

use serde::{Deserialize, Serialize};

/// builtin_interfaces/msg/Time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

/// std_msgs/msg/Header.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// sensor_msgs/msg/JointState.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// std_msgs/msg/MultiArrayDimension.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    pub label: String,
    pub size: u32,
    pub stride: u32,
}

/// std_msgs/msg/MultiArrayLayout.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    pub dim: Vec<MultiArrayDimension>,
    pub data_offset: u32,
}

/// std_msgs/msg/Float64MultiArray.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    pub layout: MultiArrayLayout,
    pub data: Vec<f64>,
}

/// std_msgs/msg/String.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StringMsg {
    pub data: String,
}

/// diagnostic_msgs/msg/KeyValue.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

/// diagnostic_msgs/msg/DiagnosticStatus; `level` is OK 0, WARN 1, ERROR 2, STALE 3.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}

/// diagnostic_msgs/msg/DiagnosticArray.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}

pub const OK: u8 = 0;
pub const WARN: u8 = 1;
pub const ERROR: u8 = 2;
pub const STALE: u8 = 3;

/// geometry_msgs/msg/Point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// geometry_msgs/msg/Quaternion.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

/// geometry_msgs/msg/Pose.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// geometry_msgs/msg/PoseStamped.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// nav_msgs/msg/Path.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Path {
    pub header: Header,
    pub poses: Vec<PoseStamped>,
}

/// A topic the bridge serves: its ROS name, ROS type (package, name), and QoS.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TopicSpec {
    pub name: &'static str,
    pub package: &'static str,
    pub type_name: &'static str,
    pub qos: Qos,
    pub direction: Direction,
    pub what: &'static str,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Qos {
    /// ROS's sensor-data profile: best effort, volatile, keep last 10.
    SensorData,
    /// Reliable, transient local, keep last 1: the latest state for a late joiner.
    State,
    /// Reliable, volatile, keep last 10: requests and their replies.
    Reliable,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    Publish,
    Subscribe,
}

pub const JOINT_STATES: TopicSpec = TopicSpec {
    name: "/joint_states",
    package: "sensor_msgs",
    type_name: "JointState",
    qos: Qos::SensorData,
    direction: Direction::Publish,
    what: "the joint angles and rates the plant's sensors measured, stamped with the run time",
};
pub const DESIRED: TopicSpec = TopicSpec {
    name: "/fofpid/desired_joint_states",
    package: "sensor_msgs",
    type_name: "JointState",
    qos: Qos::SensorData,
    direction: Direction::Publish,
    what: "the reference θd the controller tracked at each state (positions only)",
};
pub const TORQUE: TopicSpec = TopicSpec {
    name: "/fofpid/torque",
    package: "std_msgs",
    type_name: "Float64MultiArray",
    qos: Qos::SensorData,
    direction: Direction::Publish,
    what: "the torques fofpidd commanded, N·m, joints 1–3",
};
pub const PATH: TopicSpec = TopicSpec {
    name: "/fofpid/end_effector_path",
    package: "nav_msgs",
    type_name: "Path",
    qos: Qos::State,
    direction: Direction::Publish,
    what: "the tool's path in the arm's plane (frame `world`, z = 0) over the last 10 s, for RViz, 10 Hz",
};
pub const DIAGNOSTICS: TopicSpec = TopicSpec {
    name: "/diagnostics",
    package: "diagnostic_msgs",
    type_name: "DiagnosticArray",
    qos: Qos::State,
    direction: Direction::Publish,
    what: "fofpidd's and plant-sim's state, message and fault, plant-sim's plant file, and fofpidd's timing p50/p99/max, once a second",
};
pub const REQUEST: TopicSpec = TopicSpec {
    name: "/fofpid/request",
    package: "std_msgs",
    type_name: "String",
    qos: Qos::Reliable,
    direction: Direction::Subscribe,
    what:
        "a command line for fofpidctl: `status`, `switch …`, `set …`, `stop`, `run …` (see --help)",
};
pub const REPLY: TopicSpec = TopicSpec {
    name: "/fofpid/reply",
    package: "std_msgs",
    type_name: "String",
    qos: Qos::Reliable,
    direction: Direction::Publish,
    what: "JSON for each request: the request, ok, the exit code, and fofpidctl's output (a refusal is fofpidd's own text)",
};

/// Every topic, for `--help`, the README and the tests.
pub const TYPES: [TopicSpec; 7] = [
    JOINT_STATES,
    DESIRED,
    TORQUE,
    PATH,
    DIAGNOSTICS,
    REQUEST,
    REPLY,
];

impl TopicSpec {
    /// The DDS type name ROS 2 gives the type (`sensor_msgs::msg::dds_::JointState_`).
    pub fn dds_type(&self) -> String {
        format!("{}::msg::dds_::{}_", self.package, self.type_name)
    }
    /// The DDS topic name (`rt/joint_states`).
    pub fn dds_topic(&self) -> String {
        format!("rt{}", self.name)
    }
}
