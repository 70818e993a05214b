#!/usr/bin/env bash
# Builds vantage with sanitizers in separate build folders and runs tests there:
#   address (default): AddressSanitizer + UndefinedBehaviorSanitizer, the whole test suite
#                      (build-asan);
#   thread:            ThreadSanitizer, the streaming pipeline's tests (label "stream",
#                      build-tsan).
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

# -O1: the sanitizers' own advice, and a third less compile time than -O3.
for kind in "${kinds[@]}"; do
  case "$kind" in
    address)
      BUILD_DIR=build-asan CMAKE_ARGS="-DVANTAGE_SANITIZE=address,undefined -DCMAKE_CXX_FLAGS_RELEASE=-O1" \
        bash scripts/build.sh
      ctest --test-dir build-asan --output-on-failure -j "$(nproc)" --timeout 1200
      ;;
    thread)
      # Only what the streaming tests need; TBB's own runtime is not instrumented, and its
      # synchronisation is described to TSan by the suppressions file.
      BUILD_DIR=build-tsan BUILD_TARGETS="stream_test" \
        CMAKE_ARGS="-DVANTAGE_SANITIZE=thread -DCMAKE_CXX_FLAGS_RELEASE=-O1" bash scripts/build.sh
      ctest --test-dir build-tsan --output-on-failure -L stream --timeout 1200
      ;;
    *)
      echo "test-sanitizers: unknown sanitizer '$kind' (address or thread)" >&2
      exit 2
      ;;
  esac
done
