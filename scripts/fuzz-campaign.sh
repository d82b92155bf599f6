#!/usr/bin/env bash
# The fuzz campaign of issue 17: every cargo-fuzz target of fuzz/ for SECONDS each (default
# 600), seeded with fuzz/seeds/TARGET (tracked: the mutated files that once made reckon
# allocate without bound or leave output behind); what the fuzzer finds grows the untracked
# fuzz/corpus/TARGET. Not a CI step: CI has 90 minutes in all.
# The configuration targets (issue 34): rl_yaml, navsat_yaml, eskf_toml, advise_space,
# merge_parts. Needs a nightly toolchain and cargo-fuzz (installed here if missing). Prints one
# line per target with libFuzzer's last status (executions, coverage); exits 1 when any target
# found a crash (the artifacts are in fuzz/artifacts/TARGET).
# Usage: scripts/fuzz-campaign.sh [SECONDS] [TARGET...]
# FUZZ_SANITIZER=none skips AddressSanitizer (about twice the executions; enough for panics,
# hangs and runaway memory in safe Rust; keep the default for the SQLite reader).
set -uo pipefail
cd "$(dirname "$0")/../fuzz"
SECONDS_EACH=${1:-600}
shift || true
TARGETS=("$@")
if [[ ${#TARGETS[@]} -eq 0 ]]; then
  TARGETS=(cdr mcap csv ros1bag db3 rl_yaml navsat_yaml eskf_toml advise_space merge_parts)
fi
SANITIZER=(-s "${FUZZ_SANITIZER:-address}")
rustup toolchain list | grep -q nightly || rustup toolchain install nightly --profile minimal
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
status=0
for t in "${TARGETS[@]}"; do
  mkdir -p "corpus/$t"
  start=$(date +%s)
  seeds=()
  if [[ -d "seeds/$t" ]]; then seeds=("seeds/$t"); fi
  # db3: LeakSanitizer reports the 64 bytes glibc allocates to register the thread-local
  # destructor of SQLite's first connection on the fuzzing thread (__cxa_thread_atexit_impl,
  # freed at thread exit): a false positive, so leak detection is off for that target only.
  leaks=()
  if [[ $t == db3 ]]; then leaks=(-detect_leaks=0); fi
  if cargo +nightly fuzz run "${SANITIZER[@]}" "$t" "corpus/$t" "${seeds[@]}" -- \
      -max_total_time="$SECONDS_EACH" -rss_limit_mb=2048 -timeout=10 "${leaks[@]}" \
      >"/tmp/reckon-fuzz-$t.log" 2>&1; then
    last=$(grep -E '^#[0-9]+' "/tmp/reckon-fuzz-$t.log" | tail -1)
    echo "$t: clean for $(( $(date +%s) - start )) s ($(ls "corpus/$t" | wc -l) corpus files; $last)"
  else
    echo "$t: FAILED after $(( $(date +%s) - start )) s, see /tmp/reckon-fuzz-$t.log"
    status=1
  fi
done
exit $status
