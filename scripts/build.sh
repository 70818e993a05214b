#!/usr/bin/env bash
# Installs missing Debian packages, configures (Release, Ninja) and builds vantage into build/.
# Warnings are errors when CI is set. BUILD_DIR and CMAKE_ARGS may be overridden.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
build_dir="${BUILD_DIR:-build}"
werror=OFF
if [ -n "${CI:-}" ]; then werror=ON; fi
# shellcheck disable=SC2086
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE="${BUILD_TYPE:-Release}" \
  -DVANTAGE_WERROR="$werror" ${CMAKE_ARGS:-}
cmake --build "$build_dir" -j "$(nproc)"
