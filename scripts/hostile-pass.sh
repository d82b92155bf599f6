#!/usr/bin/env bash
# The hostile pass of issue 34 (not a CI step): runs the release binary over bad input on every
# command (malformed and truncated recordings, NaN/inf and huge numbers, unknown keys, missing
# topics, outputs onto inputs, a failing standard output, the issue's own cases) and classifies
# each run:
#   panic     exit 101 or "panicked" on stderr
#   abort     exit 134 (SIGABRT: an allocation the memory limit refused)
#   timeout   still running after 60 s
#   memory    more than 1 GB resident (/usr/bin/time -f %M)
#   nan       a NaN or inf in an output file (or in --json output) of a run that succeeded
#   replaced  an output that was there before is changed or gone after a failed run
#   partial   an output that was not there before exists after a failed run
#   accepted  bad input the case expects refused, exit 0
#   unnamed   refused, but the message does not name what the case expects (flag, key, value)
#   refused   good input the case expects to work, refused
#   silent    refused with nothing on stderr
#   ok        the expected outcome
# Every run is under `ulimit -v 6000000` (about 5.7 GB of address space) and `timeout 60`.
# Prints a summary table (runs per class) and every run not `ok`; exits 1 when there is one.
# Usage: scripts/hostile-pass.sh [path/to/reckon] [FILTER]   (default: builds --release; FILTER
# a regular expression on case names, e.g. 'S7|tf')
set -uo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-}
FILTER=${2:-.}
if [[ -z "$BIN" ]]; then
  cargo build --release -p reckon >&2 || exit 2
  BIN="${CARGO_TARGET_DIR:-target}/release/reckon"
fi
BIN=$(realpath "$BIN")
DATA=${RECKON_TEST_DATA:-/work/shared/data}
W=$(mktemp -d "${TMPDIR:-/tmp}/reckon-hostile.XXXXXX")
trap 'rm -rf "$W"' EXIT
RESULTS="$W/results.tsv"
: >"$RESULTS"
MEM_LIMIT_KB=$((1024 * 1024))
SENTINEL="an output that was here before the run"

# ---------------------------------------------------------------------------------------------
# The runner.
#   t NAME EXPECT PATTERN [--keep FILE]... [--new FILE]... [--full] -- ARGS...
# EXPECT: fail (must be refused, stderr matching the extended regex PATTERN, case-insensitive),
#         ok (must succeed), any (only the crash/resource/output classes apply).
# --keep FILE: FILE holds a sentinel before the run; a failed run must leave it as it was.
# --new FILE: FILE is absent before the run; a failed run must leave it absent.
# --full: standard output is /dev/full.
# Output files of a successful run (and --json standard output) must hold no NaN/inf.
t() {
  local name=$1 expect=$2 pattern=$3
  shift 3
  local keep=() new=() full=0
  while [[ $# -gt 0 && $1 != -- ]]; do
    case $1 in
      --keep) keep+=("$2"); shift 2 ;;
      --new) new+=("$2"); shift 2 ;;
      --full) full=1; shift ;;
      *) echo "hostile-pass: bad option $1 in case $name" >&2; exit 2 ;;
    esac
  done
  shift
  [[ $name =~ $FILTER ]] || return 0
  local f
  for f in "${keep[@]}"; do
    rm -rf "$f"
    mkdir -p "$(dirname "$f")"
    printf '%s\n' "$SENTINEL" >"$f"
  done
  for f in "${new[@]}"; do rm -rf "$f"; done
  local out="$W/run.out" err="$W/run.err" mem="$W/run.mem"
  local stdout="$out"
  [[ $full == 1 ]] && stdout=/dev/full
  rm -f "$mem"
  (
    cd "$W" || exit 2
    ulimit -v 6000000
    exec /usr/bin/time -f %M -o "$mem" timeout -k 5 60 "$BIN" "$@" >"$stdout" 2>"$err" </dev/null
  )
  local rc=$?
  [[ $full == 1 ]] && : >"$out"
  local kb
  kb=$(tail -n 1 "$mem" 2>/dev/null)
  [[ $kb =~ ^[0-9]+$ ]] || kb=0
  local class=ok why=""
  if [[ $rc == 101 ]] || grep -aq "panicked" "$err"; then
    class=panic
  elif [[ $rc == 134 ]]; then
    class=abort
  elif [[ $rc == 124 || $rc == 137 ]]; then
    class=timeout
  elif ((kb > MEM_LIMIT_KB)); then
    class=memory why="$((kb / 1024)) MB"
  fi
  if [[ $class == ok && $rc != 0 ]]; then
    for f in "${keep[@]}"; do
      if [[ ! -f $f ]] || [[ $(cat "$f" 2>/dev/null) != "$SENTINEL" ]]; then
        class=replaced why="$f"
        break
      fi
    done
  fi
  if [[ $class == ok && $rc != 0 ]]; then
    for f in "${new[@]}"; do
      if [[ -e $f ]] && ! { [[ -d $f ]] && [[ -z $(ls -A "$f") ]]; }; then
        class=partial why="$f"
        break
      fi
    done
  fi
  if [[ $class == ok && $rc == 0 ]]; then
    local o
    for o in "${keep[@]}" "${new[@]}"; do
      [[ -d $o ]] && continue
      [[ -f $o ]] || continue
      case $o in *.mcap | *.db3 | *.bag) continue ;; esac
      if grep -Eiq '(^|[^a-z_])(nan|-?inf(inity)?)([^a-z_]|$)' "$o"; then
        class=nan why="$o"
        break
      fi
    done
    if [[ $class == ok ]] && [[ " $* " == *" --json "* ]] &&
      grep -Eiq '(^|[^a-z_"])(nan|-?inf(inity)?)([^a-z_"]|$)' "$out"; then
      class=nan why="standard output"
    fi
  fi
  if [[ $class == ok ]]; then
    case $expect in
      fail)
        if [[ $rc == 0 ]]; then
          class=accepted
        elif [[ ! -s $err ]]; then
          class=silent
        elif ! grep -aEiq -- "$pattern" "$err"; then
          class=unnamed why="wanted /$pattern/"
        fi
        ;;
      ok)
        if [[ $rc != 0 ]]; then class=refused; fi
        ;;
      any)
        if [[ $rc != 0 && ! -s $err ]]; then class=silent; fi
        ;;
    esac
  fi
  local msg
  msg=$(grep -av '^\s*$' "$err" | grep -avi '^warning\|warning:' | head -n 1 | cut -c1-160)
  [[ -z $msg ]] && msg=$(head -n 1 "$err" | cut -c1-160)
  printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$class" "$name" "$rc" "$((kb / 1024))" "$why" "$msg" >>"$RESULTS"
  printf '%-9s %-48s rc=%-3s %5s MB  %s\n' "$class" "$name" "$rc" "$((kb / 1024))" "$msg" >&2
}

# ---------------------------------------------------------------------------------------------
# Inputs.
cd "$W" || exit 2
mkdir -p in out
echo "hostile-pass: binary $BIN, work folder $W" >&2
"$BIN" simulate --scenario quay-outage --duration 60 -o in/quay.mcap >/dev/null 2>&1 ||
  { echo "hostile-pass: simulate failed" >&2; exit 2; }
"$BIN" simulate --scenario thesis-route --duration 40 --seed 7 -o in/base.mcap >/dev/null 2>&1
cp "$DATA/robot_localization/test1.bag" in/test1.bag 2>/dev/null || echo "no test1.bag" >&2
cp "$DATA/robot_localization/ekf_bag1.yaml" in/ekf_bag1.yaml 2>/dev/null
"$BIN" fuse in/quay.mcap --sensors wheel+gyro -o in/est.tum >/dev/null 2>&1
"$BIN" fuse in/quay.mcap --sensors wheel+gyro -o in/est.csv >/dev/null 2>&1
python3 - "$W" "$DATA" <<'PY'
import os, struct, sys, random
w, data = sys.argv[1], sys.argv[2]
i = f"{w}/in"
random.seed(34)
q = open(f"{i}/quay.mcap", "rb").read()
def put(name, b):
    open(f"{i}/{name}", "wb").write(b)
