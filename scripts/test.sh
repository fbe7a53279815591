#!/usr/bin/env bash
# One command: install dependencies, build, run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
ctest --test-dir "${IGE_BUILD_DIR:-build}" --output-on-failure -j "${IGE_JOBS:-$(nproc)}"
