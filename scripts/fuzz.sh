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

# The repository keeps a small covering set: the named seeds, every crash-* input, and the
# inputs (named by their SHA-1) that a set-cover merge of the old corpus and the new finds needed.
minimise() {
  local t=$1 corpus=$2 work=$3 fresh
  fresh=$(mktemp -d)
  # (a kept crash input makes the merge write its own artifact: into the build folder)
  "$BUILD/fuzz/fuzz_$t" -set_cover_merge=1 -artifact_prefix="$BUILD/" "$fresh" "$corpus" "$work" || return 0
  find "$corpus" -maxdepth 1 -type f -regextype posix-extended -regex '.*/[0-9a-f]{40}' -delete
  local keep
  keep=$(cd "$corpus" && sha1sum -- * 2>/dev/null | cut -d' ' -f1)
  for f in "$fresh"/*; do
    [ -e "$f" ] || continue
    grep -qx "$(sha1sum "$f" | cut -d' ' -f1)" <<< "$keep" || cp "$f" "$corpus/"
  done
  rm -rf "$fresh"
}
for t in "${TARGETS[@]}"; do
  corpus=tests/fuzz/corpus/$t
  work=$BUILD/corpus/$t
  mkdir -p "$work"
  log=$BUILD/fuzz_$t.log
  len=()
  case "$t" in reply | config) len=(-max_len=1024) ;; esac  # text: short inputs suffice
  t0=$(date +%s)
  set +e
  "$BUILD/fuzz/fuzz_$t" "$work" "$corpus" "${len[@]}" -max_total_time="$SECONDS_EACH" -timeout=10 \
    -rss_limit_mb=4096 -artifact_prefix="$corpus/" -print_final_stats=1 > "$log" 2>&1
  rc=$?
  set -e
  took=$(($(date +%s) - t0))  # a crash ends the run before SECONDS_EACH
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  minimise "$t" "$corpus" "$work" >> "$log" 2>&1
  echo "fuzz_$t: ${runs:-?} executions in ${took} s (asked ${SECONDS_EACH}), exit $rc, corpus $(ls "$corpus" | wc -l) files, log $log"
  if [ "$rc" -ne 0 ]; then
    echo "fuzz_$t: FOUND A CRASH (exit $rc), see $log; its input is in $corpus (crash-*, oom-* or"
    echo "  timeout-*): fix it and keep the input, the normal tests replay it"
  fi
done
