#!/usr/bin/env python3
"""An independent ROS 2 peer for reckon's live tests: Eclipse Cyclone DDS (PyPI `cyclonedds`)
with message classes written here from the ROS 2 .msg definitions.

    cyclone_peer.py drive REC.mcap --rate 4 --topics /odometry/wheel /imu --out live.csv
        replays the topics of an MCAP (raw CDR payloads, decoded into Cyclone's own classes
        and re-serialized by Cyclone) with /clock at REC's log time before each message, paced
        at --rate, while collecting /odometry/filtered into CSV `t,x,y,yaw`; then keeps
        listening --linger seconds.
    cyclone_peer.py listen --out live.csv --seconds 60 [--idle 5]
        only collects /odometry/filtered.
    cyclone_peer.py synth --seconds 30 --imu-hz 100 --odom-hz 50
        publishes live-stamped /imu and /odometry/wheel (the benchmark's load).

Every loop is bounded in time.
"""

import argparse
import math
import sys
import time
from dataclasses import dataclass

import cyclonedds.idl.annotations as annotate
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int8, int32, sequence, uint8, uint16, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


def ros(pkg, name):
    return f"{pkg}::msg::dds_::{name}_"


@dataclass
@annotate.final
class Time(IdlStruct, typename=ros("builtin_interfaces", "Time")):
    sec: int32
    nanosec: uint32


@dataclass
@annotate.final
class Header(IdlStruct, typename=ros("std_msgs", "Header")):
    stamp: Time
    frame_id: str


@dataclass
@annotate.final
class Vector3(IdlStruct, typename=ros("geometry_msgs", "Vector3")):
    x: float64
    y: float64
    z: float64


@dataclass
@annotate.final
class Point(IdlStruct, typename=ros("geometry_msgs", "Point")):
    x: float64
    y: float64
    z: float64


@dataclass
@annotate.final
class Quaternion(IdlStruct, typename=ros("geometry_msgs", "Quaternion")):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
@annotate.final
class Pose(IdlStruct, typename=ros("geometry_msgs", "Pose")):
    position: Point
    orientation: Quaternion


@dataclass
@annotate.final
class PoseWithCovariance(IdlStruct, typename=ros("geometry_msgs", "PoseWithCovariance")):
    pose: Pose
    covariance: array[float64, 36]


@dataclass
@annotate.final
class Twist(IdlStruct, typename=ros("geometry_msgs", "Twist")):
    linear: Vector3
    angular: Vector3


@dataclass
@annotate.final
class TwistWithCovariance(IdlStruct, typename=ros("geometry_msgs", "TwistWithCovariance")):
    twist: Twist
    covariance: array[float64, 36]


@dataclass
@annotate.final
class Odometry(IdlStruct, typename=ros("nav_msgs", "Odometry")):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


@dataclass
@annotate.final
class Imu(IdlStruct, typename=ros("sensor_msgs", "Imu")):
    header: Header
    orientation: Quaternion
    orientation_covariance: array[float64, 9]
    angular_velocity: Vector3
    angular_velocity_covariance: array[float64, 9]
    linear_acceleration: Vector3
    linear_acceleration_covariance: array[float64, 9]


@dataclass
@annotate.final
class TwistWithCovarianceStamped(IdlStruct,
                                 typename=ros("geometry_msgs", "TwistWithCovarianceStamped")):
    header: Header
    twist: TwistWithCovariance


@dataclass
@annotate.final
class JointState(IdlStruct, typename=ros("sensor_msgs", "JointState")):
    header: Header
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]


@dataclass
@annotate.final
class Transform(IdlStruct, typename=ros("geometry_msgs", "Transform")):
    translation: Vector3
    rotation: Quaternion


@dataclass
@annotate.final
class TransformStamped(IdlStruct, typename=ros("geometry_msgs", "TransformStamped")):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
@annotate.final
class TFMessage(IdlStruct, typename=ros("tf2_msgs", "TFMessage")):
    transforms: sequence[TransformStamped]


@dataclass
@annotate.final
class NavSatStatus(IdlStruct, typename=ros("sensor_msgs", "NavSatStatus")):
    status: int8
    service: uint16


