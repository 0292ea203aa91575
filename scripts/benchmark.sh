#!/usr/bin/env bash
# The paper's experiments on synthetic data with ground truth:
#   Table 1  two views: ours vs plain COLMAP SfM/MVS vs the mean face alone
#   Table 2  ablations: GT landmarks, GT face as prior, both, no FPR, ICT prior, focal given,
#            FPR against the fitted face, the sgbm backend
#   Table 3  three views and the 50-view upper bound
#   Table 4  before/after non-rigid deformation (--MeshRefiner.enabled 1)
#   Figures  error per FPR iteration, CDFs per method, error maps, per-stage times
#
# Usage: scripts/benchmark.sh [--quick] [--out DIR] [--subjects N]
#   --quick     3 ICT subjects + the head scan at +-20 deg, one 3-view case, no 50-view case
#               (<= 10 minutes on 2 cores)
#   full        20 ICT subjects + the head scan at +-15 and +-25 deg, 5 three-view cases, one
#               50-view case (measured: 49 minutes on 2 cores)
# Output: DIR/index.html (opens offline), DIR/results.json, DIR/tables.md; the tables are printed.
# Everything is regenerated from the runs; nothing is hand-edited.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${DPFACE_BIN:-$ROOT/build/dpface}"
OUT="$ROOT/bench_out"
QUICK=0
SUBJECTS=""
while (($#)); do
  case "$1" in
    --quick) QUICK=1 ;;
    --out) OUT="$2"; shift ;;
    --subjects) SUBJECTS="$2"; shift ;;
    *) echo "benchmark: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
[[ -x "$BIN" ]] || { echo "benchmark: $BIN not built (run scripts/setup.sh)" >&2; exit 1; }
SHARED="${DPFACE_SHARED_DIR:-$ROOT/../shared}"
[[ -d "$SHARED/data" ]] || { echo "benchmark: shared data not found at $SHARED" >&2; exit 1; }
export DPFACE_ICT_DIR="${DPFACE_ICT_DIR:-$SHARED/data/ict_facekit}"
export GLOG_logtostderr=1 QT_QPA_PLATFORM=offscreen

if ((QUICK)); then
  N=${SUBJECTS:-3}; TWO_PRESETS=(two20); THREE_CASES=1; FIFTY=0; ABLATE_CASES=2
else
  N=${SUBJECTS:-20}; TWO_PRESETS=(two15 two25); THREE_CASES=5; FIFTY=1; ABLATE_CASES=6
fi
mkdir -p "$OUT"/{data,runs,eval,logs}
source "$ROOT/scripts/bench_common.sh"
START=$(date +%s)
echo "benchmark: $N ICT subjects + head scan, presets ${TWO_PRESETS[*]}, output $OUT"

baseline() {  # case
  local ws="$OUT/runs/$1/baseline"
  mkdir -p "$ws"
  if "$BIN" baseline_reconstructor --image_path "$OUT/data/$1/images" --workspace_path "$ws" \
      >"$OUT/logs/$1_baseline.log" 2>&1 && [[ -f "$ws/dense/meshed-poisson.ply" ]]; then
    # SfM has no metric scale: the size check is relaxed and only the similarity numbers count.
    evaluate "$1" baseline "$ws/dense/meshed-poisson.ply" - \
      --Evaluator.min_face_width_mm 1e-6 --Evaluator.max_face_width_mm 1e9
  else
    mkdir -p "$OUT/eval/$1/baseline"
    (grep "error:" "$OUT/logs/$1_baseline.log" | tail -1 || echo "no mesh") \
      >"$OUT/eval/$1/baseline/FAILED"
  fi
}

gt_inputs() {  # case -> prepares GT landmarks dir and GT prior
  local d="$OUT/data/$1"
  gt_prior_npy "$d"
  /usr/bin/python3 - "$d" <<'EOF'
import json, sys, os
d = sys.argv[1]
cams = json.load(open(os.path.join(d, "cameras.json")))
views = cams["images"]
f = views[0]["K"][0][0]
open(os.path.join(d, "focal.txt"), "w").write("%.6f" % f)
EOF
}

CASES2=()
for preset in "${TWO_PRESETS[@]}"; do
  for ((s = 1; s <= N; s++)); do
    name="ict$(printf %02d $s)_$preset"; synth "$name" ict "$s" "$preset"; CASES2+=("$name")
  done
  name="lps_$preset"; synth "$name" lps 0 "$preset"; CASES2+=("$name")
done
CASES3=()
for ((s = 1; s <= THREE_CASES; s++)); do
  name="ict$(printf %02d $s)_three"; synth "$name" ict "$s" three; CASES3+=("$name")
done
CASES50=()
if ((FIFTY)); then synth ict01_fifty ict 1 fifty; CASES50+=(ict01_fifty); fi
echo "benchmark: datasets ready after $(($(date +%s) - START)) s"

i=0
for case in "${CASES2[@]}"; do
  i=$((i + 1))
  echo "benchmark: two-view case $i / ${#CASES2[@]}: $case"
  ours "$case" ours --MeshRefiner.enabled 1
  baseline "$case"
  if ((i <= ABLATE_CASES)) || [[ "$case" == lps_* ]]; then
    gt_inputs "$case"
    ours "$case" gt_landmarks --landmarks_path "$OUT/data/$case/landmarks_gt"
    ours "$case" gt_prior --Models.prior "$OUT/data/$case/gt_prior.npy"
    ours "$case" gt_both --Models.prior "$OUT/data/$case/gt_prior.npy" \
      --landmarks_path "$OUT/data/$case/landmarks_gt"
    ours "$case" ict_prior --Models.prior ict
    ours "$case" focal_given --Camera.focal_length_px "$(cat "$OUT/data/$case/focal.txt")"
    ours "$case" fpr_fitted --FacePoseRefinement.prior fitted
    ours "$case" sgbm --PatchMatchStereo.backend sgbm
  fi
done
for case in "${CASES3[@]}"; do
  echo "benchmark: three-view case $case"
  ours "$case" ours
  baseline "$case"
done
for case in "${CASES50[@]}"; do
  echo "benchmark: 50-view case $case"
  ours "$case" ours --FacePoseRefinement.num_iterations 1
  baseline "$case"
done
TOTAL=$(($(date +%s) - START))
echo "benchmark: runs finished after $TOTAL s"
/usr/bin/python3 "$ROOT/scripts/benchmark_report.py" --out "$OUT" --seconds "$TOTAL" \
  --quick "$QUICK"
