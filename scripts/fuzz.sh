#!/usr/bin/env bash
# Builds the parser fuzz targets (fuzz/) with clang, libFuzzer, ASan and UBSan in build_fuzz/ and
# runs each for SECONDS on its seed corpus plus the committed regression inputs.
#
# Usage: scripts/fuzz.sh [SECONDS (default 60)] [TARGET ...]   (targets: fuzz/*_fuzzer.cc names)
# Environment: DPFACE_FUZZ_BUILD_DIR (default build_fuzz), DPFACE_JOBS (default nproc),
#   DPFACE_CMAKE_ARGS (extra configure flags), FUZZ_ARGS (extra libFuzzer flags).
# Per target it prints executions, coverage and findings (a target stops at its first); a finding's
# input is saved as build_fuzz/findings/<target>/crash-* (or leak-, timeout-, oom-), its log in
# build_fuzz/logs/. Add the input to fuzz/regressions/<target>/ once the parser is fixed.
# Exit status 1 if anything was found.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="${DPFACE_FUZZ_BUILD_DIR:-$ROOT/build_fuzz}"
JOBS="${DPFACE_JOBS:-$(nproc)}"
SECONDS_PER_TARGET="${1:-60}"
shift || true
if (($#)); then
  TARGETS=("$@")
else
  TARGETS=()
  for source in "$ROOT"/fuzz/*_fuzzer.cc; do
    name=$(basename "$source" .cc)
    TARGETS+=("${name%_fuzzer}")
  done
fi

SANITIZERS="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined"
# shellcheck disable=SC2086
cmake -S "$ROOT" -B "$BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_CXX_FLAGS="$SANITIZERS -fno-omit-frame-pointer" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
  -DDPFACE_FUZZ=ON -DDPFACE_BUILD_TESTS=OFF ${DPFACE_CMAKE_ARGS:-} >/dev/null
binaries=()
for target in "${TARGETS[@]}"; do binaries+=("${target}_fuzzer" "${target}_seeds"); done
cmake --build "$BUILD" -j "$JOBS" --target "${binaries[@]}"

export ASAN_OPTIONS="halt_on_error=1:detect_leaks=1:allocator_may_return_null=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
status=0
summary=()
for target in "${TARGETS[@]}"; do
  corpus="$BUILD/corpus/$target"
  findings="$BUILD/findings/$target"
  log="$BUILD/logs/$target.log"
  rm -rf "$findings"
  mkdir -p "$corpus" "$findings" "$(dirname "$log")"
  "$BUILD/fuzz/${target}_seeds" "$corpus" >/dev/null
  regressions=()
  [[ -d "$ROOT/fuzz/regressions/$target" ]] && regressions=("$ROOT/fuzz/regressions/$target")
  # -timeout: an input taking over 10 s is a hang; -rss_limit_mb/-malloc_limit_mb: more than
  # 2 GiB in all, or one allocation over 1 GiB, is a finding. A target stops at its first finding.
  # shellcheck disable=SC2086
  "$BUILD/fuzz/${target}_fuzzer" "$corpus" "${regressions[@]}" \
    -max_total_time="$SECONDS_PER_TARGET" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024 \
    -max_len=65536 -artifact_prefix="$findings/" -print_final_stats=1 ${FUZZ_ARGS:-} \
    >"$log" 2>&1 || true
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
  last=$(grep -E '^#[0-9]+' "$log" | tail -1 | grep -oE 'cov: [0-9]+ ft: [0-9]+ corp: [^ ]+' ||
    true)
  cause=$(grep -m1 -E 'ERROR: (AddressSanitizer|libFuzzer|LeakSanitizer)|runtime error:' "$log" ||
    true)
  # shellcheck disable=SC2012
  found=$(ls "$findings" 2>/dev/null | wc -l)
  ((found == 0)) || status=1
  line="$target: $runs executions, ${last:-no coverage line}, $found findings${cause:+: $cause}"
  echo "fuzz: $line"
  summary+=("$line")
done
echo "==== fuzz summary (logs in $BUILD/logs) ===="
printf '%s\n' "${summary[@]}"
exit "$status"