@dataclass
@annotate.final
class NavSatFix(IdlStruct, typename=ros("sensor_msgs", "NavSatFix")):
    header: Header
    status: NavSatStatus
    latitude: float64
    longitude: float64
    altitude: float64
    position_covariance: array[float64, 9]
    position_covariance_type: uint8


@dataclass
@annotate.final
class Clock(IdlStruct, typename=ros("rosgraph_msgs", "Clock")):
    clock: Time


TYPES = {
    "nav_msgs/msg/Odometry": Odometry,
    "sensor_msgs/msg/Imu": Imu,
    "geometry_msgs/msg/TwistWithCovarianceStamped": TwistWithCovarianceStamped,
    "sensor_msgs/msg/JointState": JointState,
    "tf2_msgs/msg/TFMessage": TFMessage,
    "sensor_msgs/msg/NavSatFix": NavSatFix,
}

RELIABLE = Qos(Policy.Reliability.Reliable(duration(seconds=1)),
               Policy.History.KeepLast(100), Policy.Durability.Volatile)
BEST_EFFORT = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1),
                  Policy.Durability.Volatile)
LATCHED = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1),
              Policy.Durability.TransientLocal)


class Collector:
    """Collects /odometry/filtered into rows (t, x, y, yaw)."""

    def __init__(self, dp, topic):
        self.reader = DataReader(dp, Topic(dp, "rt" + topic, Odometry), qos=RELIABLE)
        self.rows = []
        self.last = None

    def poll(self):
        for s in self.reader.take(N=100):
            if not isinstance(s, Odometry):  # InvalidSample when a writer leaves
                continue
            q = s.pose.pose.orientation
            yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
            t = s.header.stamp.sec + s.header.stamp.nanosec * 1e-9
            self.rows.append((t, s.pose.pose.position.x, s.pose.pose.position.y, yaw))
            self.last = time.monotonic()

    def write(self, path):
        with open(path, "w") as f:
            f.write("t,x,y,yaw\n")
            for r in self.rows:
                f.write("%.9f,%.9f,%.9f,%.9f\n" % r)


