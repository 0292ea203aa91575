#!/usr/bin/env bash
# Focal length, relative rotation and image matches of the pose stage alone
# on randomised two-view datasets: `dpface synthesizer --preset random2` per seed, the
# detector's landmarks, then `dpface pose_estimator` (the pipeline's iteration-0 poses and focal;
# later FPR iterations keep the focal). Seconds per case instead of minutes for the whole
# pipeline (scripts/benchmark_random.sh), so the focal estimator can be tuned on the dev seeds.
#
# Usage: scripts/bench_focal.sh (--seeds FIRST COUNT | --cases NAME...) [--out DIR] [--tag TAG]
#                               [--exact landmarks|prior|both] [-- pose_estimator flags...]
#   dev seeds 1000-, test seeds 2000- (scripts/benchmark_random.sh's ranges; tune on dev only);
#   --cases: datasets already in DIR/data (e.g. links to benchmark_random.sh's converted
#   ../shared/data/dev_cases), named until the next option.
#   --exact: the renderer's exact inputs in place of the detector's landmarks (landmarks: the
#   dataset's landmarks_gt/), of the mean face (prior: its gt_landmarks3d.json as the 468-point
#   prior), or both; where the pose error comes from (docs/benchmarks.md, "exact inputs").
# DIR (default bench_out_focal/) keeps data/ and landmarks/ across runs (delete to redo them);
# poses/TAG/ and the table are redone each run (TAG, default "run", names a variant: a binary or a
# set of flags). DPFACE_BIN picks the binary.
# Output: the table (per lighting mode and overall) on stdout and in DIR/focal_TAG.md.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${DPFACE_BIN:-$ROOT/build/dpface}"
OUT="$ROOT/bench_out_focal"
FIRST=""
COUNT=0
NAMES=()
TAG=run
EXACT=""
while (($#)); do
  case "$1" in
    --seeds) FIRST="$2"; COUNT="$3"; shift 2 ;;
    --cases) while [[ $# -gt 1 && "$2" != --* ]]; do NAMES+=("$2"); shift; done ;;
    --out) OUT="$2"; shift ;;
    --tag) TAG="$2"; shift ;;
    --exact) EXACT="$2"; shift ;;
    --) shift; break ;;
    *) echo "bench_focal: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
case "$EXACT" in
  "" | landmarks | prior | both) ;;
  *) echo "bench_focal: --exact takes landmarks, prior or both, not '$EXACT'" >&2; exit 2 ;;
esac
((COUNT > 0 || ${#NAMES[@]} > 0)) || { echo "bench_focal: give --seeds FIRST COUNT or --cases" >&2; exit 2; }
[[ -x "$BIN" ]] || { echo "bench_focal: $BIN not built" >&2; exit 1; }
SHARED="${DPFACE_SHARED_DIR:-$ROOT/../shared}"
source "$ROOT/scripts/bench_common.sh"
export GLOG_logtostderr=1
mkdir -p "$OUT"/{data,landmarks,poses/$TAG,logs}
for ((i = 0; i < COUNT; i++)); do NAMES+=("seed_$((FIRST + i))"); done
CASES=()
for name in "${NAMES[@]}"; do
  seed="${name#seed_}"
  if [[ ! -f "$OUT/data/$name/cameras.json" ]]; then
    "$BIN" synthesizer --output_path "$OUT/data/$name" --subject ict --seed "$seed" \
      --preset random2 --Subject.data_path "$SHARED/data" >"$OUT/logs/synth_$name.log" 2>&1 ||
      { echo "bench_focal: synthesizer failed for $name" >&2; continue; }
  fi
  if [[ ! -f "$OUT/landmarks/$name/done" ]]; then
    "$BIN" face_detector --image_path "$OUT/data/$name/images" \
      --output_path "$OUT/landmarks/$name" >"$OUT/logs/detect_$name.log" 2>&1 &&
      touch "$OUT/landmarks/$name/done" ||
      { echo "bench_focal: face_detector failed for $name" >&2; continue; }
  fi
  landmarks="$OUT/landmarks/$name"
  inputs=()
  if [[ "$EXACT" == landmarks || "$EXACT" == both ]]; then landmarks="$OUT/data/$name/landmarks_gt"; fi
  if [[ "$EXACT" == prior || "$EXACT" == both ]]; then
    gt_prior_npy "$OUT/data/$name"
    inputs=(--Models.prior "$OUT/data/$name/gt_prior.npy")
  fi
  rm -rf "$OUT/poses/$TAG/$name" && mkdir -p "$OUT/poses/$TAG/$name"
  "$BIN" pose_estimator --image_path "$OUT/data/$name/images" \
    --landmarks_path "$landmarks" --output_path "$OUT/poses/$TAG/$name" "${inputs[@]}" "$@" \
    >"$OUT/poses/$TAG/$name.log" 2>&1 || echo "bench_focal: pose_estimator failed for $name" >&2
  CASES+=("$name")
done
/usr/bin/python3 "$ROOT/scripts/bench_focal_report.py" "$OUT" "$TAG" "${CASES[@]}" |
  tee "$OUT/focal_$TAG.md"
