#!/usr/bin/env bash
# Benchmark of `reckon node` (not a test): a Cyclone DDS peer publishes 100 Hz /imu and 50 Hz
# /odometry/wheel stamped with the system time; the node (wheel+gyro, 30 Hz output) reports
# its CPU share and the input -> output latency (p50/p99) in its --json summary.
#   live_bench.sh PATH/TO/reckon [SECONDS]      (root; RECKON_PY with cyclonedds)
set -euo pipefail
BIN="$(realpath "${1:?usage: live_bench.sh PATH/TO/reckon [SECONDS]}")"
SECS="${2:-30}"
PY="${RECKON_PY:-python3}"
HERE="$(cd "$(dirname "$0")" && pwd)"
export BIN PY HERE SECS ROS_DISTRO=jazzy
unshare -n bash -c 'set -euo pipefail; ip link set lo up; ip link set lo multicast on;
    ip route add 224.0.0.0/4 dev lo
    "$BIN" node --sensors wheel+gyro --duration $((SECS + 4)) --json &
    node=$!
    timeout $((SECS + 20)) "$PY" "$HERE/cyclone_peer.py" synth --seconds "$SECS" --wait 2 >&2
    wait $node'
