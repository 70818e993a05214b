#!/usr/bin/env bash
# Sets up, builds and runs every test (unit, real-data and CLI) with CTest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh --with-browser  # chromium for the report's rendering test
bash scripts/build.sh
ctest --test-dir "${BUILD_DIR:-build}" --output-on-failure -j "$(nproc)"
