#!/usr/bin/env bash
# The randomised benchmark: dpface on datasets whose conditions are drawn from the
# seed (`dpface synthesizer --preset random2|random3`, eval/synthesizer.h: lighting, focal,
# distance, image size, principal point, pitch, roll, noise, defocus, background, JPEG/EXIF,
# subject), in two disjoint seed ranges, plus the 12 cases of ../shared/data/dev_cases (another
# renderer, converted by scripts/dev_case_to_dataset.py):
#   dev   seeds 1000 .. 1000 + N - 1   for development: look at these
#   test  seeds 2000 .. 2000 + N - 1   reported, never tuned on
# Every table is given per split, overall and per condition (lighting mode, focal bin, image
# size bin, image format/EXIF, subject), with the focal error (estimated vs true) and the
# relative rotation error between the views (scripts/benchmark_report.py --random 1).
#
# Usage: scripts/benchmark_random.sh [--dev N] [--test N] [--views 2|3]
#                                    [--preset random2|random3|phone2|phone3|phone10]
#                                    [--no_dev_cases] [--repeats K] [--out DIR] [-- FLAGS...]
#   defaults: 50 dev + 50 test two-view cases and the dev cases; --quick: 6 + 6 + dev cases
#   --views N: the preset randomN; --preset phone2|phone3|phone10: 12 MP phone photos (JPEG,
#   EXIF focal and orientation, eval/random_conditions.h), with the two phone dev cases only
#   FLAGS after --: passed to every automatic_reconstructor run (e.g. a cap to compare)
#   --repeats K: every case run K times, identically (workspaces ours, repeat2 .. repeatK); the
#   report adds the run-to-run spread of the face error and how many faces were bitwise equal
#   --marker: the datasets show an ArUco marker (--Synthesizer.marker aruco, 50 mm, subjects
#   scaled by U[0.93, 1.07]: --Subject.random_scale 1) and the runs use it (--Scale.reference
#   aruco:DICT_4X4_50:50); cases are named *_marker and the dev cases are left out
# Every run's metric scale against the truth (with or without --marker): DIR/scale.md
# (scripts/bench_scale_report.py).
# Default DIR: bench_out_random/ (git-ignored).
# Output: DIR/tables.md, DIR/results.json, DIR/index.html; the tables are printed.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${DPFACE_BIN:-$ROOT/build/dpface}"
OUT="$ROOT/bench_out_random"
NUM_DEV=50
NUM_TEST=50
PRESET=random2
DEV_CASES=1
FLAGS=()
REPEATS=1
MARKER=0
while (($#)); do
  case "$1" in
    --quick) NUM_DEV=6; NUM_TEST=6 ;;
    --dev) NUM_DEV="$2"; shift ;;
    --test) NUM_TEST="$2"; shift ;;
    --views) PRESET="random$2"; shift ;;
    --preset) PRESET="$2"; shift ;;
    --no_dev_cases) DEV_CASES=0 ;;
    --repeats) REPEATS="$2"; shift ;;
    --marker) MARKER=1; DEV_CASES=0 ;;
    --out) OUT="$2"; shift ;;
    --) shift; FLAGS=("$@"); break ;;
    *) echo "benchmark_random: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
case "$PRESET" in
  random2 | random3 | phone2 | phone3 | phone10) ;;
  *) echo "benchmark_random: --preset must be random2, random3, phone2, phone3 or phone10 (--views 2 or 3)" >&2; exit 2 ;;
esac
DEV_CASE_GLOB="*"
[[ "$PRESET" == phone* ]] && DEV_CASE_GLOB="*phone*"
[[ -x "$BIN" ]] || { echo "benchmark_random: $BIN not built (run scripts/setup.sh)" >&2; exit 1; }
SHARED="${DPFACE_SHARED_DIR:-$ROOT/../shared}"
[[ -d "$SHARED/data" ]] || { echo "benchmark_random: shared data not found at $SHARED" >&2; exit 1; }
export GLOG_logtostderr=1 QT_QPA_PLATFORM=offscreen
export EVAL_ITERATIONS=0  # the per-iteration curve is benchmark.sh's
mkdir -p "$OUT"/{data,runs,eval,logs}
source "$ROOT/scripts/bench_common.sh"
START=$(date +%s)

CASES=()
SYNTH_FLAGS=()
SUFFIX=""
if ((MARKER)); then
  SYNTH_FLAGS=(--Synthesizer.marker aruco --Synthesizer.marker_size_mm 50 --Subject.random_scale 1)
  FLAGS=(--Scale.reference aruco:DICT_4X4_50:50 "${FLAGS[@]}")
  SUFFIX="_marker"
fi
for ((i = 0; i < NUM_DEV; i++)); do
  seed=$((1000 + i)); name="dev_${seed}_$PRESET$SUFFIX"
  synth "$name" ict "$seed" "$PRESET" "${SYNTH_FLAGS[@]}" && CASES+=("$name")
done
for ((i = 0; i < NUM_TEST; i++)); do
  seed=$((2000 + i)); name="test_${seed}_$PRESET$SUFFIX"
  synth "$name" ict "$seed" "$PRESET" "${SYNTH_FLAGS[@]}" && CASES+=("$name")
done
if ((DEV_CASES)) && [[ -d "$SHARED/data/dev_cases" ]]; then
  for dir in "$SHARED"/data/dev_cases/$DEV_CASE_GLOB/; do
    name="devcase_$(basename "$dir")"
    [[ -f "$OUT/data/$name/cameras.json" ]] ||
      /usr/bin/python3 "$ROOT/scripts/dev_case_to_dataset.py" "$dir" "$OUT/data/$name" \
        >"$OUT/logs/convert_$name.log" 2>&1 && CASES+=("$name")
  done
fi
echo "benchmark_random: ${#CASES[@]} datasets ready after $(($(date +%s) - START)) s"

i=0
for case in "${CASES[@]}"; do
  i=$((i + 1))
  echo "benchmark_random: case $i / ${#CASES[@]}: $case ($(($(date +%s) - START)) s)"
  ours "$case" ours --MeshRefiner.enabled 1 "${FLAGS[@]}"
  for ((r = 2; r <= REPEATS; r++)); do
    ours "$case" "repeat$r" --MeshRefiner.enabled 1 "${FLAGS[@]}"
  done
done
TOTAL=$(($(date +%s) - START))
echo "benchmark_random: runs finished after $TOTAL s"
/usr/bin/python3 "$ROOT/scripts/benchmark_report.py" --out "$OUT" --seconds "$TOTAL" --random 1
/usr/bin/python3 "$ROOT/scripts/bench_scale_report.py" "$OUT" | tee "$OUT/scale.md"
