#!/usr/bin/env bash
# Builds vantage with sanitizers in separate build folders and runs tests there:
#   address (default): AddressSanitizer + UndefinedBehaviorSanitizer, the whole test suite
#                      (build-asan);
#   thread:            ThreadSanitizer, the streaming pipeline's tests (label "stream") and
#                      the TV solver's thread-count tests (its row chunks hand rows between
#                      threads), build-tsan.
# Any report fails the run: UBSan findings abort, ASan and TSan exit nonzero.
#   scripts/test-sanitizers.sh [address|thread ...]
set -euo pipefail
cd "$(dirname "$0")/.."
kinds=("$@")
(( ${#kinds[@]} )) || kinds=(address)

supp="$(pwd)/scripts/sanitizers"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1:strict_string_checks=1:detect_stack_use_after_return=0:suppressions=$supp/asan.supp"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp"
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$supp/tsan.supp"

# -O1: the sanitizers' own advice, and a third less compile time than -O3. Warnings are not
# errors here even in CI: gcc's -Wmaybe-uninitialized at -O1 with the sanitizers' instrumentation
# flags libstdc++'s own <regex>; the ordinary build keeps -Werror.
common="-DCMAKE_CXX_FLAGS_RELEASE=-O1 -DVANTAGE_WERROR=OFF"
for kind in "${kinds[@]}"; do
  case "$kind" in
    address)
      BUILD_DIR=build-asan CMAKE_ARGS="-DVANTAGE_SANITIZE=address,undefined $common" \
        bash scripts/build.sh
      ctest --test-dir build-asan --output-on-failure -j "$(nproc)" --timeout 1200
      ;;
    thread)
      # Only what the streaming tests need, against a oneTBB built with -fsanitize=thread
      # (scripts/build-tsan-tbb.sh): TSan must see TBB's own synchronisation.
      bash scripts/build-tsan-tbb.sh
      tbb_tsan="$(pwd)/build-tsan-tbb/install"
      export LD_LIBRARY_PATH="$tbb_tsan/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
      BUILD_DIR=build-tsan BUILD_TARGETS="stream_test dibr_test" \
        CMAKE_ARGS="-DVANTAGE_SANITIZE=thread $common -DCMAKE_PREFIX_PATH=$tbb_tsan -DTBB_DIR=$tbb_tsan/lib/cmake/TBB" \
        bash scripts/build.sh
      ctest --test-dir build-tsan --output-on-failure -L stream --timeout 1200
      ctest --test-dir build-tsan --output-on-failure -R 'TvInpaint.*(Threads|RowChunks)' \
        --timeout 1200
      ;;
    *)
      echo "test-sanitizers: unknown sanitizer '$kind' (address or thread)" >&2
      exit 2
      ;;
  esac
done
