#!/usr/bin/env python3
"""Writes the same messages as a ROS 1 bag, ROS 2 bags (sqlite3 and mcap storage, plain and
zstd-compressed) and bare .db3 / .mcap files, using the pure-Python `rosbags` package — an
implementation independent of reckon. reckon's reader test then reads them all and expects
identical records.

Usage: make_reference_bags.py OUTDIR   (OUTDIR must not exist)
Writes OUTDIR/ref.bag, OUTDIR/db3/ (folder), OUTDIR/mcap/ (folder), OUTDIR/db3_zstd_msg/,
OUTDIR/db3_zstd_file/ and prints a JSON summary {"messages": N, "topics": {...}}.
Exit status 3 if rosbags is missing.
"""

import json
import math
import sys
from pathlib import Path


def main():
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        import numpy as np
        from rosbags.rosbag1 import Writer as Writer1
        from rosbags.rosbag2 import Writer as Writer2
        from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
        from rosbags.typesys import Stores, get_typestore
    except ImportError as e:
        print(f"missing python package: {e} (pip install rosbags)", file=sys.stderr)
        return 3

    out = Path(sys.argv[1])
    out.mkdir(parents=True)
    ts1 = get_typestore(Stores.ROS1_NOETIC)
    ts2 = get_typestore(Stores.ROS2_HUMBLE)
    from rosbags.typesys import get_types_from_msg
    for ts in (ts1, ts2):
        if "tf2_msgs/msg/TFMessage" not in ts.types:
            ts.register(get_types_from_msg(
                "geometry_msgs/TransformStamped[] transforms\n", "tf2_msgs/msg/TFMessage"))

    def build(ts, ros1):
        """(topic, msgtype(ROS 2 name), log_time_ns, message) for each message."""
        T = ts.types
        def name(t):  # rosbags names ROS 1 types pkg/msg/Type too
            return t
        Time = T["builtin_interfaces/msg/Time"]

        def stamp(ns):
            return Time(sec=ns // 10**9, nanosec=ns % 10**9)

        def header(ns, frame, seq=0):
            H = T[name("std_msgs/msg/Header")]
            if ros1:
                return H(seq=seq, stamp=stamp(ns), frame_id=frame)
            return H(stamp=stamp(ns), frame_id=frame)

        V3 = T[name("geometry_msgs/msg/Vector3")]
        P = T[name("geometry_msgs/msg/Point")]
        Q = T[name("geometry_msgs/msg/Quaternion")]
        Pose = T[name("geometry_msgs/msg/Pose")]
        Tw = T[name("geometry_msgs/msg/Twist")]
        PwC = T[name("geometry_msgs/msg/PoseWithCovariance")]
        TwC = T[name("geometry_msgs/msg/TwistWithCovariance")]
        msgs = []
        t0 = 1_700_000_000_000_000_000
        for i in range(40):
            t = t0 + i * 10_000_000  # 100 Hz
            s = t - 26_000_000       # stamps 26 ms behind the log time, as in test1.bag
            yaw = 0.01 * i
            q = Q(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
            cov9 = np.array([0.01 * (k + 1) for k in range(9)], dtype=np.float64)
            Imu = T[name("sensor_msgs/msg/Imu")]
            msgs.append(("/imu/data", "sensor_msgs/msg/Imu", t, Imu(
                header=header(s, "imu_link", i), orientation=q, orientation_covariance=cov9,
                angular_velocity=V3(x=0.001 * i, y=-0.002, z=0.1),
                angular_velocity_covariance=cov9 * 2,
                linear_acceleration=V3(x=0.3, y=-0.1 * i, z=9.80665),
                linear_acceleration_covariance=cov9 * 3)))
            if i % 2 == 0:
                cov36 = np.array([0.0] * 36, dtype=np.float64)
                for k in range(6):
                    cov36[7 * k] = 0.001 * (k + 1)
                cov36[1] = cov36[6] = 1e-5  # an off-diagonal pair
                Odo = T[name("nav_msgs/msg/Odometry")]
                msgs.append(("/odom", "nav_msgs/msg/Odometry", t + 1, Odo(
                    header=header(t, "odom", i), child_frame_id="base_link",
                    pose=PwC(pose=Pose(position=P(x=0.02 * i, y=0.001 * i * i, z=0.0),
                                       orientation=q), covariance=cov36),
                    twist=TwC(twist=Tw(linear=V3(x=2.0, y=0.0, z=0.0),
                                       angular=V3(x=0.0, y=0.0, z=1.0)),
                              covariance=cov36 * 2))))
                JS = T[name("sensor_msgs/msg/JointState")]
                msgs.append(("/joint_states", "sensor_msgs/msg/JointState", t + 2, JS(
                    header=header(t, "", i),
                    name=["front_left_wheel", "front_right_wheel", "rear_left_wheel",
                          "rear_right_wheel", "steering"],
                    position=np.array([0.1 * i, 0.1 * i + 0.01, 0.1 * i, 0.1 * i - 0.01, 0.05],
                                      dtype=np.float64),
                    velocity=np.array([7.6, 7.7, 7.6, 7.5, 0.0], dtype=np.float64),
                    effort=np.array([], dtype=np.float64))))
                TS = T[name("geometry_msgs/msg/TwistStamped")]
                msgs.append(("/cmd_vel_stamped", "geometry_msgs/msg/TwistStamped", t + 3, TS(
                    header=header(t, "base_link", i),
                    twist=Tw(linear=V3(x=1.5, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.2)))))
            if i % 8 == 0:
                NS = T[name("sensor_msgs/msg/NavSatStatus")]
                Fix = T[name("sensor_msgs/msg/NavSatFix")]
                msgs.append(("/fix", "sensor_msgs/msg/NavSatFix", t + 4, Fix(
                    header=header(t, "gps", i), status=NS(status=1, service=1),
                    latitude=53.5 + 1e-6 * i, longitude=9.9, altitude=12.5,
                    position_covariance=cov9, position_covariance_type=2)))
                PC = T[name("geometry_msgs/msg/PoseWithCovarianceStamped")]
                msgs.append(("/pose_cov", "geometry_msgs/msg/PoseWithCovarianceStamped", t + 5,
                             PC(header=header(t, "map", i),
                                pose=PwC(pose=Pose(position=P(x=1.0, y=2.0, z=3.0),
                                                   orientation=q),
                                         covariance=np.arange(36, dtype=np.float64)))))
        TF = T[name("tf2_msgs/msg/TFMessage")]
        TrS = T[name("geometry_msgs/msg/TransformStamped")]
        Tr = T[name("geometry_msgs/msg/Transform")]
        msgs.append(("/tf_static", "tf2_msgs/msg/TFMessage", t0 + 5, TF(transforms=[
            TrS(header=header(t0, "base_link"), child_frame_id="imu_link",
                transform=Tr(translation=V3(x=0.0, y=-0.3, z=0.52),
                             rotation=Q(x=0.5, y=-0.5, z=0.5, w=0.5))),
            TrS(header=header(t0, "base_link"), child_frame_id="gps",
                transform=Tr(translation=V3(x=1.0, y=0.0, z=2.0),
                             rotation=Q(x=0.0, y=0.0, z=0.0, w=1.0)))])))
        msgs.sort(key=lambda m: m[2])
        return msgs

    msgs1 = build(ts1, True)
    msgs2 = build(ts2, False)

    # ROS 1 bag (lz4-compressed chunks)
    w1 = Writer1(out / "ref.bag")
    w1.set_compression(Writer1.CompressionFormat.LZ4)
    with w1 as w:
        conns = {}
        for topic, typ, t, m in msgs1:
            typ1 = typ
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ1, typestore=ts1)
            w.write(conns[topic], t, ts1.serialize_ros1(m, typ1))

    def write2(path, storage, compression=None):
        w = Writer2(path, version=8, storage_plugin=storage)
        if compression:
            w.set_compression(compression, CompressionFormat.ZSTD)
        with w:
            conns = {}
            for topic, typ, t, m in msgs2:
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, typ, typestore=ts2)
                w.write(conns[topic], t, ts2.serialize_cdr(m, typ))

    write2(out / "db3", StoragePlugin.SQLITE3)
    write2(out / "mcap", StoragePlugin.MCAP)
    write2(out / "db3_zstd_msg", StoragePlugin.SQLITE3, CompressionMode.MESSAGE)
    write2(out / "db3_zstd_file", StoragePlugin.SQLITE3, CompressionMode.FILE)

    topics = {}
    for topic, typ, _t, _m in msgs2:
        topics.setdefault(topic, {"type": typ, "count": 0})["count"] += 1
    print(json.dumps({"messages": len(msgs2), "topics": topics}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
