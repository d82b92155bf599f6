#!/usr/bin/env python3
"""Writes the golden CDR payloads the reckon-ros2 tests compare reckon-io's encoder against.

The bytes come from PyPI `rosbags` (its bundled ROS 2 Jazzy message definitions and CDR
serializer), an implementation independent of reckon. Every floating-point field gets the next
value of the counter `v(k) = k * 0.25 - 7.5` (k = 0, 1, ... in .msg field order, arrays
row-major), so the Rust test rebuilds the same message from the same rule. Run once:

    python3 -m venv /tmp/v && /tmp/v/bin/pip install rosbags==0.11.9
    /tmp/v/bin/python crates/reckon-ros2/scripts/golden_cdr.py crates/reckon-ros2/fixtures/golden_cdr.txt

Output: one line per message, `TYPE HEX` (TYPE as pkg/msg/Name, HEX the whole payload,
encapsulation header included). With `--check FILE` it regenerates and compares instead.
"""

import sys

import numpy as np
from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types


class Counter:
    def __init__(self):
        self.k = 0

    def f(self):
        v = self.k * 0.25 - 7.5
        self.k += 1
        return v

    def arr(self, n):
        return np.array([self.f() for _ in range(n)], dtype=np.float64)


def time(sec, nanosec):
    return T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def header(sec, nanosec, frame):
    return T["std_msgs/msg/Header"](stamp=time(sec, nanosec), frame_id=frame)


def vec3(c):
    return T["geometry_msgs/msg/Vector3"](x=c.f(), y=c.f(), z=c.f())


def point(c):
    return T["geometry_msgs/msg/Point"](x=c.f(), y=c.f(), z=c.f())


def quat(c):
    return T["geometry_msgs/msg/Quaternion"](x=c.f(), y=c.f(), z=c.f(), w=c.f())


def pose(c):
    return T["geometry_msgs/msg/Pose"](position=point(c), orientation=quat(c))


def twist(c):
    return T["geometry_msgs/msg/Twist"](linear=vec3(c), angular=vec3(c))


def messages():
    out = []
    c = Counter()
    out.append(("sensor_msgs/msg/Imu", T["sensor_msgs/msg/Imu"](
        header=header(1700000000, 123456789, "imu_link"),
        orientation=quat(c), orientation_covariance=c.arr(9),
        angular_velocity=vec3(c), angular_velocity_covariance=c.arr(9),
        linear_acceleration=vec3(c), linear_acceleration_covariance=c.arr(9))))
    c = Counter()
    out.append(("nav_msgs/msg/Odometry", T["nav_msgs/msg/Odometry"](
        header=header(42, 500000000, "odom"), child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(c), covariance=c.arr(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist(c), covariance=c.arr(36)))))
    c = Counter()
    out.append(("sensor_msgs/msg/JointState", T["sensor_msgs/msg/JointState"](
        header=header(7, 1, "a"), name=["front_left_wheel_joint", "rear", "steer"],
        position=c.arr(3), velocity=c.arr(2), effort=c.arr(0))))
    c = Counter()
    out.append(("geometry_msgs/msg/TwistWithCovarianceStamped",
                T["geometry_msgs/msg/TwistWithCovarianceStamped"](
                    header=header(3, 999999999, "base_footprint"),
                    twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist(c),
                                                                     covariance=c.arr(36)))))
    c = Counter()
    out.append(("geometry_msgs/msg/PoseWithCovarianceStamped",
                T["geometry_msgs/msg/PoseWithCovarianceStamped"](
                    header=header(0, 0, "map"),
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(c),
                                                                   covariance=c.arr(36)))))
    c = Counter()
    out.append(("geometry_msgs/msg/TwistStamped", T["geometry_msgs/msg/TwistStamped"](
        header=header(11, 22, "cmd"), twist=twist(c))))
    c = Counter()
    out.append(("geometry_msgs/msg/PoseStamped", T["geometry_msgs/msg/PoseStamped"](
        header=header(12, 34, "world"), pose=pose(c))))
    c = Counter()
    out.append(("geometry_msgs/msg/Twist", twist(c)))
    c = Counter()
    fix = T["sensor_msgs/msg/NavSatFix"](
        header=header(1700000001, 5, "gps"),
        status=T["sensor_msgs/msg/NavSatStatus"](status=-1, service=2),
        latitude=c.f(), longitude=c.f(), altitude=c.f(), position_covariance=c.arr(9),
        position_covariance_type=2)
    out.append(("sensor_msgs/msg/NavSatFix", fix))
    c = Counter()
    tfs = []
    for (parent, child) in (("odom", "base_link"), ("base_link", "imu_link")):
        tfs.append(T["geometry_msgs/msg/TransformStamped"](
            header=header(100, 200, parent), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](translation=vec3(c), rotation=quat(c))))
    out.append(("tf2_msgs/msg/TFMessage", T["tf2_msgs/msg/TFMessage"](transforms=tfs)))
    out.append(("rosgraph_msgs/msg/Clock", T["rosgraph_msgs/msg/Clock"](
        clock=time(-1, 999999999))))
    kv = T["diagnostic_msgs/msg/KeyValue"]
    st = T["diagnostic_msgs/msg/DiagnosticStatus"]
    out.append(("diagnostic_msgs/msg/DiagnosticArray", T["diagnostic_msgs/msg/DiagnosticArray"](
        header=header(5, 6, ""),
        status=[st(level=b"\x01"[0], name="reckon_node: filter", message="sensor timeout",
                   hardware_id="none", values=[kv(key="/imu", value="used 3"),
                                               kv(key="k", value="")]),
                st(level=0, name="b", message="", hardware_id="", values=[])])))
    return out


def render():
    lines = []
    for typename, msg in messages():
        data = bytes(TS.serialize_cdr(msg, typename))
        lines.append(f"{typename} {data.hex()}\n")
    return "".join(lines)


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--check":
        with open(sys.argv[2]) as f:
            want = f.read()
        got = render()
        if got != want:
            sys.exit(f"{sys.argv[2]} differs from what rosbags produces now")
        print(f"{sys.argv[2]}: {got.count(chr(10))} payloads match rosbags")
        return
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    with open(sys.argv[1], "w") as f:
        f.write(render())


if __name__ == "__main__":
    main()
