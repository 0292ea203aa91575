#!/usr/bin/env bash
# Builds the whole project and its tests with AddressSanitizer and UndefinedBehaviorSanitizer
# (g++ or clang; -O2 with line tables only, which compiles ~2x faster than -g and is all a
# sanitizer's stack trace needs) in build_asan/ and runs ctest there. Any sanitizer report fails
# its test: ASan and UBSan halt on the first error, and UBSan's checks do not recover.
#
# Usage: scripts/sanitize.sh [ctest arguments, e.g. -R Npy]
# Environment: DPFACE_ASAN_BUILD_DIR (default build_asan), DPFACE_JOBS (default nproc),
#   DPFACE_CMAKE_ARGS (extra configure flags, e.g. "-DCMAKE_CXX_COMPILER_LAUNCHER=ccache").
# Prints the wall time of the build and of the test run.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="${DPFACE_ASAN_BUILD_DIR:-$ROOT/build_asan}"
JOBS="${DPFACE_JOBS:-$(nproc)}"
# EIGEN_MALLOC_ALREADY_ALIGNED=1: under ASan, Eigen falls back to its own aligned allocator (it
# offsets the pointer), while Debian's OpenGV and Ceres, built without ASan, free with plain
# free(); a weak Eigen template instantiated in dpface and called from libopengv (JacobiSVD's
# allocate, in EPnP) then allocates the one way and libopengv frees the other: "attempting free
# on address which was not malloc()-ed". ASan's malloc is 16-byte aligned on x86-64, as glibc's.
FLAGS="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
FLAGS+=" -DEIGEN_MALLOC_ALREADY_ALIGNED=1"

# shellcheck disable=SC2086
cmake -S "$ROOT" -B "$BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" \
  -DCMAKE_CXX_FLAGS="$FLAGS" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
  ${DPFACE_CMAKE_ARGS:-} >/dev/null

start=$(date +%s)
cmake --build "$BUILD" -j "$JOBS"
built=$(date +%s)

# detect_leaks: a leak is a finding too. The CLI tests' `dpface` subprocesses inherit these.
export ASAN_OPTIONS="halt_on_error=1:abort_on_error=0:detect_leaks=1:strict_string_checks=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
status=0
ctest --test-dir "$BUILD" --output-on-failure -j "$JOBS" "$@" || status=$?
finished=$(date +%s)

echo "sanitize: build $((built - start)) s, tests $((finished - built)) s ($JOBS jobs), ctest exit $status"
exit "$status"
