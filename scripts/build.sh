#!/usr/bin/env bash
# Installs missing Debian packages, configures (Release, Ninja) and builds vantage into build/.
# Warnings are errors when CI is set. BUILD_DIR, BUILD_TYPE, CMAKE_ARGS and BUILD_TARGETS may be
# overridden.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
build_dir="${BUILD_DIR:-build}"
# ccache keys on paths relative to the clone, so every clone of the repository shares one cache.
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$(pwd)}"
werror=OFF
if [ -n "${CI:-}" ]; then werror=ON; fi
# shellcheck disable=SC2086
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE="${BUILD_TYPE:-Release}" \
  -DVANTAGE_WERROR="$werror" ${CMAKE_ARGS:-}
# BUILD_TARGETS (space-separated) builds only those targets and what they need.
# shellcheck disable=SC2086
cmake --build "$build_dir" -j "$(nproc)" ${BUILD_TARGETS:+--target $BUILD_TARGETS}
