#!/usr/bin/env bash
# More views, better faces? Per seed of the randomised benchmark's test range (every
# condition drawn from the seed, `--Synthesizer.randomize 1`), dpface automatic_reconstructor on
#   - three views at yaw -25, 0, 25 deg, and each of their three two-view pairs (the same photos);
#   - ten views at yaw -45 .. 45 deg in steps of 10;
# scored by dpface evaluator as scripts/benchmark_random.sh scores (similarity mean, mm). With
# --fifty DIR (scripts/bench_fifty.sh's output) the 50-view face of the same seed is added.
#
# Usage: scripts/bench_views.sh [--seeds "2001 2004 2007"] [--fifty DIR] [--out DIR]
# Output: DIR/tables.md (printed). Default DIR: bench_out_views/ (git-ignored).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${DPFACE_BIN:-$ROOT/build/dpface}"
OUT="$ROOT/bench_out_views"
SEEDS="2001 2004 2007"
FIFTY=""
while (($#)); do
  case "$1" in
    --seeds) SEEDS="$2"; shift ;;
    --fifty) FIFTY="$2"; shift ;;
    --out) OUT="$2"; shift ;;
    *) echo "bench_views: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
[[ -x "$BIN" ]] || { echo "bench_views: $BIN not built (run scripts/setup.sh)" >&2; exit 1; }
SHARED="${DPFACE_SHARED_DIR:-$ROOT/../shared}"
[[ -d "$SHARED/data" ]] || { echo "bench_views: shared data not found at $SHARED" >&2; exit 1; }
export GLOG_logtostderr=1 QT_QPA_PLATFORM=offscreen
mkdir -p "$OUT"

score() {  # data ws -> "mean" or "failed"
  if "$BIN" evaluator --prediction "$2/face/face.ply" --ground_truth "$1" \
      --prediction_landmarks "$2/face/landmarks3d.json" --Evaluator.max_face_width_mm 600 \
      > "$2.eval.log" 2>&1; then
    sed -n 's/^similarity mean \([0-9.]*\).*/\1/p' "$2.eval.log" | head -1
  else
    echo failed
  fi
}
run() {  # images ws -> seconds
  local start=$(date +%s.%N)
  "$BIN" automatic_reconstructor --image_path "$1" --workspace_path "$2" > "$2.log" 2>&1 || true
  echo "$(date +%s.%N) - $start" | bc
}

{
  echo "# Faces by view count (similarity mean, mm; dpface automatic_reconstructor, default options)"
  echo
  echo "| seed | lighting | 2 views (-25, 0) | 2 views (0, 25) | 2 views (-25, 25) | 3 views | 10 views | 50 views |"
  echo "|---|---|---|---|---|---|---|---|"
} > "$OUT/tables.md"
for seed in $SEEDS; do
  case_dir="$OUT/s$seed"; mkdir -p "$case_dir"
  for spec in "three:-25,0,25" "ten:-45,-35,-25,-15,-5,5,15,25,35,45"; do
    name=${spec%%:*}
    [[ -f "$case_dir/$name/cameras.json" ]] || "$BIN" synthesizer --subject ict --seed "$seed" \
      --Camera.yaws_deg="${spec#*:}" --Synthesizer.randomize 1 --Subject.data_path "$SHARED/data" \
      --output_path "$case_dir/$name" > "$case_dir/$name.synth.log" 2>&1
  done
  three="$case_dir/three"
  mode=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['lighting']['mode'])" "$three/conditions.json")
  cells=()
  for pair in "00 01" "01 02" "00 02"; do
    set -- $pair
    images="$case_dir/pair_$1_$2"; rm -rf "$images" "$images.ws"; mkdir -p "$images"
    for v in "$@"; do cp "$three"/images/view_"$v".* "$images/"; done
    seconds=$(run "$images" "$images.ws")
    cells+=("$(score "$three" "$images.ws") ($(printf %.0f "$seconds") s)")
  done
  for name in three ten; do
    rm -rf "$case_dir/$name.ws"
    seconds=$(run "$case_dir/$name/images" "$case_dir/$name.ws")
    cells+=("$(score "$case_dir/$name" "$case_dir/$name.ws") ($(printf %.0f "$seconds") s)")
  done
  fifty="—"
  if [[ -n "$FIFTY" && -f "$FIFTY/s$seed/eval.log" ]]; then
    fifty=$(sed -n 's/^similarity mean \([0-9.]*\).*/\1/p' "$FIFTY/s$seed/eval.log" | head -1)
  fi
  echo "| $seed | $mode | ${cells[0]} | ${cells[1]} | ${cells[2]} | ${cells[3]} | ${cells[4]} | $fifty |" >> "$OUT/tables.md"
  echo "bench_views: seed $seed done"
done
cat "$OUT/tables.md"
