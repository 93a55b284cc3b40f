#!/usr/bin/env python3
"""An independent ROS 2 peer for fofpid-ros2's end-to-end test: Eclipse Cyclone DDS (the
`cyclonedds` package from PyPI, no ROS installation), with the ROS 2 type and topic names.

It reads /joint_states until the states stop, and, a few seconds after the first one, sends
each --request on /fofpid/request and waits for its answer on /fofpid/reply; it keeps the
newest /fofpid/end_effector_path and /diagnostics. Writes JSON: {"states": [[sec, nanosec,
q1, q2, q3], ...], "replies": [...], "first_state_s": ..., "path": ..., "diagnostics": [...]}.
"""

import argparse
import json
import signal
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import byte, float64, int32, sequence, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header
    pose: Pose


@dataclass
class Path(IdlStruct, typename="nav_msgs::msg::dds_::Path_"):
    header: Header
    poses: sequence[PoseStamped]


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str
    value: str


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: byte
    name: str
    message: str
    hardware_id: str
    values: sequence[KeyValue]


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header
    status: sequence[DiagnosticStatus]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--request", action="append", default=[])
    ap.add_argument("--after", type=float, default=3.0, help="s after the first state")
    ap.add_argument("--quiet-end", type=float, default=2.0, help="no state for this long: done")
    ap.add_argument("--limit", type=float, default=60.0, help="give up after this long, s")
    a = ap.parse_args()

    dp = DomainParticipant(0)
    sensor = Qos(
        Policy.Reliability.BestEffort,
        Policy.Durability.Volatile,
        Policy.History.KeepLast(1000),
    )
    reliable = Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(10),
    )
    states = DataReader(dp, Topic(dp, "rt/joint_states", JointState), qos=sensor)
    replies = DataReader(dp, Topic(dp, "rt/fofpid/reply", String), qos=reliable)
    requests = DataWriter(dp, Topic(dp, "rt/fofpid/request", String), qos=reliable)
    latched = Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(1),
    )
    paths = DataReader(dp, Topic(dp, "rt/fofpid/end_effector_path", Path), qos=latched)
    diagnostics = DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray), qos=latched)

    # SIGTERM (a benchmark ending it) still writes what was read.
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    got, answers = [], []
    start = time.monotonic()
    try:
        read(a, states, replies, requests, got, answers, paths, diagnostics)
    except KeyboardInterrupt:
        pass
    first = getattr(read, "first", None)
    json.dump(
        {
            "states": got,
            "replies": answers,
            "first_state_s": None if first is None else first - start,
            "path": getattr(read, "path", None),
            "diagnostics": getattr(read, "diagnostics", []),
        },
        open(a.out, "w"),
    )
    print(f"peer: {len(got)} states, {len(answers)} replies", file=sys.stderr)


def read(a, states, replies, requests, got, answers, paths, diagnostics):
    start = time.monotonic()
    read.first = None
    first = None
    last = None
    pending = list(a.request)
    waiting = None
    while time.monotonic() - start < a.limit:
        for s in states.take(N=1000):
            # A writer that leaves sends an invalid sample (dispose/unregister): not a state.
            if not isinstance(s, JointState):
                continue
            now = time.monotonic()
            first = first or now
            read.first = first
            last = now
            got.append([s.header.stamp.sec, s.header.stamp.nanosec] + list(s.position))
        for p in paths.take(N=10):
            if isinstance(p, Path) and p.poses:
                last_pose = p.poses[-1]
                read.path = {
                    "poses": len(p.poses),
                    "last": [
                        last_pose.header.stamp.sec,
                        last_pose.header.stamp.nanosec,
                        last_pose.pose.position.x,
                        last_pose.pose.position.y,
                    ],
                    "frame_id": p.header.frame_id,
                }
        for d in diagnostics.take(N=10):
            if isinstance(d, DiagnosticArray):
                # The newest array, each status as {name, level, message, values: {key: value}}.
                read.diagnostics = [
                    {
                        "name": st.name,
                        "level": int(st.level),
                        "message": st.message,
                        "values": {kv.key: kv.value for kv in st.values},
                    }
                    for st in d.status
                ]
        for r in replies.take(N=10):
            if not isinstance(r, String):
                continue
            answers.append(json.loads(r.data))
            waiting = None
        now = time.monotonic()
        if first and waiting is None and pending and now - first > a.after:
            waiting = pending.pop(0)
            requests.write(String(data=waiting))
        if last and now - last > a.quiet_end and not pending and waiting is None:
            break
        time.sleep(0.002)


if __name__ == "__main__":
    main()
