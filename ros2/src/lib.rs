//! The ROS 2 side of the system, kept apart from the DDS stack so it builds and is tested
//! everywhere: the ROS 2 messages the bridge publishes, as plain serde structs in the field
//! order of their `.msg` files (CDR encodes fields in order, nothing else), how the system's
//! payloads become them, and which requests from ROS 2 the bridge carries out.
//!
//! The bridge process itself (`src/main.rs`, with `--features dds`) reads the watchers'
//! services — it never touches the cycle's own ports — and speaks DDS through ros2-client.

pub mod msgs;
pub mod requests;

use shm_schema::{JointState as WireState, Telemetry, TorqueCommand};

/// The joints' names, as in a URDF of the arm.
pub const JOINT_NAMES: [&str; 3] = ["joint1", "joint2", "joint3"];

/// A run time `t` (s) as a ROS time stamp: the bridge stamps every message with the run's own
/// clock, as a simulator's `/clock` would, so a message names its sample exactly.
pub fn stamp(t: f64) -> msgs::Time {
    let t = if t.is_finite() && t >= 0.0 { t } else { 0.0 };
    let sec = t.floor();
    let nanosec = ((t - sec) * 1e9).round().min(999_999_999.0);
    msgs::Time {
        sec: sec.min(i32::MAX as f64) as i32,
        nanosec: nanosec as u32,
    }
}

fn joint_state(
    t: f64,
    position: [f64; 3],
    velocity: Vec<f64>,
    effort: Vec<f64>,
) -> msgs::JointState {
    msgs::JointState {
        header: msgs::Header {
            stamp: stamp(t),
            frame_id: String::new(),
        },
        name: JOINT_NAMES.iter().map(|n| n.to_string()).collect(),
        position: position.to_vec(),
        velocity,
        effort,
    }
}

/// `/joint_states`: a joint state as the plant's sensors measured it.
pub fn measured(s: &WireState) -> msgs::JointState {
    joint_state(s.t, s.q, s.dq.to_vec(), Vec::new())
}

/// `/fofpid/desired_joint_states`: the reference θd the controller tracked at that state.
pub fn desired(t: &Telemetry) -> msgs::JointState {
    joint_state(t.t, t.theta_r, Vec::new(), Vec::new())
}

/// `/fofpid/torque`: the commanded torques, N·m, labelled by joint; `state_seq` in
/// `data_offset`'s place would be a misuse, so the answered state goes in the label.
pub fn torque(c: &TorqueCommand) -> msgs::Float64MultiArray {
    msgs::Float64MultiArray {
        layout: msgs::MultiArrayLayout {
            dim: vec![msgs::MultiArrayDimension {
                label: format!("tau[joint1..joint3] answering state {}", c.answers_seq),
                size: 3,
                stride: 3,
            }],
            data_offset: 0,
        },
        data: c.tau.to_vec(),
    }
}

/// The tool's path: one pose every [`PATH_EVERY`] states, the last [`PATH_POSES`] of them.
pub struct EndEffectorPath {
    poses: std::collections::VecDeque<msgs::PoseStamped>,
    run_id: u64,
}

/// A pose every 20 states (50 Hz)...
pub const PATH_EVERY: u64 = 20;
/// ...for the last 10 s.
pub const PATH_POSES: usize = 500;

impl Default for EndEffectorPath {
    fn default() -> Self {
        EndEffectorPath {
            poses: std::collections::VecDeque::with_capacity(PATH_POSES),
            run_id: 0,
        }
    }
}

impl EndEffectorPath {
    /// Takes state `s` into the path (a new run starts a new path).
    pub fn push(&mut self, s: &WireState) {
        if s.run_id != self.run_id {
            self.poses.clear();
            self.run_id = s.run_id;
        }
        if !s.seq.is_multiple_of(PATH_EVERY) || s.q.iter().any(|q| !q.is_finite()) {
            return;
        }
        let (x, y) =
            arm::kinematics::end_effector(&arm::ArmParams::NOMINAL, &nalgebra::Vector3::from(s.q));
        if self.poses.len() == PATH_POSES {
            self.poses.pop_front();
        }
        self.poses.push_back(msgs::PoseStamped {
            header: world(stamp(s.t)),
            pose: msgs::Pose {
                position: msgs::Point { x, y, z: 0.0 },
                orientation: msgs::Quaternion {
                    w: 1.0,
                    ..Default::default()
                },
            },
        });
    }

    /// The path so far, as nav_msgs/Path in frame `world`.
    pub fn message(&self) -> msgs::Path {
        let t = self
            .poses
            .back()
            .map_or(msgs::Time::default(), |p| p.header.stamp);
        msgs::Path {
            header: world(t),
            poses: self.poses.iter().cloned().collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.poses.len()
    }

    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }
}

/// A header in the arm's frame, `world`.
fn world(stamp: msgs::Time) -> msgs::Header {
    msgs::Header {
        stamp,
        frame_id: "world".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_the_run_time() {
        assert_eq!(
            stamp(1.234),
            msgs::Time {
                sec: 1,
                nanosec: 234_000_000
            }
        );
        assert_eq!(stamp(0.0), msgs::Time { sec: 0, nanosec: 0 });
        assert_eq!(stamp(f64::NAN), msgs::Time { sec: 0, nanosec: 0 });
        // Each state's time (k × 1 ms) comes back as exactly k ms.
        for k in [1u64, 999, 5_000, 9_999, 10_000] {
            let s = stamp(k as f64 * arm::TS);
            assert_eq!(s.sec as u64 * 1000 + s.nanosec as u64 / 1_000_000, k);
            assert_eq!(s.nanosec % 1_000_000, 0);
        }
    }

    #[test]
    fn the_path_keeps_the_last_ten_seconds_of_one_run() {
        let mut p = EndEffectorPath::default();
        let state = |run_id, seq: u64| WireState {
            run_id,
            seq,
            t: seq as f64 * arm::TS,
            q: [0.0, 0.0, 0.0],
            ..Default::default()
        };
        for k in 0..=20_000 {
            p.push(&state(1, k));
        }
        assert_eq!(p.len(), PATH_POSES);
        let m = p.message();
        assert_eq!(m.header.frame_id, "world");
        assert_eq!(m.header.stamp, stamp(20.0));
        // Straight out along x: the links' lengths summed.
        let x = m.poses[0].pose.position.x;
        let p0 = arm::ArmParams::NOMINAL;
        assert!((x - p0.l.iter().sum::<f64>()).abs() < 1e-12, "{x}");
        p.push(&state(2, 0));
        assert_eq!(p.len(), 1, "a new run starts a new path");
    }

    #[test]
    fn a_measured_state_keeps_its_angles() {
        let s = WireState {
            seq: 7,
            t: 0.007,
            q: [0.1, -0.2, 0.3],
            dq: [1.0, 2.0, 3.0],
            ..Default::default()
        };
        let m = measured(&s);
        assert_eq!(m.position, vec![0.1, -0.2, 0.3]);
        assert_eq!(m.velocity, vec![1.0, 2.0, 3.0]);
        assert_eq!(m.name, vec!["joint1", "joint2", "joint3"]);
        assert_eq!(
            m.header.stamp,
            msgs::Time {
                sec: 0,
                nanosec: 7_000_000
            }
        );
    }
}
