#!/usr/bin/env bash
# The sanitizer run, one command: the whole test suite under ASan+UBSan (build-asan/), then under
# TSan (build-tsan/), with the suppressions tests/lsan.supp and tests/tsan.supp (third-party
# libraries only; see the README's Development section). Exits non-zero on the first failure.
# Usage: scripts/sanitize.sh [address|thread]...   (default: address thread)
set -euo pipefail
cd "$(dirname "$0")/.."
KINDS=("$@")
[ ${#KINDS[@]} -gt 0 ] || KINDS=(address thread)
for kind in "${KINDS[@]}"; do
  case "$kind" in
    address) dir=build-asan ;;
    thread) dir=build-tsan ;;
    *) echo "sanitize.sh: '$kind' is not a sanitizer; use address or thread" >&2; exit 2 ;;
  esac
  echo "== $kind: building $dir"
  IGE_BUILD_DIR=$dir IGE_BUILD_TYPE=RelWithDebInfo bash scripts/build.sh -DIGE_SANITIZE="$kind" \
    -DIGE_TEST_TIMEOUT_SCALE="${IGE_TEST_TIMEOUT_SCALE:-6}"
  echo "== $kind: testing"
  LSAN_OPTIONS=suppressions=$PWD/tests/lsan.supp TSAN_OPTIONS=suppressions=$PWD/tests/tsan.supp \
    ASAN_OPTIONS=${ASAN_OPTIONS:-detect_stack_use_after_return=0} \
    ctest --test-dir "$dir" --output-on-failure -j "${IGE_JOBS:-$(nproc)}"
done
echo "sanitize.sh: ${KINDS[*]} clean"