put("empty.mcap", b"")
put("magic.mcap", q[:8])
put("half.mcap", q[: len(q) // 2])
put("cut-inside.mcap", q[: len(q) - 37])
put("garbage.mcap", bytes(random.randrange(256) for _ in range(4096)))
put("garbage.bag", b"#ROSBAG V2.0\n" + bytes(random.randrange(256) for _ in range(4096)))
put("garbage.db3", b"SQLite format 3\x00" + bytes(random.randrange(256) for _ in range(4096)))
for k in range(6):
    b = bytearray(q)
    at = random.randrange(8, len(b))
    b[at] ^= 1 << random.randrange(8)
    put(f"flip{k}.mcap", bytes(b))
# every length field of the first records set to 2^63
b = bytearray(q)
struct.pack_into("<Q", b, 9, 1 << 62)
put("huge-len.mcap", bytes(b))
try:
    t1 = open(f"{i}/test1.bag", "rb").read()
    put("half.bag", t1[: len(t1) // 2])
    put("head.bag", t1[:4096])
    b = bytearray(t1)
    for k in range(5):
        at = random.randrange(13, 20000)
        b[at] ^= 0xFF
    put("flipped.bag", bytes(b))
except FileNotFoundError:
    pass
# CSV recordings: NaN, inf, 1e300 values; a stamp 28 years on; a bad header
def csv_dir(name, rows, topic="/imu/data", typ="sensor_msgs/msg/Imu"):
    os.makedirs(f"{i}/{name}", exist_ok=True)
    with open(f"{i}/{name}/imu.csv", "w") as f:
        f.write(f"# topic: {topic}\n# type: {typ}\n")
        f.write("t,angular_velocity.z,linear_acceleration.x\n")
        for r in rows:
            f.write(",".join(str(x) for x in r) + "\n")
csv_dir("csv-nan", [(k * 0.01, "nan" if k % 7 == 0 else 0.1, 0.0) for k in range(500)])
csv_dir("csv-inf", [(k * 0.01, "inf", "-inf") for k in range(200)])
csv_dir("csv-huge", [(k * 0.01, 1e300, 1e308) for k in range(200)])
csv_dir("csv-gap", [(k * 0.01, 0.1, 0.0) for k in range(200)] + [(883612810.0, 0.1, 0.0)])
csv_dir("csv-back", [(1000 - k, 0.1, 0.0) for k in range(200)])
csv_dir("csv-badtime", [("x", 0.1, 0.0), ("1e400", 0.1, 0.0)])
os.makedirs(f"{i}/csv-badheader", exist_ok=True)
open(f"{i}/csv-badheader/imu.csv", "w").write("# topic: /imu\n# type: no/such/Type\nt,a\n0,1\n")
os.makedirs(f"{i}/csv-empty", exist_ok=True)
# trajectories (TUM: t x y z qx qy qz qw)
def tum(name, rows):
    with open(f"{i}/{name}", "w") as f:
        for r in rows:
            f.write(" ".join(str(x) for x in r) + "\n")
good = [(k * 0.1, k * 0.1, 0, 0, 0, 0, 0, 1) for k in range(300)]
tum("truth.tum", good)
tum("nan.tum", [(t, "nan" if k == 50 else x, y, z, a, b, c, d) for k, (t, x, y, z, a, b, c, d) in enumerate(good)])
tum("inf.tum", [(t, x, "inf", z, a, b, c, d) for (t, x, y, z, a, b, c, d) in good])
tum("huge.tum", [(t, 1e300 if k == 9 else x, y, z, a, b, c, d) for k, (t, x, y, z, a, b, c, d) in enumerate(good)])
tum("zeroquat.tum", [(t, x, y, z, 0, 0, 0, 0) for (t, x, y, z, a, b, c, d) in good])
tum("unsorted.tum", list(reversed(good)))
tum("dup.tum", good + good)
tum("one.tum", good[:1])
tum("short.tum", [(1, 2, 3)])
tum("hugetime.tum", [(1e300 * (k + 1), 0, 0, 0, 0, 0, 0, 1) for k in range(10)])
open(f"{i}/empty.tum", "w").close()
tum("long.tum", [(k * 0.01, k * 0.01, 0.001 * k, 0, 0, 0, 0, 1) for k in range(100_000)])
with open(f"{i}/incr.csv", "w") as f:
    f.write("t,delta_distance_m,delta_heading_rad\n")
    for k in range(300):
        f.write(f"{k * 0.1},{1e300 if k == 40 else 0.1},0.0\n")
with open(f"{i}/incr-nan.csv", "w") as f:
    f.write("t,delta_distance_m,delta_heading_rad\n")
    for k in range(300):
        f.write(f"{k * 0.1},0.1,{'nan' if k == 40 else 0.0}\n")
# rl files
rl = ("frequency: 30\ntwo_d_mode: true\nodom0: /odometry/wheel\n"
      "odom0_config: [false, false, false, false, false, false, true, true, false, false, false, true, false, false, false]\n")
def text(name, s):
    open(f"{i}/{name}", "w").write(s)
text("rl.yaml", rl)
text("rl-freq-nan.yaml", rl.replace("frequency: 30", "frequency: .nan"))
text("rl-freq-huge.yaml", rl.replace("frequency: 30", "frequency: 1e9"))
text("rl-freq-neg.yaml", rl.replace("frequency: 30", "frequency: -1"))
text("rl-unknown.yaml", rl + "frequncy: 30\n")
text("rl-cov.yaml", rl + "initial_estimate_covariance: [" + ", ".join(["1e308"] * 225) + "]\n")
text("rl-cov-short.yaml", rl + "initial_estimate_covariance: [1, 2, 3]\n")
text("rl-mask.yaml", rl.replace("true, true, false, false, false, true, false, false, false]", "true]"))
text("rl-timeout.yaml", rl + "sensor_timeout: 1e300\n")
text("rl-empty.yaml", "")
text("rl-garbage.yaml", "\x00\x01{{{[[[: : :\n")
text("rl-ros2-empty.yaml", "ekf_filter_node:\n  ros__parameters:\n")
text("rl-alias-bomb.yaml", "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + k)}: &{chr(98 + k)} [*{chr(97 + k)}, *{chr(97 + k)}, *{chr(97 + k)}, *{chr(97 + k)}, *{chr(97 + k)}, *{chr(97 + k)}, *{chr(97 + k)}, *{chr(97 + k)}, *{chr(97 + k)}, *{chr(97 + k)}]\n"
    for k in range(9)) + rl)
text("rl-deep.yaml", "x: " + "[" * 100000 + "]" * 100000 + "\n" + rl)
# the Husky's rl file with a GNSS odometry input (navsat's output)
husky = open(f"{data}/robot_localization/ekf_bag1.yaml").read() if os.path.exists(f"{data}/robot_localization/ekf_bag1.yaml") else rl
text("rlgps.yaml", husky.replace("    imu0: /imu/data", "    odom1: odometry/gps\n    odom1_config: [true, true, false, false, false, false, false, false, false, false, false, false, false, false, false]\n    imu0: /imu/data"))
# navsat files
nav = "navsat_transform:\n  ros__parameters:\n    frequency: 30.0\n    zero_altitude: true\n    yaw_offset: 0.0\n    magnetic_declination_radians: 0.0\n"
text("navsat.yaml", nav)
text("navsat-freq.yaml", nav.replace("frequency: 30.0", "frequency: 1e9"))
text("navsat-delay.yaml", nav + "    delay: 1e10\n")
text("navsat-decl.yaml", nav.replace("magnetic_declination_radians: 0.0", "magnetic_declination_radians: 1e300"))
text("navsat-yaw-nan.yaml", nav.replace("yaw_offset: 0.0", "yaw_offset: .nan"))
text("navsat-unknown.yaml", nav + "    use_odometry_yaw: maybe\n    frequencyy: 1\n")
text("navsat-datum.yaml", nav + "    wait_for_datum: true\n    datum: [1000.0, 2000.0, 0.0]\n")
# ESKF files
e = "[sensors]\nwheel = \"odometry\"\ngyro = true\ngnss = false\n"
text("eskf.toml", e)
text("eskf-init-nan.toml", e + "[init]\nposition = [nan, 0, 0]\n")
text("eskf-scale.toml", e + "[calibration]\nwheel_scale_prior = 1e300\n")
text("eskf-sideslip.toml", e + "[calibration]\nsideslip_coeff = nan\n")
text("eskf-rw-nan.toml", e + "[calibration]\nwheel_scale_random_walk = nan\n")
text("eskf-rw-neg.toml", e + "[calibration]\nwheel_scale_random_walk = -1\n")
text("eskf-gyro-rw.toml", e + "[calibration]\ngyro_scale_random_walk = inf\n")
text("eskf-inflation.toml", e + "[imu]\nnoise_inflation = 1e300\n")
text("eskf-unknown.toml", e + "[imu]\ngyro_noise = 1.0\n")
text("eskf-empty-topic.toml", e + "[topics]\nimu = \"\"\n")
text("eskf-rate.toml", "output_rate_hz = 1e9\n" + e)
text("eskf-rest.toml", e + "[rest]\nmin_samples = 9000000000000000000\n")
text("eskf-tf-big.toml", e + "[frames]\ntransforms = [\"base_link imu_link 1e308 0 0 0 0 0\"]\n")
text("eskf-tf.toml", e + "[frames]\ntransforms = [\"base_link imu_link 0 0 0.2 0 0 0\"]\n")
text("eskf-tf-twice.toml", e + "[frames]\ntransforms = [\"base_link imu_link 0 0 0.2 0 0 0\", \"base_link imu_link 0 0 0.9 0 0 0\"]\n")
text("eskf-gnss.toml", e.replace("gnss = false", "gnss = true"))
text("eskf-garbage.toml", "[[[[\n\x00")
# scenario files
sc = "duration_s = 20.0\n"
text("sc-dur.toml", "duration_s = 1e300\n")
text("sc-dur-nan.toml", "duration_s = nan\n")
text("sc-unknown.toml", sc + "durration_s = 3\n")
text("sc-imu-rate.toml", sc + "[imu]\nrate_hz = 1e9\n")
text("sc-gnss-rate.toml", sc + "[gnss]\nrate_hz = -1\n")
text("sc-truth-rate.toml", sc + "[truth]\nrate_hz = 0\n")
text("sc-cmd-nan.toml", sc + "[route]\ncommands = [ { t = 0.0, speed_mps = nan, steer_rad = 0.0 } ]\n")
text("sc-cmd-huge.toml", sc + "[route]\ncommands = [ { t = 0.0, speed_mps = 1e300, steer_rad = 1e300 } ]\n")
text("sc-garbage.toml", "\x00\x01\x02")
# advise spaces and costs
text("space-rate.toml", "imu_rates_hz = [1e5]\n")
text("space-enc.toml", "encoder_rates_hz = [1e7]\n")
text("space-long.toml", "imu_rates_hz = [" + ", ".join(str(100 + k * 0.001) for k in range(3000)) + "]\n")
text("space-ds-nan.toml", "[imu_datasheet.mine]\ngyro_noise_density = nan\n")
text("space-ds-neg.toml", "[imu_datasheet.mine]\ngyro_noise_density = -1\n")
text("space-ds-huge.toml", "[imu_datasheet.mine]\ngyro_noise_density = 1e300\n")
text("space-unknown.toml", "imu_ratez_hz = [100]\n")
text("space-small.toml", "sensor_sets = [\"wheel\", \"wheel+gyro\"]\nfilters = [\"ekf\"]\nimu_grades = [\"cheap\"]\nimu_rates_hz = [100.0]\nencoder_ticks = [256, 1024]\n")
text("costs-huge.toml", "[encoder]\n256 = 1e308\n1024 = 1e308\n")
text("costs-neg.toml", "[encoder]\n256 = -5\n")
text("costs-unknown.toml", "[encodr]\n256 = 5\n")
# a big rl file (10 MB) and a deeply nested TOML
text("rl-big.yaml", rl + "".join(f"# {'x' * 100}\n" for _ in range(100_000)))
text("deep.toml", "a = " + "[" * 50000 + "]" * 50000 + "\n")
PY

# ---------------------------------------------------------------------------------------------
# The cases.
Q=in/quay.mcap
B=in/test1.bag
HUSKY_TF="base_link imu_link 0 -0.3 0.52 1.570796327 0 -1.570796327"
HUSKY_STUDY=(--sensors wheel+gyro+gnss --filters ekf --remap /husky_velocity_controller/odom:=/odometry/wheel --remap /imu/data:=/imu)
RECS=(in/empty.mcap in/magic.mcap in/half.mcap in/cut-inside.mcap in/garbage.mcap in/garbage.bag
  in/garbage.db3 in/flip0.mcap in/flip1.mcap in/flip2.mcap in/flip3.mcap in/flip4.mcap
  in/flip5.mcap in/huge-len.mcap in/half.bag in/head.bag in/flipped.bag in/csv-nan in/csv-inf
  in/csv-huge in/csv-gap in/csv-back in/csv-badtime in/csv-badheader in/csv-empty in/missing.mcap
  /dev/null /dev/zero in)

# --- malformed, truncated and hostile recordings over every command that reads one
for r in "${RECS[@]}"; do
  n=$(basename "$r")
  t "info/$n" any "" -- info "$r"
  t "info-json/$n" any "" -- info "$r" --json
  t "inspect/$n" any "" --new out/i.toml -- inspect "$r" --emit-config out/i.toml
  for f in ekf ukf eskf plain; do
    s=wheel+gyro
    [[ $f == eskf ]] && s=wheel+imu
    t "fuse-$f/$n" any "" --new out/f.csv -- fuse "$r" --filter "$f" --sensors "$s" -o out/f.csv
  done
  t "fuse-rl/$n" any "" --new out/f.tum -- fuse "$r" --config in/rl.yaml -o out/f.tum --json
  t "fuse-readahead/$n" any "" --new out/f.mcap -- fuse "$r" --sensors wheel+gyro --read-ahead -o out/f.mcap
  t "eval-est/$n" any "" -- eval "$r" --truth in/truth.tum --json
  t "eval-truth/$n" any "" -- eval in/est.tum --truth "$r"
  t "study-rec/$n" any "" --new out/s.csv -- study --recording "$r" --gnss-topic /gps/fix --outage 5:10 --csv out/s.csv
  t "tune-rec/$n" any "" --new out/t.yaml -- tune "$r" --config in/rl.yaml --objective innovations --max-iters 2 -o out/t.yaml
done

# --- endless devices where a file is read whole
t "fuse/config-dev-zero" fail "/dev/zero" -- fuse "$Q" --config /dev/zero
t "fuse/eskf-config-dev-zero" fail "/dev/zero" -- fuse "$Q" --filter eskf --config /dev/zero.toml
t "fuse/navsat-dev-zero" fail "/dev/zero" -- fuse "$B" --config in/rlgps.yaml --navsat /dev/zero --gnss-topic /fix
t "simulate/scenario-dev-zero" fail "/dev/zero" -- simulate --scenario /dev/zero -o out/s.mcap
t "study/config-dev-zero" fail "/dev/zero" -- study --scenario straight --seeds 1 --config /dev/zero
t "tune/config-dev-zero" fail "/dev/zero" -- tune "$B" --config /dev/zero --objective innovations -o out/t.yaml
t "advise/space-dev-zero" fail "/dev/zero" -- advise --space /dev/zero --require "p95 final error <= 5 %"
t "advise/costs-dev-zero" fail "/dev/zero" -- advise --costs /dev/zero --require "p95 final error <= 5 %"
t "advise/scenario-dev-zero" fail "/dev/zero" -- advise --scenario /dev/zero --require "p95 final error <= 5 %"
t "merge/part-dev-zero" fail "/dev/zero" -- merge /dev/zero /dev/zero
t "eval/dev-zero-est" fail "/dev/zero" -- eval /dev/zero --truth in/truth.tum
t "eval/dev-zero-truth" fail "/dev/zero" -- eval in/truth.tum --truth /dev/zero
t "inspect/dev-zero" any "" -- inspect /dev/zero

# --- trajectories and increments (eval)
for e in nan inf huge zeroquat unsorted dup one short hugetime empty; do
  t "eval/est-$e" any "" -- eval "in/$e.tum" --truth in/truth.tum --json
  t "eval/truth-$e" any "" -- eval in/truth.tum --truth "in/$e.tum" --json
done
t "eval/S10-step-1e300" fail "line|1e300|delta_distance" -- eval in/incr.csv --truth in/truth.tum
t "eval/increments-nan" any "" -- eval in/incr-nan.csv --truth in/truth.tum --json
t "eval/C9-all-pairs-100k" any "" -- eval in/long.tum --truth in/long.tum --all-pairs --rpe-unit d --json
t "eval/all-pairs-100k-m" any "" -- eval in/long.tum --truth in/long.tum --all-pairs --rpe-unit m --rpe-delta 1 --json
for v in nan -1 0 1e300 inf; do
  t "eval/rpe-delta=$v" fail "rpe-delta" -- eval in/truth.tum --truth in/truth.tum "--rpe-delta=$v"
done
for v in nan -5 1e300 inf; do
  t "eval/drift-times=$v" fail "drift-times" -- eval in/truth.tum --truth in/truth.tum "--drift-times=$v"
done
for v in nan -1 1e300; do
  t "eval/max-diff=$v" fail "max-diff" -- eval in/truth.tum --truth in/truth.tum "--max-diff=$v"
  t "eval/offset=$v" any "" -- eval in/truth.tum --truth in/truth.tum "--offset=$v" --json
  t "eval/dr-start=$v" any "" -- eval in/truth.tum --truth in/truth.tum "--dr-start=$v" --json
  t "eval/segments=$v" fail "segments" -- eval in/truth.tum --truth in/truth.tum "--segments=$v"
done
t "eval/segment-step=0" any "" -- eval in/truth.tum --truth in/truth.tum --segment-step 0 --json
t "eval/segment-step-huge" any "" -- eval in/truth.tum --truth in/truth.tum --segment-step 18446744073709551615 --json
t "eval/P1-fuse-csv-read-back" ok "" -- eval in/est.csv --truth in/quay.mcap --json
t "info/P1-fuse-csv" ok "" -- info in/est.csv
t "eval/datum-bad" fail "datum" -- eval in/truth.tum --truth in/truth.tum --datum 100,200,0

# --- fuse: configuration files
# an unknown rl parameter is a warning, as robot_localization ignores it
t "fuse/rl-unknown-warns" ok "" -- fuse "$Q" --config in/rl-unknown.yaml
t "fuse/rl-big-comments" ok "" -- fuse "$Q" --config in/rl-big.yaml
for c in rl-freq-nan rl-freq-huge rl-freq-neg rl-cov rl-cov-short rl-mask rl-timeout \
  rl-empty rl-garbage rl-ros2-empty rl-alias-bomb rl-deep; do
  t "fuse/$c" fail "$c" --new out/f.csv -- fuse "$Q" --config "in/$c.yaml" -o out/f.csv
done
t "fuse/rl-missing-config" fail "no-such.yaml" -- fuse "$Q" --config in/no-such.yaml
t "fuse/rl-config-is-dir" fail "in/csv-nan" -- fuse "$Q" --config in/csv-nan
t "fuse/rl-node-missing" any "" -- fuse "$Q" --config in/rl.yaml --node nobody
for c in eskf-init-nan eskf-scale eskf-sideslip eskf-rw-nan eskf-rw-neg eskf-gyro-rw eskf-inflation \
  eskf-unknown eskf-empty-topic eskf-rate eskf-rest eskf-tf-big eskf-tf-twice eskf-garbage; do
  t "fuse/$c" fail "$c" --new out/f.tum -- fuse "$Q" --filter eskf --config "in/$c.toml" -o out/f.tum
done
t "fuse/eskf-ok" ok "" --new out/f.tum -- fuse "$Q" --filter eskf --config in/eskf.toml -o out/f.tum
for c in navsat-freq navsat-delay navsat-decl navsat-yaw-nan navsat-unknown navsat-datum; do
  t "fuse/$c" fail "$c" --new out/f.csv -- fuse "$B" --config in/rlgps.yaml --navsat "in/$c.yaml" --gnss-topic /fix --tf "$HUSKY_TF" -o out/f.csv
done
t "fuse/navsat-ok" ok "" --new out/f.csv -- fuse "$B" --config in/rlgps.yaml --navsat in/navsat.yaml --gnss-topic /fix --tf "$HUSKY_TF" -o out/f.csv
t "fuse/S3-navsat-default-topic" fail "gps/fix" -- fuse "$B" --config in/rlgps.yaml --navsat in/navsat.yaml --tf "$HUSKY_TF"

# --- fuse: transforms (S7, S11)
t "fuse/S11-tf-1e308" fail "1e308" -- fuse "$Q" --sensors wheel+imu --filter eskf --tf "base_link imu_link 1e308 0 0 0 0 0"
t "fuse/tf-nan" fail "tf" -- fuse "$Q" --sensors wheel+imu --filter eskf --tf "base_link imu_link nan 0 0 0 0 0"
t "fuse/tf-7-fields" fail "8 fields" -- fuse "$Q" --sensors wheel+gyro --tf "a b 0 0 0 0 0"
t "fuse/tf-self" fail "distinct" -- fuse "$Q" --sensors wheel+gyro --tf "a a 0 0 0 0 0 0"
t "fuse/tf-yaw-100" fail "yaw" -- fuse "$Q" --sensors wheel+gyro --tf "a b 0 0 0 0 0 100"
t "fuse/S7-tf-twice-conflicting" fail "base_link imu_link 0 0 1 .*contradicts.*base_link imu_link 0 0 0.5" -- fuse "$Q" --filter eskf --sensors wheel+imu --tf "base_link imu_link 0 0 0.5 0 0 0" --tf "base_link imu_link 0 0 1 0 0 0"
t "fuse/S7-tf-twice-identical" ok "" -- fuse "$Q" --filter eskf --sensors wheel+imu --tf "base_link imu_link 0 0 0.5 0 0 0" --tf "base_link imu_link 0 0 0.5 0 0 0"
t "fuse/S7-tf-reverse-contradicting" fail "imu_link base_link.*contradicts the reverse edge" -- fuse "$Q" --filter eskf --sensors wheel+imu --tf "base_link imu_link 0 0 0.5 0 0 0" --tf "imu_link base_link 0 0 0.5 0 0 0"
t "fuse/S7-tf-reverse-inverse" ok "" -- fuse "$Q" --filter eskf --sensors wheel+imu --tf "base_link imu_link 0 0 0.5 0 0 0" --tf "imu_link base_link 0 0 -0.5 0 0 0"
t "fuse/S7-tf-against-eskf-file" fail "--tf .*contradicts.*frames.transforms entry 0" -- fuse "$Q" --filter eskf --config in/eskf-tf.toml --tf "base_link imu_link 0 0 0.9 0 0 0"
t "fuse/S7-tf-as-eskf-file" ok "" -- fuse "$Q" --filter eskf --config in/eskf-tf.toml --tf "base_link imu_link 0 0 0.2 0 0 0"
t "fuse/S7-rl-tf-twice" fail "contradicts" -- fuse "$B" --config in/ekf_bag1.yaml --tf "$HUSKY_TF" --tf "base_link imu_link 0 0 0 0 0 0"
t "fuse/S7-rl-husky-tf-twice-identical" ok "" -- fuse "$B" --config in/ekf_bag1.yaml --tf "$HUSKY_TF" --tf "$HUSKY_TF"
t "fuse/S7-tf-chain-contradicting" fail "chain" -- fuse "$Q" --filter eskf --sensors wheel+imu --tf "base_link mast 0 0 1 0 0 0" --tf "mast imu_link 0 0 1 0 0 0" --tf "base_link imu_link 0 0 0.5 0 0 0"
t "inspect/S7-tf-twice" fail "contradicts" -- inspect "$Q" --tf "base_link imu_link 0 0 0.5 0 0 0" --tf "base_link imu_link 0 0 1 0 0 0"
t "study/S7-tf-twice" fail "contradicts" -- study --recording "$B" --gnss-topic /fix --outage 100:160 --tf "$HUSKY_TF" --tf "base_link imu_link 0 0 0 0 0 0" "${HUSKY_STUDY[@]}"
t "tune/S7-tf-twice" fail "contradicts" --new out/t.yaml -- tune "$B" --config in/ekf_bag1.yaml --objective innovations --tf "$HUSKY_TF" --tf "base_link imu_link 0 0 0 0 0 0" -o out/t.yaml

# --- fuse: GNSS flags nothing uses (S8) and missing topics
t "fuse/S8-rl-no-gnss-outage-with-topic" fail "gnss-topic /simulation/p3d.*no input" -- fuse "$Q" --config in/rl.yaml --gnss-topic /simulation/p3d --gnss-outage 10:20
t "fuse/S8-rl-no-gnss-topic-only" fail "gnss-topic /simulation/p3d.*no input" -- fuse "$Q" --config in/rl.yaml --gnss-topic /simulation/p3d
t "fuse/S8-husky-no-gnss-outage" fail "gnss-outage.*no GNSS input" -- fuse "$B" --config in/ekf_bag1.yaml --tf "$HUSKY_TF" --gnss-outage 10:20
t "fuse/S8-husky-gnss-topic-typo" fail "odom_typo" -- fuse "$B" --config in/ekf_bag1.yaml --tf "$HUSKY_TF" --gnss-topic /husky_velocity_controller/odom_typo
t "fuse/S8-rl-no-gnss-topic-not-input" fail "gnss-topic.*no input" -- fuse "$Q" --config in/rl.yaml --gnss-topic /odometry/gps --gnss-outage 10:20
t "fuse/S8-rl-no-gnss-outage" fail "gnss-outage.*no GNSS input" -- fuse "$Q" --config in/rl.yaml --gnss-outage 10:20
t "fuse/S8-eskf-no-gnss-topic" fail "fuses no GNSS" -- fuse "$Q" --filter eskf --config in/eskf.toml --gnss-topic /nonexistent --gnss-outage 10:20
t "fuse/S8-eskf-no-gnss-outage" fail "fuses no GNSS" -- fuse "$Q" --filter eskf --config in/eskf.toml --gnss-outage 10:20
t "fuse/S8-plain-outage" fail "gnss" -- fuse "$Q" --filter plain --sensors wheel+gyro --gnss-outage 10:20
t "fuse/S8-navsat-eskf" fail "navsat" -- fuse "$Q" --filter eskf --sensors wheel+imu+gnss --navsat in/navsat.yaml
t "fuse/S8-navsat-preset-no-gnss" fail "navsat" -- fuse "$Q" --sensors wheel+gyro --navsat in/navsat.yaml
t "inspect/S8-gnss-topic-missing" fail "/nothing" -- inspect "$Q" --gnss-topic /nothing
t "inspect/S8-gnss-topic-with-without-gnss" any "" -- inspect "$Q" --gnss-topic /odometry/gps --without-gnss --emit-config out/i.toml
t "inspect/imu-topic-missing" fail "/nothing" -- inspect "$Q" --imu-topic /nothing
t "inspect/wheel-topic-missing" fail "/nothing" -- inspect "$Q" --wheel-topic /nothing
t "fuse/gnss-topic-missing" fail "nonexistent" -- fuse "$Q" --sensors wheel+gyro+gnss --gnss-topic /nonexistent
t "fuse/gnss-topic-wrong-type" fail "imu" -- fuse "$Q" --sensors wheel+gyro+gnss --gnss-topic /imu
t "fuse/P4-outage-reversed" fail "gnss-outage 150:100" -- fuse "$Q" --sensors wheel+gyro+gnss --gnss-outage 150:100
for v in nan:1 0:inf -5:1 0:1e300 1:x x; do
  t "fuse/gnss-outage=$v" fail "gnss-outage" -- fuse "$Q" --sensors wheel+gyro+gnss "--gnss-outage=$v"
done
t "fuse/remap-double" fail "remap" -- fuse "$Q" --sensors wheel+gyro --remap /a:=/b:=/c
t "fuse/remap-empty" fail "remap" -- fuse "$Q" --sensors wheel+gyro --remap :=
t "fuse/missing-topic" any "" -- fuse "$Q" --sensors wheel+gyro --remap /imu:=/gone
t "fuse/truth-topic-missing" any "" -- fuse "$Q" --sensors wheel+gyro --truth-topic /nothing --json
t "fuse/wheels-joint-rl" fail "wheels" -- fuse "$Q" --sensors wheel+gyro --wheels joint-states
t "fuse/plain-config" fail "plain" -- fuse "$Q" --filter plain --config in/rl.yaml

# --- outputs: onto inputs, through links, into missing folders, a failing stdout (D3, D4)
t "fuse/out-onto-input" fail "input" --keep in/keep.mcap -- fuse in/keep.mcap --sensors wheel+gyro -o in/keep.mcap
cp "$Q" in/keep-real.mcap
t "fuse/out-onto-recording" fail "input" -- fuse in/keep-real.mcap --sensors wheel+gyro -o in/keep-real.mcap
ln -sf keep-real.mcap in/link.mcap
t "fuse/out-onto-input-link" fail "input" -- fuse in/keep-real.mcap --sensors wheel+gyro -o in/link.mcap
ln -f in/keep-real.mcap in/hard.mcap
t "fuse/out-onto-input-hardlink" fail "input" -- fuse in/keep-real.mcap --sensors wheel+gyro -o in/hard.mcap
t "fuse/out-onto-config" fail "input" -- fuse "$Q" --config in/rl.yaml -o in/rl.yaml
t "fuse/out-in-csv-rec" fail "inside" -- fuse in/csv-nan --sensors wheel+gyro -o in/csv-nan/x.csv
t "fuse/out-missing-dir" fail "no-dir" -- fuse "$Q" --sensors wheel+gyro -o out/no-dir/x.csv
t "fuse/out-is-dir" fail "out" -- fuse "$Q" --sensors wheel+gyro -o out
t "fuse/out-bad-ext" fail "\.xyz|extension|format" --new out/f.xyz -- fuse "$Q" --sensors wheel+gyro -o out/f.xyz
rm -f out/dangling-target.tum
ln -sf dangling-target.tum out/dangling.tum
t "fuse/D4-dangling-link" ok "" -- fuse "$Q" --sensors wheel+gyro -o out/dangling.tum
if [[ fuse/D4-dangling-link =~ $FILTER ]] && ! [[ -L out/dangling.tum && -f out/dangling-target.tum ]]; then
  echo "D4: the dangling link out/dangling.tum was replaced by a file" >>"$W/notes"
fi
t "fuse/D3-dev-full" fail "stdout|standard output|No space" --keep out/keep.tum --full -- fuse "$Q" --sensors wheel --json -o out/keep.tum
t "fuse/stdout-full-text-summary-on-stderr" ok "" --full -- fuse "$Q" --sensors wheel -o out/keep.csv
t "fuse/failing-run-keeps-output" fail "rl-freq-nan" --keep out/keep.tum -- fuse "$Q" --config in/rl-freq-nan.yaml -o out/keep.tum
t "fuse/failing-recording-keeps-output" any "" --keep out/keep.tum -- fuse in/half.bag --config in/ekf_bag1.yaml -o out/keep.tum
t "simulate/out-onto-input" fail "input|scenario" -- simulate --scenario in/sc-unknown.toml -o in/sc-unknown.toml
t "simulate/D3-dev-full" fail "stdout|standard output|No space" --keep out/keep.mcap --full -- simulate --scenario straight --duration 5 --json -o out/keep.mcap
t "study/D3-dev-full" fail "stdout|standard output|No space" --keep out/keep.csv --full -- study --scenario straight --seeds 2 --filters ekf --csv out/keep.csv
t "tune/D3-dev-full" fail "stdout|standard output|No space" --keep out/keep.yaml --full -- tune --scenario straight --sensors wheel+gyro --seeds 1 --validation-seeds 1 --max-iters 2 -o out/keep.yaml
t "advise/D3-dev-full" fail "stdout|standard output|No space" --keep out/keep.html --full -- advise --space in/space-small.toml --seeds 2 --min-seeds 2 --require "p95 final error <= 50 %" --report out/keep.html
t "info/dev-full" fail "stdout|standard output|No space" --full -- info "$Q"
t "info/dev-full-json" fail "stdout|standard output|No space" --full -- info "$Q" --json
t "scenarios/dev-full" fail "stdout|standard output|No space" --full -- scenarios
t "eval/dev-full" fail "stdout|standard output|No space" --full -- eval in/est.tum --truth in/truth.tum --json
t "inspect/dev-full" fail "stdout|standard output|No space" --keep out/keep.toml --full -- inspect "$Q" --emit-config out/keep.toml
t "bench/dev-full" fail "stdout|standard output|No space" --full -- bench --filter ekf --measurements 1000 --json
t "inspect/out-onto-input" fail "input" -- inspect "$Q" --emit-config "$Q"
t "inspect/emit-rl-onto-config" fail "input|same file" -- inspect "$Q" --emit-config out/a.toml --emit-rl out/a.toml

# --- simulate
for v in nan -1 0 1e300 inf 1e9; do
  t "simulate/duration=$v" fail "duration" --new out/s.mcap -- simulate --scenario straight "--duration=$v" -o out/s.mcap
done
for c in sc-dur sc-dur-nan sc-unknown sc-imu-rate sc-gnss-rate sc-truth-rate sc-cmd-nan sc-cmd-huge sc-garbage; do
  t "simulate/$c" fail "$c" --new out/s.mcap -- simulate --scenario "in/$c.toml" -o out/s.mcap
done
t "simulate/unknown-scenario" fail "nowhere" -- simulate --scenario nowhere -o out/s.mcap
t "simulate/out-csv-folder" any "" -- simulate --scenario straight --duration 5 -o out/simcsv/
t "simulate/seed-max" ok "" --new out/s.mcap -- simulate --scenario straight --duration 5 --seed 18446744073709551615 -o out/s.mcap

# --- study
for v in 0 100001 18446744073709551615; do
  t "study/seeds=$v" fail "seeds" -- study --scenario straight --filters ekf "--seeds=$v"
done
for v in nan -5 1e300; do
  t "study/drift-times=$v" fail "drift-times" -- study --scenario straight --filters ekf --seeds 1 "--drift-times=$v"
done
t "study/scenario-bad" fail "sc-dur" -- study --scenario in/sc-dur.toml --seeds 1
t "study/config-nan" fail "eskf-init-nan" -- study --scenario straight --seeds 1 --filters eskf --config in/eskf-init-nan.toml
t "study/csv-onto-scenario" fail "input" -- study --scenario in/sc-unknown.toml --seeds 1 --csv in/sc-unknown.toml
t "study/report-missing-dir" fail "no-dir" -- study --scenario straight --seeds 1 --filters ekf --report out/no-dir/r.html
t "study/C3-outages-every-1e-7" fail "outages" -- study --recording "$B" --gnss-topic /fix --outages every=1e-7,length=5e-8 --tf "$HUSKY_TF" "${HUSKY_STUDY[@]}"
t "study/C3-outages-every-1e-5" fail "outages" -- study --recording "$B" --gnss-topic /fix --outages every=1e-5,length=5e-6 --tf "$HUSKY_TF" "${HUSKY_STUDY[@]}"
t "study/P3-outages-every-10000" fail "every=10000|longer" -- study --recording "$B" --gnss-topic /fix --outages every=10000,length=10 --tf "$HUSKY_TF" "${HUSKY_STUDY[@]}"
t "study/S9-outage-twice" fail "outage" -- study --recording "$B" --gnss-topic /fix --outage 100:160 --outage 100:160 --tf "$HUSKY_TF" "${HUSKY_STUDY[@]}"
t "study/S9-outage-overlap" fail "outage" -- study --recording "$B" --gnss-topic /fix --outage 100:160 --outage 150:200 --tf "$HUSKY_TF" "${HUSKY_STUDY[@]}"
t "study/S9-outage-past-end" fail "outage" -- study --recording "$B" --gnss-topic /fix --outage 1000:1100 --tf "$HUSKY_TF" "${HUSKY_STUDY[@]}"
t "study/P4-outage-reversed" fail "--outage 150:100" -- study --recording "$B" --gnss-topic /fix --outage 150:100 --tf "$HUSKY_TF" "${HUSKY_STUDY[@]}"
t "study/outage-nan" fail "outage" -- study --recording "$B" --gnss-topic /fix --outage nan:100 --tf "$HUSKY_TF" "${HUSKY_STUDY[@]}"
t "study/gnss-topic-missing" fail "nothing" -- study --recording "$B" --gnss-topic /nothing --outage 100:160
t "study/recording-ok" ok "" --new out/s.csv -- study --recording "$B" --gnss-topic /fix --outage 100:160 --tf "$HUSKY_TF" "${HUSKY_STUDY[@]}" --csv out/s.csv --json

# --- tune
TS=(--scenario straight --sensors wheel+gyro --seeds 1 --validation-seeds 1 --max-iters 2)
t "tune/C6-seeds-1e8" fail "seeds" -- tune --scenario straight --sensors wheel+gyro --seeds 100000000 -o out/t.yaml
for v in nan -5,1e300 1e300; do
  t "tune/S4-drift-times=$v" fail "drift-times" --new out/t.yaml -- tune "${TS[@]}" --objective drift "--drift-times=$v" -o out/t.yaml
done
t "tune/S11-sample-s-1e300" fail "sample-s" -- tune "${TS[@]}" --sample-s 1e300 -o out/t.yaml
t "tune/S11-tolerance-nan" fail "tolerance" -- tune "${TS[@]}" --tolerance nan -o out/t.yaml
t "tune/max-iters-huge" fail "max-iters" -- tune "${TS[@]}" --max-iters 18446744073709551615 -o out/t.yaml
for v in nan 0 1 2 -1; do
  t "tune/split=$v" fail "split" -- tune "$B" --config in/ekf_bag1.yaml --objective innovations --tf "$HUSKY_TF" "--split=$v" -o out/t.yaml
done
t "tune/objective-bad" fail "objective" -- tune "${TS[@]}" --objective best -o out/t.yaml
t "tune/params-bad" fail "params|nosuch" -- tune "${TS[@]}" --params nosuch -o out/t.yaml
t "tune/out-onto-config" fail "input" -- tune "$B" --config in/ekf_bag1.yaml --objective innovations -o in/ekf_bag1.yaml
t "tune/config-nan" fail "eskf-init-nan" -- tune --scenario straight --sensors wheel+imu --filter eskf --config in/eskf-init-nan.toml --seeds 1 -o out/t.toml
t "tune/rec-without-config" fail "config" -- tune "$B" --objective innovations -o out/t.yaml
t "tune/validation-seeds-0" fail "validation-seeds" -- tune "${TS[@]}" --validation-seeds 0 -o out/t.yaml

# --- advise and merge
AS=(--space in/space-small.toml --seeds 2 --min-seeds 2 --require "p95 final error <= 50 %")
t "advise/C4-imu-rate-1e5" fail "imu_rates_hz" -- advise --space in/space-rate.toml --require "p95 final error <= 5 %"
t "advise/C4-encoder-rate-1e7" fail "encoder_rates_hz" -- advise --space in/space-enc.toml --require "p95 final error <= 5 %"
t "advise/C5-3000-entries" fail "imu_rates_hz|entries" -- advise --space in/space-long.toml --require "p95 final error <= 5 %"
for s in space-ds-nan space-ds-neg space-ds-huge space-unknown; do
  t "advise/S2-$s" fail "gyro_noise_density|imu_ratez|$s" -- advise --space "in/$s.toml" --require "p95 final error <= 5 %"
done
t "advise/C6-seeds-u32max" fail "seeds" -- advise --space in/space-small.toml --require "p95 final error <= 50 %" --seeds 4294967295
t "advise/min-seeds-0" fail "min-seeds" -- advise --space in/space-small.toml --require "p95 final error <= 50 %" --min-seeds 0
t "advise/C8-costs-1e308" fail "1e308|price" --new out/p0.json -- advise "${AS[@]}" --costs in/costs-huge.toml --shard 0/2 -o out/p0.json
t "advise/costs-negative" fail "-5|price" -- advise "${AS[@]}" --costs in/costs-neg.toml
t "advise/costs-unknown" fail "encodr" -- advise "${AS[@]}" --costs in/costs-unknown.toml
for r in "" "p95 drift at nan s <= 1 m" "p95 drift at 5 s <= -1 m" "p95 drift at 1e300 s <= 1 m" \
  "final error <= nan %" "mean final error <= 1e300 %" "p99 final error <= 5 %" "gibberish"; do
  t "advise/require='$r'" fail "require" -- advise --space in/space-small.toml --require "$r"
done
for s in 2/2 0/0 x/2 1/ -1/2 0/18446744073709551615; do
  t "advise/shard=$s" fail "shard" -- advise "${AS[@]}" "--shard=$s" -o out/p.json
done
t "advise/shard-without-o" fail "-o" -- advise "${AS[@]}" --shard 0/2
t "advise/emit-onto-file" fail "emit" -- advise "${AS[@]}" --emit in/rl.yaml
t "advise/emit-missing-parent" fail "emit" -- advise "${AS[@]}" --emit out/no/such/dir
t "advise/emit-onto-proc" fail "emit" -- advise "${AS[@]}" --emit /proc/reckon-emit
mkdir -p out/emitdir-with-dir/scenario.toml
t "advise/emit-onto-sys" fail "emit" -- advise "${AS[@]}" --emit /sys/kernel
t "advise/report-onto-proc" fail "report" -- advise "${AS[@]}" --report /proc/self/reckon.html
t "fuse/out-onto-sys" fail "/sys" -- fuse "$Q" --sensors wheel -o /sys/kernel/x.csv
t "study/csv-onto-sys" fail "/sys" -- study --scenario straight --seeds 1 --filters ekf --csv /sys/kernel/x.csv
t "tune/out-onto-sys" fail "/sys" -- tune "${TS[@]}" -o /sys/kernel/x.yaml
t "simulate/out-onto-sys" fail "/sys" -- simulate --scenario straight --duration 5 -o /sys/kernel/x.mcap
mkdir -p out/emitdir-with-dir/scenario.toml
t "advise/emit-scenario-is-dir" fail "emit|scenario.toml" -- advise "${AS[@]}" --emit out/emitdir-with-dir
mkdir -p in/emitcase && printf 'duration_s = 20.0\n' >in/emitcase/scenario.toml
t "advise/emit-onto-scenario" fail "input" -- advise "${AS[@]}" --scenario in/emitcase/scenario.toml --emit in/emitcase
t "advise/report-onto-space" fail "input" -- advise "${AS[@]}" --report in/space-small.toml
t "advise/ok-emit" ok "" --new out/emit/scenario.toml -- advise "${AS[@]}" --emit out/emit --json
rm -rf out/parts && mkdir -p out/parts
"$BIN" advise "${AS[@]}" --shard 0/2 -o out/parts/p0.json >/dev/null 2>&1
"$BIN" advise "${AS[@]}" --shard 1/2 -o out/parts/p1.json >/dev/null 2>&1
[[ -f out/parts/p1.json ]] || echo "hostile-pass: advise --shard wrote no part" >&2
python3 - out/parts <<'PY'
import json, sys
d = sys.argv[1]
try:
    p = json.load(open(f"{d}/p1.json"))
except FileNotFoundError:
    sys.exit(0)
p = json.load(open(f"{d}/p1.json"))
def edit(name, f):
    q = json.loads(json.dumps(p))
    f(q)
    json.dump(q, open(f"{d}/{name}", "w"))
def cost(q): q["outcomes"][0]["config"]["cost"] = -5
def p95(q): q["outcomes"][0]["metrics"][0]["p95"] = -1.0
def nan(q): q["outcomes"][0]["metrics"][0]["p95"] = float("nan")
def twice(q): q["outcomes"].append(q["outcomes"][0])
def seeds(q): q["outcomes"][0]["seeds"] = 10**12
def shard(q): q["shard"] = "5/2" if isinstance(q.get("shard"), str) else q.get("shard")
for n, f in [("cost", cost), ("p95", p95), ("nan", nan), ("twice", twice), ("seeds", seeds)]:
    edit(f"{n}.json", f)
open(f"{d}/nanlit.json", "w").write(json.dumps(p).replace("\"p95\": ", "\"p95\": NaN, \"x\": ", 1))
raw = open(f"{d}/p1.json").read()
open(f"{d}/cut.json", "w").write(raw[: len(raw) // 2])
open(f"{d}/empty.json", "w").close()
open(f"{d}/deep.json", "w").write("[" * 100000 + "]" * 100000)
PY
for p in cost p95 nan twice seeds nanlit cut empty deep; do
  t "merge/S6-$p" fail "$p.json" -- merge out/parts/p0.json "out/parts/$p.json" --json
done
t "merge/missing-part" fail "missing" -- merge out/parts/p0.json --json
t "merge/same-part-twice" fail "both shard" -- merge out/parts/p0.json out/parts/p0.json --json
t "merge/no-such-file" fail "nope.json" -- merge out/parts/p0.json out/parts/nope.json
t "merge/part-is-recording" fail "quay.mcap" -- merge out/parts/p0.json "$Q"
t "merge/ok" ok "" --new out/m.html -- merge out/parts/p0.json out/parts/p1.json --json --report out/m.html
t "merge/report-onto-part" fail "input" -- merge out/parts/p0.json out/parts/p1.json --report out/parts/p1.json
t "merge/D3-dev-full" fail "stdout|standard output|No space" --keep out/keep-m.html --full -- merge out/parts/p0.json out/parts/p1.json --report out/keep-m.html
t "merge/emit-missing-parent" fail "emit" -- merge out/parts/p0.json out/parts/p1.json --emit out/no/such/dir

# --- demo, bench, scenarios
t "demo/seeds-0" fail "seeds" -- demo --out out/demo0 --seeds 0
t "demo/seeds-huge" fail "seeds" -- demo --out out/demo1 --seeds 18446744073709551615
t "demo/out-is-file" fail "out|folder|directory" -- demo --out in/rl.yaml --seeds 1
t "demo/out-in-missing" fail "no/such|out" -- demo --out out/no/such/demo --seeds 1
t "bench/measurements-0" fail "measurements" -- bench --filter ekf --measurements 0
t "bench/measurements-huge" fail "measurements" -- bench --filter ekf --measurements 18446744073709551615
t "scenarios/json" ok "" -- scenarios --json

# --- the live commands, where the binary has them (feature ros2). They run on a domain of
# their own (ROS_DOMAIN_ID), so that a graph elsewhere on the machine does not answer.
if "$BIN" record --help >/dev/null 2>&1; then
  export ROS_DOMAIN_ID=$((150 + $$ % 80))
  R=(record --topics /imu)
  # every time and rate flag: non-finite, negative, huge, tiny, not a number
  for v in nan -1 inf -inf 1e300 1e400 x ""; do
    t "record/S11-duration=$v" fail "duration" --new out/r.mcap -- "${R[@]}" -o out/r.mcap "--duration=$v"
    t "record/S11-idle=$v" fail "idle" --new out/r.mcap -- "${R[@]}" -o out/r.mcap --duration 1 "--idle=$v"
    t "node/S11-duration=$v" fail "duration" -- node --sensors wheel+gyro "--duration=$v"
    t "play/S11-wait=$v" fail "wait" -- play "$Q" "--wait=$v"
    t "play/S11-rate=$v" fail "rate" -- play "$Q" --wait 0 "--rate=$v"
    t "play/S11-clock-hz=$v" fail "clock-hz" -- play "$Q" --wait 0 "--clock-hz=$v"
  done
  for v in 0 1e-300 1e-4 1001; do
    t "play/C7-rate=$v" fail "rate" -- play "$Q" --wait 0 "--rate=$v"
  done
  for v in 0 1e-300 -5 20000; do
    t "play/C7-clock-hz=$v" fail "clock-hz" -- play "$Q" --wait 0 "--clock-hz=$v"
  done
  t "record/C7-duration-a-year-and-a-day" fail "duration" -- "${R[@]}" -o out/r.mcap --duration 31644000
  t "node/C7-duration-a-year-and-a-day" fail "duration" -- node --sensors wheel+gyro --duration 31644000
  t "play/C7-wait-a-year-and-a-day" fail "wait" -- play "$Q" --wait 31644000
  t "record/duration-0.5-ends" fail "nothing recorded" --new out/r.mcap -- "${R[@]}" -o out/r.mcap --duration 0.5
  t "record/idle-ends-without-messages-only-by-duration" fail "nothing recorded" -- "${R[@]}" -o out/r.mcap --duration 1 --idle 0.1

  # outputs: missing folders, folders that take no file, directories, links, existing files
  mkdir -p out/adir.mcap in/link-target-dir
  ln -sfn no/such/dir/x.mcap out/dangling-dir.mcap
  ln -sfn missing-file.mcap out/dangling-file.mcap
  t "record/out-missing-folder" fail "no/such|folder" -- "${R[@]}" -o out/no/such/r.mcap --duration 1
  t "record/out-onto-proc" fail "-o /proc" -- "${R[@]}" -o /proc/reckon-r.mcap --duration 1
  t "record/out-onto-sys" fail "-o /sys" -- "${R[@]}" -o /sys/kernel/r.mcap --duration 1
  t "record/out-is-directory" fail "adir.mcap" -- "${R[@]}" -o out/adir.mcap --duration 1
  t "record/out-dangling-link-to-missing-folder" fail "no/such|folder" -- "${R[@]}" -o out/dangling-dir.mcap --duration 1
  t "record/out-dangling-link-nothing-recorded" fail "nothing recorded" --new out/missing-file.mcap -- "${R[@]}" -o out/dangling-file.mcap --duration 1
  [[ -L out/dangling-file.mcap ]] || echo "record: the dangling link out/dangling-file.mcap was replaced" >>"$W/notes"
  t "record/out-not-mcap" fail "-o out/r.txt" --new out/r.txt -- "${R[@]}" -o out/r.txt --duration 1
  t "record/D1-typo-keeps-file" fail "nothing recorded" --keep out/keep.mcap -- record -o out/keep.mcap --topics /typo --duration 1
  cp "$Q" out/existing.mcap
  t "record/D1-existing-recording-kept" fail "nothing recorded" -- "${R[@]}" -o out/existing.mcap --duration 1
  cmp -s "$Q" out/existing.mcap || echo "record: out/existing.mcap was changed by a run that recorded nothing" >>"$W/notes"
  t "record/out-onto-dev-full" any "" -- "${R[@]}" -o /dev/full --duration 1
  # topic and node names
  for v in "" "a b" "//imu" "/imu/" "/9imu" "~/imu" "/{node}/imu" "/imu-raw"; do
    t "record/topics='$v'" fail "--topics" --new out/r.mcap -- record -o out/r.mcap --duration 1 --topics "$v"
  done
  t "record/topics-twice" fail "nothing recorded" -- record -o out/r.mcap --duration 1 --topics /imu /imu
  t "record/name-bad" fail "--name" -- "${R[@]}" -o out/r.mcap --duration 1 --name "a b"
  t "play/name-empty" fail "--name" -- play "$Q" --wait 0 --rate 1000 --name ""
  t "node/name-bad" fail "--name" -- node --sensors wheel+gyro --duration 1 --name "9lives"
  t "node/namespace-bad" fail "--namespace" -- node --sensors wheel+gyro --duration 1 --namespace "a b"
  t "node/namespace-relative" fail "--namespace" -- node --sensors wheel+gyro --duration 1 --namespace robot1
  t "node/namespace-ok" ok "" -- node --sensors wheel+gyro --duration 1 --namespace /robot1

  # play: missing, truncated, corrupt and hostile recordings; topic selection and renames
  head -c 5000 "$Q" >in/head5000.mcap
  t "play/missing-file" fail "missing.mcap" -- play in/missing.mcap --wait 0
  t "play/truncated-head-c" fail "head5000.mcap" -- play in/head5000.mcap --wait 0 --rate 1000
  for r in in/empty.mcap in/magic.mcap in/half.mcap in/garbage.mcap in/half.bag \
    in/head.bag in/csv-badheader in/csv-empty /dev/null /dev/zero; do
    t "play/$(basename "$r")" fail "$(basename "$r")" -- play "$r" --wait 0 --rate 1000
  done
  # (a cut summary and a broken header record: the reader still has every message, through
  # the summary's index or the data section, as for every other command)
  for r in in/cut-inside.mcap in/huge-len.mcap in/flip0.mcap in/flip1.mcap in/flip2.mcap \
    in/flipped.bag in/csv-nan in/csv-inf in/csv-huge; do
    t "play/$(basename "$r")" any "" -- play "$r" --wait 0 --rate 1000
  done
  t "play/ok" ok "" -- play "$Q" --wait 0 --rate 1000
  t "play/ok-topics" ok "" -- play "$Q" --wait 0 --rate 1000 --topics /imu /odometry/wheel
  t "play/ok-remap" ok "" -- play "$Q" --wait 0 --rate 1000 --remap /imu:=/imu/data
  for v in "/nothing" "" "a b" "imu"; do
    t "play/topics='$v'" fail "--topics" -- play "$Q" --wait 0 --rate 1000 --topics "$v"
  done
  for v in "/imu:=" ":=/x" "/imu" "/imu:=a b" "/imu:=/x:=/y" "/imu:=//x" "/imu:=/9"; do
    t "play/remap='$v'" fail "--remap" -- play "$Q" --wait 0 --rate 1000 --remap "$v"
  done
  t "play/remap-onto-another-type" fail "/odometry/wheel" -- play "$Q" --wait 0 --rate 1000 --remap /imu:=/odometry/wheel

  # node: configuration files (unknown keys of an rl file warn, as robot_localization ignores
  # them; an ESKF file refuses them), transforms, renames
  t "node/rl-unknown-key-warns" ok "" -- node --config in/rl-unknown.yaml --duration 1
  t "node/eskf-unknown-key" fail "gyro_noise" -- node --filter eskf --config in/eskf-unknown.toml --duration 1
  t "node/eskf-garbage" fail "eskf-garbage" -- node --filter eskf --config in/eskf-garbage.toml --duration 1
  for c in rl-freq-nan rl-freq-huge rl-freq-neg rl-cov rl-cov-short rl-mask rl-timeout rl-empty \
    rl-garbage rl-ros2-empty rl-alias-bomb rl-deep; do
    t "node/$c" fail "$c" -- node --config "in/$c.yaml" --duration 1
  done
  for c in eskf-init-nan eskf-rw-neg eskf-inflation eskf-empty-topic eskf-rate eskf-tf-big eskf-tf-twice; do
    t "node/$c" fail "$c" -- node --filter eskf --config "in/$c.toml" --duration 1
  done
  t "node/eskf-ok" ok "" -- node --filter eskf --config in/eskf.toml --duration 1
  t "node/config-missing" fail "missing.yaml" -- node --config in/missing.yaml --duration 1
  t "node/config-dev-zero" fail "/dev/zero" -- node --config /dev/zero --duration 1
  t "node/S7-tf-twice" fail "contradicts" -- node --sensors wheel+gyro --duration 1 --tf "a b 0 0 1 0 0 0" --tf "a b 0 0 2 0 0 0"
  t "node/tf-nan" fail "--tf" -- node --sensors wheel+gyro --duration 1 --tf "base_link imu_link nan 0 0 0 0 0"
  t "node/tf-huge" fail "--tf" -- node --sensors wheel+gyro --duration 1 --tf "base_link imu_link 1e308 0 0 0 0 0"
  t "node/tf-short" fail "--tf" -- node --sensors wheel+gyro --duration 1 --tf "base_link imu_link 0 0"
  t "node/remap-double" fail "remap" -- node --sensors wheel+gyro --duration 1 --remap /a:=/b:=/c
  t "node/remap-bad-name" fail "--remap" -- node --sensors wheel+gyro --duration 1 --remap "/imu raw:=/imu"
  t "node/remap-to-no-input" fail "--remap /imu/data:=/imu_typo" -- node --sensors wheel+gyro --duration 1 --remap /imu/data:=/imu_typo
  t "node/remap-ok" ok "" -- node --sensors wheel+gyro --duration 1 --remap /imu/data:=/imu
  t "node/json-ok" ok "" -- node --sensors wheel+gyro --duration 1 --json

  # SIGTERM, SIGHUP and SIGINT while recording what a player publishes: record exits 0 and
  # its file is complete (reckon info reads it, with messages)
  for sig in TERM HUP INT; do
    [[ "record/signal-$sig" =~ $FILTER ]] || continue
    rm -f "$W/out/sig.mcap"
    (cd "$W" && exec "$BIN" play "$Q" --loop --wait 0.5 --topics /imu >/dev/null 2>&1) &
    player=$!
    # (no `timeout` around it: the signal goes to reckon itself; a recorder still running 30 s
    # after the signal is killed and counts as a timeout)
    (cd "$W" && ulimit -v 6000000 && exec "$BIN" record -o out/sig.mcap --topics /imu >/dev/null 2>"$W/sig.err") &
    recorder=$!
    sleep 5
    kill -"$sig" "$recorder" 2>/dev/null
    for _ in $(seq 300); do kill -0 "$recorder" 2>/dev/null || break; sleep 0.1; done
    hung=0
    kill -0 "$recorder" 2>/dev/null && { hung=1; kill -KILL "$recorder"; }
    wait "$recorder"
    rc=$?
    kill -TERM "$player" 2>/dev/null
    wait "$player"
    n=$("$BIN" info "$W/out/sig.mcap" --json 2>/dev/null | python3 -c 'import json,sys; print(json.load(sys.stdin)["topics"]["/imu"]["count"])' 2>/dev/null)
    class=ok why=""
    if [[ $hung == 1 ]]; then
      class=timeout why="still running 30 s after SIG$sig"
    elif [[ $rc != 0 ]]; then
      class=refused why="record exited $rc"
    elif ! [[ ${n:-0} -gt 0 ]]; then
      class=partial why="out/sig.mcap unreadable or empty"
    elif ls -A "$W/out" | grep -q '\.tmp-'; then
      class=partial why="a temporary was left"
    fi
    msg=$(grep -a "SIG" "$W/sig.err" | head -n 1 | cut -c1-160)
    printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$class" "record/signal-$sig" "$rc" 0 "$why" "$msg (${n:-0} messages)" >>"$RESULTS"
    printf '%-9s %-48s rc=%-3s %5s MB  %s\n' "$class" "record/signal-$sig" "$rc" 0 "$msg (${n:-0} messages)" >&2
  done
else
  t "node/P4-default-build-says-how" fail "ros2" -- node
  t "record/P4-default-build-says-how" fail "ros2" -- record
  t "play/P4-default-build-says-how" fail "ros2" -- play "$Q"
fi

# --- the command line itself
t "cli/help-fuse-describes-all-filters" any "" -- --help
t "cli/unknown-subcommand" fail "frobnicate" -- frobnicate
t "cli/non-utf8" any "" -- fuse "$(printf 'in/\xff\xfe.mcap')" --sensors wheel

# ---------------------------------------------------------------------------------------------
# The summary.
total=$(wc -l <"$RESULTS")
echo
echo "hostile pass: $total runs of $BIN"
echo
echo "| class | runs |"
echo "|---|---|"
for c in ok panic abort timeout memory nan replaced partial accepted unnamed refused silent; do
  echo "| $c | $(awk -F'\t' -v c="$c" '$1 == c' "$RESULTS" | wc -l) |"
done
bad=$(awk -F'\t' '$1 != "ok"' "$RESULTS" | wc -l)
if [[ -s "$W/notes" ]]; then
  cat "$W/notes"
  bad=$((bad + 1))
fi
if ((bad > 0)); then
  echo
  echo "Runs not ok (class, case, exit, MB, detail, first line of stderr):"
  awk -F'\t' '$1 != "ok" { printf "- %s %s (exit %s, %s MB) %s: %s\n", $1, $2, $3, $4, $5, $6 }' "$RESULTS"
  [[ -n ${HOSTILE_KEEP:-} ]] && cp "$RESULTS" "$HOSTILE_KEEP"
  exit 1
fi
[[ -n ${HOSTILE_KEEP:-} ]] && cp "$RESULTS" "$HOSTILE_KEEP"
exit 0
