#!/usr/bin/env bash
# Fuzzes the parsers with libFuzzer under ASan+UBSan: builds build-fuzz/ with clang (-DIGE_FUZZ=ON
# -DIGE_SANITIZE=address), then runs each target for SECONDS (default 3600) from its corpus in
# tests/fuzz/corpus/TARGET/. New inputs that add coverage are merged back into that corpus, and
# a crash is written there as crash-* (a regression input the normal tests replay: fix it, keep
# it). Prints each target's executions and seconds.
# Usage: scripts/fuzz.sh [SECONDS] [TARGET...]   (targets: reply config urdf checkpoint resume)
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_EACH=${1:-3600}
shift || true
TARGETS=("$@")
[ ${#TARGETS[@]} -gt 0 ] || TARGETS=(reply config urdf checkpoint resume)
BUILD=${IGE_FUZZ_BUILD_DIR:-build-fuzz}
CC=clang CXX=clang++ cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DIGE_FUZZ=ON -DIGE_SANITIZE=address > /dev/null
cmake --build "$BUILD" -j "${IGE_JOBS:-$(nproc)}" $(printf -- '--target fuzz_%s ' "${TARGETS[@]}")
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=0}
for t in "${TARGETS[@]}"; do
  corpus=tests/fuzz/corpus/$t
  work=$BUILD/corpus/$t
  mkdir -p "$work"
  log=$BUILD/fuzz_$t.log
  set +e
  "$BUILD/fuzz/fuzz_$t" "$work" "$corpus" -max_total_time="$SECONDS_EACH" -timeout=10 \
    -rss_limit_mb=4096 -artifact_prefix="$corpus/crash-" -print_final_stats=1 > "$log" 2>&1
  rc=$?
  set -e
  # Keep the inputs that add coverage (the working corpus stays in the build folder).
  "$BUILD/fuzz/fuzz_$t" -merge=1 "$corpus" "$work" >> "$log" 2>&1 || true
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  echo "fuzz_$t: ${runs:-?} executions in ${SECONDS_EACH} s, exit $rc, corpus $(ls "$corpus" | wc -l) files, log $log"
  ls "$corpus"/crash-* 2>/dev/null && echo "fuzz_$t: CRASH inputs above (see $log)"
done
