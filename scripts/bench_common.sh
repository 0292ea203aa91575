# Shared by scripts/benchmark.sh, benchmark_random.sh, bench_scaling.sh and bench_focal.sh
# (sourced, not run): make a
# dataset, run the pipeline on it and score its outputs. Needs BIN, OUT (with data/, runs/,
# eval/, logs/) and SHARED set (bench_check_inputs sets it); EVAL_ITERATIONS=0 skips scoring
# each FPR iteration's fit.

bench_check_inputs() {  # script-name: BIN built, SHARED (the shared data's parent) found and set
  [[ -x "$BIN" ]] || { echo "$1: $BIN not built (run scripts/setup.sh)" >&2; exit 1; }
  SHARED="${DPFACE_SHARED_DIR:-$ROOT/../shared}"
  [[ -d "$SHARED/data" ]] || { echo "$1: shared data not found at $SHARED" >&2; exit 1; }
  export GLOG_logtostderr=1 QT_QPA_PLATFORM=offscreen
}

gt_prior_npy() {  # dataset-dir: writes DIR/gt_prior.npy, its gt_landmarks3d.json as a 468 x 3 prior
  /usr/bin/python3 -c 'import json, sys, numpy as np
np.save(sys.argv[2], np.asarray(json.load(open(sys.argv[1]))["landmarks"], dtype=np.float64))' \
    "$1/gt_landmarks3d.json" "$1/gt_prior.npy"
}

synth() {  # name subject seed preset [synthesizer flags...]
  local dir="$OUT/data/$1"
  # Reuse a dataset only when it was made with the scanner-rule GT (subject.json "gt_mesh").
  [[ -f "$dir/cameras.json" ]] && grep -q '"gt_mesh": "the surface a rig .* scans' "$dir/subject.json" 2>/dev/null && return 0
  "$BIN" synthesizer --output_path "$dir" --subject "$2" --seed "$3" --preset "$4" \
    --Subject.data_path "$SHARED/data" "${@:5}" >"$OUT/logs/synth_$1.log" 2>&1 ||
    { echo "benchmark: synthesizer failed for $1 (see $OUT/logs/synth_$1.log)" >&2; return 1; }
}

evaluate() {  # case method prediction [prediction_landmarks | -] [evaluator flags...]
  local out="$OUT/eval/$1/$2"
  mkdir -p "$out"
  # The head scan's GT includes neck and shoulders (~400 mm wide): widen the plausibility check.
  local args=(--prediction "$3" --ground_truth "$OUT/data/$1" --output_path "$out"
              --Evaluator.max_face_width_mm 600)
  [[ -n "${4:-}" && -f "${4:-}" ]] && args+=(--prediction_landmarks "$4")
  (($# > 4)) && args+=("${@:5}")
  "$BIN" evaluator "${args[@]}" >"$out/log.txt" 2>&1 || echo "failed" >"$out/FAILED"
}

ours() {  # case variant [extra flags...]
  local case=$1 variant=$2; shift 2
  local ws="$OUT/runs/$case/$variant"
  mkdir -p "$ws"
  local start=$(date +%s%N)
  if "$BIN" automatic_reconstructor --image_path "$OUT/data/$case/images" --workspace_path "$ws" \
      "$@" >"$OUT/logs/${case}_$variant.log" 2>&1; then
    echo "$(( ($(date +%s%N) - start) / 1000000 ))" >"$ws/wall_ms.txt"
    # "Ours" is the model fit (face_fitted.ply; face.ply before it existed); the deformed face,
    # which the pipeline also writes as face.ply, is Table 4's second row.
    local fitted="$ws/face/face_fitted.ply"
    [[ -f "$fitted" ]] || fitted="$ws/face/face.ply"
    evaluate "$case" "$variant" "$fitted" "$ws/face/landmarks3d.json"
    if ((${EVAL_ITERATIONS:-1})); then
      for it in "$ws"/iterations/*/; do
        local k=$(basename "$it")
        evaluate "$case" "$variant.iter$k" "$it/face.ply" "$it/landmarks3d.json"
      done
    fi
    [[ -f "$ws/face/face_deformed.ply" ]] &&
      evaluate "$case" "$variant.deformed" "$ws/face/face_deformed.ply" "$ws/face/landmarks3d.json"
    if [[ "$variant" == ours ]]; then
      evaluate "$case" mean_face "$ws/face/model_mean.ply" "$ws/face/model_mean_landmarks3d.json"
    fi
  else
    mkdir -p "$OUT/eval/$case/$variant"
    tail -1 "$OUT/logs/${case}_$variant.log" >"$OUT/eval/$case/$variant/FAILED"
  fi
}
