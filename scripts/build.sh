#!/usr/bin/env bash
# Configures and builds into ${IGE_BUILD_DIR:-build} (Release; extra cmake flags pass through;
# IGE_WERROR=ON makes every warning an error, as CI builds).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${IGE_BUILD_DIR:-build}
JOBS=${IGE_JOBS:-$(nproc)}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=${IGE_BUILD_TYPE:-Release} \
  -DIGE_WERROR=${IGE_WERROR:-OFF} "$@"
cmake --build "$BUILD_DIR" -j "$JOBS"
