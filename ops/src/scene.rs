//! The three-link arm as a Foxglove 3D scene, from telemetry: the same messages for the live
//! server ([`crate::foxglove`]) and for recordings ([`crate::recording`]).
//!
//! Frames (`/tf`, `foxglove.FrameTransforms`): `world` → `link1` (θ1 about z) → `link2` (l1
//! along x, then θ2) → `link3` (l2, θ3) → `tool` (l3); the desired arm the same under
//! `desired/` with θr. Entities (`/fofpid/scene`, `foxglove.SceneUpdate`): each link as a
//! box in its own frame, a sphere at each joint, the desired arm translucent beside it, the
//! desired end-effector path of the SPEC's 10 s reference, and the actual end effector's
//! trail over the last two seconds. Eq. (5)–(6) ([`arm::kinematics`]) places the points.

use std::collections::VecDeque;

use arm::ArmParams;
use foxglove::messages::{
    line_primitive, Color, CubePrimitive, FrameTransform, FrameTransforms, LinePrimitive, Point3,
    Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3,
};
use nalgebra::Vector3 as V3;
use shm_schema::Telemetry;

pub const SCENE_TOPIC: &str = "/fofpid/scene";
pub const TF_TOPIC: &str = "/tf";
/// The fixed frame every other hangs from.
pub const WORLD: &str = "world";

/// Scene updates a second of sample time (the arm moves slowly next to 1 kHz).
pub const DEFAULT_SCENE_HZ: f64 = 30.0;
/// The trail's length, s.
const TRAIL_S: f64 = 2.0;
/// The desired path: the reference over the SPEC's run length, every 10 ms.
const PATH_S: f64 = 10.0;
const PATH_STEP_S: f64 = 0.01;

const ACTUAL: Color = Color {
    r: 0.12,
    g: 0.47,
    b: 0.71,
    a: 1.0,
};
const DESIRED: Color = Color {
    r: 0.6,
    g: 0.6,
    b: 0.6,
    a: 0.35,
};
const JOINT: Color = Color {
    r: 0.2,
    g: 0.2,
    b: 0.2,
    a: 1.0,
};
const TRAIL: Color = Color {
    r: 1.0,
    g: 0.5,
    b: 0.05,
    a: 1.0,
};
const PATH: Color = Color {
    r: 0.3,
    g: 0.3,
    b: 0.3,
    a: 0.8,
};

/// A Foxglove timestamp from Unix-epoch ns.
pub fn stamp(unix_ns: u64) -> Timestamp {
    Timestamp::new(
        (unix_ns / 1_000_000_000) as u32,
        (unix_ns % 1_000_000_000) as u32,
    )
}

fn about_z(a: f64) -> Quaternion {
    let (s, c) = (a / 2.0).sin_cos();
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: s,
        w: c,
    }
}