def drive(args):
    from mcap.reader import make_reader

    dp = DomainParticipant(0)
    col = Collector(dp, args.listen)
    clock_w = DataWriter(dp, Topic(dp, "rt/clock", Clock), qos=BEST_EFFORT)
    writers = {}
    with open(args.recording, "rb") as f:
        msgs = []
        for schema, channel, message in make_reader(f).iter_messages(topics=args.topics):
            msgs.append((message.log_time, channel.topic, schema.name, bytes(message.data)))
    msgs.sort(key=lambda m: m[0])
    for _, topic, ty, _ in msgs:
        if topic not in writers:
            cls = TYPES[ty]
            qos = LATCHED if topic == "/tf_static" else RELIABLE
            writers[topic] = (cls, DataWriter(dp, Topic(dp, "rt" + topic, cls), qos=qos))
    time.sleep(args.wait)  # discovery
    t0 = msgs[0][0]
    w0 = time.monotonic()
    deadline = w0 + (msgs[-1][0] - t0) * 1e-9 / args.rate + args.timeout
    last_clock = None
    for log_time, topic, _, data in msgs:
        due = w0 + (log_time - t0) * 1e-9 / args.rate
        while True:
            now = time.monotonic()
            if now >= due or now > deadline:
                break
            col.poll()
            time.sleep(min(due - now, 0.002))
        if last_clock != log_time:
            clock_w.write(Clock(clock=Time(sec=log_time // 10**9, nanosec=log_time % 10**9)))
            last_clock = log_time
        cls, w = writers[topic]
        w.write(cls.deserialize(data))
    end = time.monotonic() + args.linger
    while time.monotonic() < end:
        col.poll()
        time.sleep(0.01)
    col.write(args.out)
    print(f"cyclone peer: sent {len(msgs)} messages on {len(writers)} topics, "
          f"received {len(col.rows)} on {args.listen}")


def synth(args):
    """Publishes /imu and /odometry/wheel stamped with the system time at fixed rates (a
    vehicle driving a circle at 1 m/s, 0.1 rad/s), and /tf_static base_link -> imu_link."""
    dp = DomainParticipant(0)
    imu_w = DataWriter(dp, Topic(dp, "rt/imu", Imu), qos=RELIABLE)
    odom_w = DataWriter(dp, Topic(dp, "rt/odometry/wheel", Odometry), qos=RELIABLE)
    tf_w = DataWriter(dp, Topic(dp, "rt/tf_static", TFMessage), qos=LATCHED)
    time.sleep(args.wait)

    def stamp():
        ns = time.time_ns()
        return Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="")

    q0 = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    tf_w.write(TFMessage(transforms=[TransformStamped(
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id="base_link"),
        child_frame_id="imu_link",
        transform=Transform(translation=Vector3(x=0.0, y=0.0, z=0.0), rotation=q0))]))
    cov9 = [0.0] * 9
    cov9[0] = cov9[4] = cov9[8] = 1e-4
    cov36 = [0.0] * 36
    for i in range(6):
        cov36[7 * i] = 1e-3
    zero = Vector3(x=0.0, y=0.0, z=0.0)
    start = time.monotonic()
    n_imu = n_odom = 0
    while True:
        el = time.monotonic() - start
        if el >= args.seconds:
            break
        if n_imu <= el * args.imu_hz:
            h = stamp()
            h.frame_id = "imu_link"
            imu_w.write(Imu(header=h, orientation=q0, orientation_covariance=[-1.0] + [0.0] * 8,
                            angular_velocity=Vector3(x=0.0, y=0.0, z=0.1),
                            angular_velocity_covariance=cov9,
                            linear_acceleration=Vector3(x=0.0, y=0.1, z=9.81),
                            linear_acceleration_covariance=cov9))
            n_imu += 1
        if n_odom <= el * args.odom_hz:
            h = stamp()
            h.frame_id = "odom"
            odom_w.write(Odometry(
                header=h, child_frame_id="base_link",
                pose=PoseWithCovariance(pose=Pose(position=Point(x=0.0, y=0.0, z=0.0),
                                                  orientation=q0), covariance=cov36),
                twist=TwistWithCovariance(twist=Twist(linear=Vector3(x=1.0, y=0.0, z=0.0),
                                                      angular=Vector3(x=0.0, y=0.0, z=0.1)),
                                          covariance=cov36)))
            n_odom += 1
        nxt = min(n_imu / args.imu_hz, n_odom / args.odom_hz)
        time.sleep(max(0.0, min(nxt - (time.monotonic() - start), 0.005)))
    print(f"cyclone peer: sent {n_imu} /imu and {n_odom} /odometry/wheel in {args.seconds} s")


def listen(args):
    dp = DomainParticipant(0)
    col = Collector(dp, args.listen)
    end = time.monotonic() + args.seconds
    while time.monotonic() < end:
        col.poll()
        if args.idle and col.last and time.monotonic() - col.last > args.idle:
            break
        time.sleep(0.005)
    col.write(args.out)
    print(f"cyclone peer: received {len(col.rows)} on {args.listen}")


def main():
    p = argparse.ArgumentParser()
    sp = p.add_subparsers(dest="cmd", required=True)
    d = sp.add_parser("drive")
    d.add_argument("recording")
    d.add_argument("--rate", type=float, default=1.0)
    d.add_argument("--topics", nargs="+", required=True)
    d.add_argument("--listen", default="/odometry/filtered")
    d.add_argument("--out", required=True)
    d.add_argument("--wait", type=float, default=2.0)
    d.add_argument("--linger", type=float, default=2.0)
    d.add_argument("--timeout", type=float, default=30.0)
    l = sp.add_parser("listen")
    l.add_argument("--listen", default="/odometry/filtered")
    l.add_argument("--out", required=True)
    l.add_argument("--seconds", type=float, default=60.0)
    l.add_argument("--idle", type=float, default=0.0)
    s = sp.add_parser("synth")
    s.add_argument("--seconds", type=float, default=30.0)
    s.add_argument("--imu-hz", type=float, default=100.0)
    s.add_argument("--odom-hz", type=float, default=50.0)
    s.add_argument("--wait", type=float, default=2.0)
    a = p.parse_args()
    {"drive": drive, "listen": listen, "synth": synth}[a.cmd](a)


if __name__ == "__main__":
    sys.exit(main())
