#!/usr/bin/env bash
# End-to-end checks of `reckon node`, `reckon play` and `reckon record` against an independent
# ROS 2 peer (Eclipse Cyclone DDS from PyPI), each inside its own network namespace that has
# only loopback (with multicast), so nothing leaves the machine and parallel runs cannot meet.
#
#   live_e2e.sh PATH/TO/reckon      (a binary built with `--features ros2`)
#
# Needs root (unshare -n), and RECKON_PY: a Python with cyclonedds, mcap, mcap-ros2-support.
# Skips, saying why, when any is missing. Every step runs under `timeout`.
set -euo pipefail
BIN="$(realpath "${1:?usage: live_e2e.sh PATH/TO/reckon}")"
PY="${RECKON_PY:-python3}"
HERE="$(cd "$(dirname "$0")" && pwd)"
DATA="${RECKON_TEST_DATA:-}"
skip() { echo "live e2e: SKIPPED: $*"; exit 0; }
[ "$(id -u)" = 0 ] || skip "needs root for unshare -n"
command -v unshare >/dev/null || skip "no unshare"
command -v ip >/dev/null || skip "no ip (iproute2)"
"$PY" -c "import cyclonedds, mcap, mcap_ros2" 2>/dev/null || skip "$PY lacks cyclonedds, mcap or mcap_ros2"
unshare -n true 2>/dev/null || skip "unshare -n is not permitted here"
"$BIN" node --help >/dev/null || { echo "$BIN has no 'node' command: build with --features ros2"; exit 1; }

W="$(mktemp -d)"
echo "live e2e: work folder $W"
export BIN PY HERE W
export ROS_DISTRO=jazzy
# run "$1" in a fresh network namespace with multicast on loopback
netns() {
    unshare -n bash -c 'set -euo pipefail; ip link set lo up; ip link set lo multicast on;
        ip route add 224.0.0.0/4 dev lo; '"$1"
}
fail() { echo "live e2e: FAILED: $*"; exit 1; }

echo "== live e2e 1: Cyclone peer replays a simulated drive at 4x into reckon node --use-sim-time"
timeout 120 "$BIN" simulate --duration 60 -o "$W/drive.mcap" >/dev/null
timeout 120 "$BIN" fuse "$W/drive.mcap" --sensors wheel+gyro -o "$W/offline.csv"
netns '
    timeout 90 "$BIN" node --sensors wheel+gyro --use-sim-time --duration 80 --json \
        > "$W/node.json" 2> "$W/node.log" &
    node=$!
    sleep 1
    timeout 80 "$PY" "$HERE/cyclone_peer.py" drive "$W/drive.mcap" --rate 4 \
        --topics /odometry/wheel /imu /tf_static --out "$W/live.csv" --wait 2 --linger 2
    kill -INT $node
    wait $node
' || { cat "$W/node.log" || true; fail "node run"; }
cat "$W/node.json"
"$PY" "$HERE/check_live.py" tracks "$W/offline.csv" "$W/live.csv" --coverage 0.9 --tol 0.05 \
    || fail "live track does not match the offline fuse"

echo "== live e2e 2: reckon play -> reckon record round trip"
TOPICS="/odometry/wheel /imu /joint_states /tf_static"
export TOPICS
netns '
    timeout 90 "$BIN" record -o "$W/rec.mcap" --topics $TOPICS --idle 4 --duration 80 &
    rec=$!
    timeout 80 "$BIN" play "$W/drive.mcap" --rate 4 --topics $TOPICS --wait 2
    wait $rec
' || fail "play/record run"
"$BIN" info "$W/rec.mcap" > "$W/info.txt" || fail "reckon info cannot read the recording"
# shellcheck disable=SC2086
"$PY" "$HERE/check_live.py" recordings "$W/drive.mcap" "$W/rec.mcap" --topics $TOPICS \
    || fail "recorded messages differ from the source"

BAG="$DATA/robot_localization/test1.bag"
YAML="$DATA/robot_localization/ekf_bag1.yaml"
if [ -n "$DATA" ] && [ -f "$BAG" ] && [ -f "$YAML" ]; then
    echo "== live e2e 3: reckon play of the Husky bag at 4x into reckon node --config ekf_bag1.yaml"
    export BAG YAML
    timeout 300 "$BIN" fuse "$BAG" --config "$YAML" -o "$W/husky_offline.csv" 2>/dev/null
    netns '
        timeout 200 "$BIN" node --config "$YAML" --use-sim-time --duration 190 --json \
            > "$W/husky_node.json" 2> "$W/husky_node.log" &
        node=$!
        timeout 200 "$PY" "$HERE/cyclone_peer.py" listen --out "$W/husky_live.csv" \
            --seconds 190 --idle 5 &
        peer=$!
        sleep 1
        timeout 180 "$BIN" play "$BAG" --rate 4 --wait 2
        wait $peer
        kill -INT $node
        wait $node
    ' || { cat "$W/husky_node.log" || true; fail "husky run"; }
    cat "$W/husky_node.json"
    "$PY" "$HERE/check_live.py" tracks "$W/husky_offline.csv" "$W/husky_live.csv" \
        --coverage 0.9 --tol 0.05 || fail "husky live track does not match the offline fuse"
    PASSED=3
else
    echo "live e2e 3: SKIPPED: no Husky bag under RECKON_TEST_DATA"
    PASSED=2
fi
rm -rf "$W"
echo "live-e2e: $PASSED passed, 0 failed"
