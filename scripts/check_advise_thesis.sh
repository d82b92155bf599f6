#!/usr/bin/env bash
# Issue 15's acceptance run: `reckon advise` on thesis-route with the default space and costs,
# 20 seeds, then the chosen configuration re-checked on 50 fresh seeds with `reckon study`
# (the command advise prints), and the report rendered in headless Chromium when it is
# installed. Prints the answer, the re-check's p95 and whether the requirement still holds.
# Usage: scripts/check_advise_thesis.sh [RECKON_BINARY] [OUT_DIR]
set -euo pipefail
bin=${1:-target/release/reckon}
out=${2:-$(mktemp -d)}
mkdir -p "$out"
require="p95 drift at 30 s <= 0.5 m"
grep -m1 'model name' /proc/cpuinfo || true
echo "cores: $(nproc); load before: $(cut -d' ' -f1-3 /proc/loadavg)"
start=$(date +%s.%N)
"$bin" advise --scenario thesis-route --require "$require" --seeds 20 --emit "$out/emit" \
  --report "$out/advise.html" -o "$out/run.json" > "$out/answer.txt" 2> "$out/advise.err"
end=$(date +%s.%N)
cat "$out/advise.err"
echo "advise wall: $(echo "$end - $start" | bc) s"
head -1 "$out/answer.txt"
recheck=$(sed -n 's/^# re-check on 50 fresh seeds: reckon //p' "$out/emit/scenario.toml")
echo "re-check: reckon $recheck --drift-times 30 --json"
# shellcheck disable=SC2086
"$bin" $recheck --drift-times 30 --json > "$out/recheck.json"
python3 - "$out/run.json" "$out/recheck.json" <<'PY'
import json, sys
run = json.load(open(sys.argv[1]))
re = json.load(open(sys.argv[2]))
(row,) = re["rows"]
d = row["drift_m"]["30"]
print(f"re-check on 50 fresh seeds: {row['sensors']} / {row['filter']}: drift at 30 s "
      f"mean {d['mean']:.3f} m, p95 {d['p95']:.3f} m -> requirement p95 <= 0.5 m "
      f"{'holds' if d['p95'] <= 0.5 else 'FAILS'}")
PY
if command -v chromium >/dev/null; then
  chromium --headless --no-sandbox --disable-gpu --dump-dom "file://$out/advise.html" \
    > "$out/dom.html" 2>/dev/null
  python3 - "$out/dom.html" "$(head -1 "$out/answer.txt")" <<'PY'
import html, re, sys
dom = open(sys.argv[1]).read()
text = html.unescape(re.sub(r"<[^>]+>", "", dom))
assert sys.argv[2] in text, "the answer sentence is not on the rendered page"
assert "Cost against accuracy" in dom and dom.count("<circle") > 5, "no frontier plot"
print("Chromium rendered the answer sentence and the frontier plot (%d dots)" % dom.count("<circle"))
PY
fi
echo "outputs in $out"
