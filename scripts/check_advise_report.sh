#!/usr/bin/env bash
# Renders an `reckon advise --report` in headless Chromium and checks that the page shows the
# answer sentence and the frontier plot. Needs `chromium` (Debian: apt-get install chromium).
# Usage: scripts/check_advise_report.sh [RECKON_BINARY] [OUT_DIR]
set -euo pipefail
bin=${1:-target/release/reckon}
out=${2:-$(mktemp -d)}
mkdir -p "$out"
cat > "$out/space.toml" <<'TOML'
sensor_sets = ["wheel", "wheel+gyro", "wheel+imu"]
filters = ["ekf", "eskf"]
imu_grades = ["cheap", "industrial"]
imu_rates_hz = [100.0]
encoder_ticks = [1024, 4096]
TOML
"$bin" advise --scenario thesis-route --require "p95 drift at 30 s <= 0.5 m" --seeds 8 \
  --space "$out/space.toml" --report "$out/advise.html" > "$out/answer.txt"
sentence=$(head -1 "$out/answer.txt")
chromium --headless --no-sandbox --disable-gpu --dump-dom "file://$out/advise.html" > "$out/dom.html" 2>/dev/null
chromium --headless --no-sandbox --disable-gpu --window-size=1300,1800 \
  --screenshot="$out/advise.png" "file://$out/advise.html" 2>/dev/null
python3 - "$out/dom.html" "$sentence" <<'PY'
import html, re, sys
dom = open(sys.argv[1]).read()
sentence = sys.argv[2]
text = html.unescape(re.sub(r"<[^>]+>", "", dom))
assert sentence and sentence in text, "the answer sentence is not on the rendered page"
assert "Cost against accuracy" in dom and dom.count("<circle") > 5, "no frontier plot"
print("ok: Chromium rendered the sentence and the frontier plot (%d dots)" % dom.count("<circle"))
PY
ls -l "$out/advise.png"