fn v(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

fn pose(x: f64, q: Quaternion) -> Pose {
    Pose {
        position: Some(v(x, 0.0, 0.0)),
        orientation: Some(q),
    }
}

/// Decimates a run's telemetry to scene updates and keeps the trail.
pub struct Scene {
    params: ArmParams,
    every_s: f64,
    next_t: Option<(u64, f64)>,
    trail: VecDeque<(f64, Point3)>,
    path: Vec<Point3>,
}

impl Scene {
    /// `hz`: scene updates per second of sample time (0.1-1000).
    pub fn new(params: ArmParams, hz: f64) -> Scene {
        let n = (PATH_S / PATH_STEP_S).round() as usize;
        let path = (0..=n)
            .map(|k| {
                let (x, y) = arm::kinematics::end_effector(
                    &params,
                    &arm::reference::theta(k as f64 * PATH_STEP_S),
                );
                Point3 { x, y, z: 0.0 }
            })
            .collect();
        Scene {
            params,
            every_s: 1.0 / hz,
            next_t: None,
            trail: VecDeque::new(),
            path,
        }
    }

    /// Whether `t` is due for a scene update (the first sample of each run, then every
    /// 1/hz of sample time); folds its end effector into the trail either way.
    pub fn due(&mut self, t: &Telemetry) -> bool {
        if !t.q.iter().all(|x| x.is_finite()) || !t.t.is_finite() {
            return false;
        }
        let (x, y) = arm::kinematics::end_effector(&self.params, &V3::from(t.q));
        let due = match self.next_t {
            Some((run, next)) if run == t.run_id => t.t + 1e-9 >= next,
            _ => {
                self.trail.clear();
                true
            }
        };
        if due {
            self.trail.push_back((t.t, Point3 { x, y, z: 0.0 }));
            while self.trail.front().is_some_and(|(t0, _)| t.t - t0 > TRAIL_S) {
                self.trail.pop_front();
            }
            // On a grid of 1/hz from the run's first update, whatever samples were lost.
            let mut next = self
                .next_t
                .filter(|(r, _)| *r == t.run_id)
                .map_or(t.t, |n| n.1);
            while next <= t.t + 1e-9 {
                next += self.every_s;
            }
            self.next_t = Some((t.run_id, next));
        }
        due
    }

    /// The joint frames of the actual and the desired arm at `t` (stamped `unix_ns`).
    pub fn transforms(&self, t: &Telemetry, unix_ns: u64) -> FrameTransforms {
        let l = self.params.l;
        let mut transforms = Vec::with_capacity(8);
        for (prefix, angles) in [("", t.q), ("desired/", t.theta_r)] {
            let frame = |name: &str| {
                if name == WORLD {
                    WORLD.to_string()
                } else {
                    format!("{prefix}{name}")
                }
            };
            let chain = [
                (WORLD, "link1", 0.0, angles[0]),
                ("link1", "link2", l[0], angles[1]),
                ("link2", "link3", l[1], angles[2]),
                ("link3", "tool", l[2], 0.0),
            ];
            for (parent, child, along, angle) in chain {
                transforms.push(FrameTransform {
                    timestamp: Some(stamp(unix_ns)),
                    parent_frame_id: frame(parent),
                    child_frame_id: frame(child),
                    translation: Some(v(along, 0.0, 0.0)),
                    rotation: Some(about_z(if angle.is_finite() { angle } else { 0.0 })),
                });
            }
        }
        FrameTransforms { transforms }
    }

    /// The arm, the desired arm, the desired path and the trail at `t` (stamped `unix_ns`).
    pub fn update(&self, unix_ns: u64) -> SceneUpdate {
        let l = self.params.l;
        let mut entities = Vec::with_capacity(8);
        for (prefix, color, id) in [("", ACTUAL, "arm"), ("desired/", DESIRED, "desired_arm")] {
            for (i, len) in l.iter().enumerate() {
                let width = 0.05 - 0.01 * i as f64;
                entities.push(SceneEntity {
                    timestamp: Some(stamp(unix_ns)),
                    frame_id: format!("{prefix}link{}", i + 1),
                    id: format!("{id}/link{}", i + 1),
                    frame_locked: true,
                    cubes: vec![CubePrimitive {
                        pose: Some(pose(len / 2.0, about_z(0.0))),
                        size: Some(v(*len, width, width)),
                        color: Some(color),
                    }],
                    spheres: vec![SpherePrimitive {
                        pose: Some(pose(0.0, about_z(0.0))),
                        size: Some(v(width * 1.6, width * 1.6, width * 1.6)),
                        color: Some(if prefix.is_empty() { JOINT } else { DESIRED }),
                    }],
                    ..Default::default()
                });
            }
        }
        let line = |points: Vec<Point3>, color: Color, thickness: f64| LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: Some(pose(0.0, about_z(0.0))),
            thickness,
            scale_invariant: true,
            points,
            color: Some(color),
            ..Default::default()
        };
        entities.push(SceneEntity {
            timestamp: Some(stamp(unix_ns)),
            frame_id: WORLD.into(),
            id: "desired_path".into(),
            lines: vec![line(self.path.clone(), PATH, 1.5)],
            ..Default::default()
        });
        entities.push(SceneEntity {
            timestamp: Some(stamp(unix_ns)),
            frame_id: WORLD.into(),
            id: "trail".into(),
            lines: vec![line(self.trail.iter().map(|p| p.1).collect(), TRAIL, 3.0)],
            ..Default::default()
        });
        SceneUpdate {
            deletions: vec![],
            entities,
        }
    }
}
