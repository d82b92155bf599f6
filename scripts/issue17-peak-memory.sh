#!/usr/bin/env bash
# Peak memory (maximum resident set size, /usr/bin/time -v) of the release binary on the
# inputs of issue 17 class 3: each must stay under 200 MB or be refused (exit 1).
#   1. fuse: a CSV recording with one IMU row 28 years after the others
#   2. fuse: `frequency: 1e9` in the rl YAML
#   3. fuse: an MCAP whose first chunk header claims a bit-flipped uncompressed size
#   4. simulate: a 60 MB scenario of 1.2 M route commands (and the largest accepted, 30 000)
#   5. fuse: a recording whose record length field is bit-flipped (no summary: linear read)
#   6. fuse: the fuzz campaign's MCAP whose header string claims 4 177 526 531 bytes
# Usage: scripts/issue17-peak-memory.sh [path/to/reckon]   (default: builds --release)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-}
if [[ -z "$BIN" ]]; then
  cargo build --release -p reckon >&2
  BIN="${CARGO_TARGET_DIR:-target}/release/reckon"
fi
LIMIT_KB=$((200 * 1024))
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT

python3 - "$W" <<'PY'
import sys, os
w = sys.argv[1]
os.makedirs(f"{w}/gap", exist_ok=True)
with open(f"{w}/gap/imu.csv", "w") as f:
    f.write("# topic: /imu\n# type: sensor_msgs/msg/Imu\n"
            "t,angular_velocity.z,angular_velocity_covariance.0,angular_velocity_covariance.4,"
            "angular_velocity_covariance.8\n")
    for k in range(1001):
        f.write(f"{k // 100}.{k % 100:02d},0.1,1e-4,1e-4,1e-4\n")
    f.write("883612810.00,0.1,1e-4,1e-4,1e-4\n")  # 28 years later, still in order
cfg = ("imu0: /imu\nimu0_config: [false, false, false, false, false, false, false, false, "
       "false, false, false, true, false, false, false]\n")
open(f"{w}/imu.yaml", "w").write("frequency: 30\n" + cfg)
open(f"{w}/fast.yaml", "w").write("frequency: 1e9\n" + cfg)
with open(f"{w}/big.toml", "w") as f:
    f.write("[route]\ncommands = [\n")
    for k in range(1_200_000):
        f.write(f"  {{ t = {k * 0.05:.2f}, speed_mps = 1.0, steer_rad = 0.01 }},\n")
    f.write("]\n")
with open(f"{w}/largest-ok.toml", "w") as f:  # the most commands a scenario may have
    f.write("duration_s = 5.0\n[route]\ncommands = [\n")
    for k in range(30_000):
        f.write(f"  {{ t = {k * 0.05:.2f}, speed_mps = 1.0, steer_rad = 0.01 }},\n")
    f.write("]\n")
PY
"$BIN" simulate --scenario straight --duration 20 -o "$W/sim.mcap" 2>/dev/null
python3 - "$W" <<'PY'
import sys, struct
w = sys.argv[1]
b = bytearray(open(f"{w}/sim.mcap", "rb").read())
# the first Chunk record (opcode 0x06): flip bit 30 of its uncompressed_size
# (record: op u8, len u64, start u64, end u64, uncompressed_size u64, ...)
i = 8
while b[i] != 0x06:
    i += 9 + struct.unpack_from("<Q", b, i + 1)[0]
size_at = i + 1 + 8 + 8 + 8
struct.pack_into("<Q", b, size_at, struct.unpack_from("<Q", b, size_at)[0] ^ (1 << 30))
open(f"{w}/flipped-chunk.mcap", "wb").write(b)
# the same file cut before its summary (linear read), with the chunk's record length flipped
c = bytearray(open(f"{w}/sim.mcap", "rb").read())
struct.pack_into("<Q", c, i + 1, struct.unpack_from("<Q", c, i + 1)[0] ^ (1 << 33))
open(f"{w}/flipped-length.mcap", "wb").write(c[: len(c) * 2 // 3])
PY

fail=0
measure() {
  local name=$1; shift
  local rc=0
  /usr/bin/time -v "$@" >/dev/null 2>"$W/err" || rc=$?
  local kb
  kb=$(grep 'Maximum resident set size' "$W/err" | awk '{print $NF}')
  local msg
  msg=$(grep -m1 'reckon: error' "$W/err" | cut -c1-150 || true)
  printf '%-28s exit %-3s peak %7.1f MB  %s\n' "$name" "$rc" "$(echo "$kb / 1024" | bc -l)" "$msg"
  if (( kb > LIMIT_KB )); then fail=1; fi
  if (( rc != 0 && rc != 1 )); then fail=1; fi
}
measure "fuse 28-year gap"       "$BIN" fuse "$W/gap" --config "$W/imu.yaml" -o "$W/o.tum"
measure "fuse frequency 1e9"     "$BIN" fuse "$W/gap" --config "$W/fast.yaml" -o "$W/o.tum"
measure "fuse flipped chunk size" "$BIN" fuse "$W/flipped-chunk.mcap" --sensors wheel+gyro -o "$W/o.tum"
measure "fuse flipped length"    "$BIN" fuse "$W/flipped-length.mcap" --sensors wheel+gyro -o "$W/o.tum"
measure "fuse fuzzed 4 GB string"  "$BIN" fuse fuzz/seeds/mcap/issue17-fuzz-header-string-length-4gb.mcap --sensors wheel+gyro -o "$W/o.tum"
measure "simulate 1.2M commands" "$BIN" simulate --scenario "$W/big.toml" -o "$W/o.mcap"
measure "simulate 30000 commands" "$BIN" simulate --scenario "$W/largest-ok.toml" -o "$W/o.mcap"
measure "fuse sim.mcap (baseline)" "$BIN" fuse "$W/sim.mcap" --sensors wheel+gyro -o "$W/o.tum"
if ls -A "$W" | grep -q '\.tmp-'; then echo "temporary files left: $(ls -A "$W")"; fail=1; fi
if (( fail )); then echo "FAIL: over 200 MB, a crash, or a temporary left"; exit 1; fi
echo "OK: every run under 200 MB or refused"
