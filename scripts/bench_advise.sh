#!/usr/bin/env bash
# Benchmark of `reckon advise`: a sweep of 513 configurations x 20 seeds on thesis-route.
# Prints the wall time, configurations per second and the filter runs early stopping saved
# (the summary line reckon writes on stderr). Usage: scripts/bench_advise.sh [RECKON_BINARY]
set -euo pipefail
bin=${1:-target/release/reckon}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
# The default sets, filters, grades and encoder resolutions, encoders at 50 or 100 Hz and
# the IMU at 200 Hz: 513 configurations (6 wheel+IMU/gyro sets x 4 resolutions x 2 encoder
# rates x 3 grades x 3 filters = 432, 3 wheel-only sets x 4 x 2 x 3 = 72, the IMU alone 9).
cat > "$dir/space.toml" <<'TOML'
encoder_rates_hz = [50.0, 100.0]
imu_rates_hz = [200.0]
TOML
grep -m1 'model name' /proc/cpuinfo || true
echo "cores: $(nproc); load before: $(cut -d' ' -f1-3 /proc/loadavg)"
start=$(date +%s.%N)
"$bin" advise --scenario thesis-route --require "p95 drift at 30 s <= 0.5 m" --seeds 20 \
  --space "$dir/space.toml" --json > "$dir/answer.json" 2> "$dir/stderr.txt"
end=$(date +%s.%N)
cat "$dir/stderr.txt"
echo "wall: $(echo "$end - $start" | bc) s; load after: $(cut -d' ' -f1-3 /proc/loadavg)"
python3 - "$dir/answer.json" <<'PY'
import json, sys
a = json.load(open(sys.argv[1]))
e = a["effort"]
print(a["answer"])
print(f"evaluated {a['evaluated']} configurations; filter runs {e['filter_runs']} of "
      f"{e['filter_runs_without_stopping']} ({100 * (1 - e['filter_runs'] / e['filter_runs_without_stopping']):.0f} % saved); "
      f"simulations {e['simulations']} (without stopping {e['simulations_without_stopping']}, "
      f"without sharing {e['simulations_without_sharing']})")
PY
