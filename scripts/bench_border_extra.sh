#!/usr/bin/env bash
# The border measurements beyond benchmark_random.sh: phone-preset pairs (test seeds 2000, 2001,
# 2004) and 50-view cases (test seeds 2000, 2007), scored per ring by dpface evaluator; for 50
# views also OLD (another dpface binary, with OLD_MODELS as its DPFACE_MODELS_DIR) when given.
# Usage: [OLD=... OLD_MODELS=...] scripts/bench_border_extra.sh [OUT]   (default OUT:
# bench_out_border_extra/); prints one line per run; ring means are in OUT/ws_*/eval/metrics.json.
set -u
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="${1:-bench_out_border_extra}"; mkdir -p "$OUT"; cd "$OUT"
NEW="${NEW:-$ROOT/build/dpface}"; OLD="${OLD:-}"  # OLD: another binary to compare (with its DPFACE_MODELS_DIR in OLD_MODELS)
ev() { $NEW evaluator --prediction $1/face/face.ply --ground_truth $2 --prediction_landmarks $1/face/landmarks3d.json --output_path $1/eval --Evaluator.max_face_width_mm 600 2>&1 | tail -1; }
for seed in 2000 2001 2004; do
  d=phone_$seed; [[ -d $d ]] || $NEW synthesizer --output_path $d --subject ict --seed $seed --preset phone2 --Subject.data_path "${DPFACE_SHARED_DIR:-$ROOT/../shared}/data" > $d.synth.log 2>&1
  s=$(date +%s); $NEW automatic_reconstructor --image_path $d/images --workspace_path ws_$d --MeshRefiner.enabled 1 > ws_$d.log 2>&1; e=$(( $(date +%s)-s ))
  echo "$d new ${e}s $(ev ws_$d $d)"
done
for seed in 2000 2007; do
  d=fifty_$seed; [[ -d $d ]] || $NEW synthesizer --output_path $d --subject ict --seed $seed --preset fifty --Synthesizer.randomize 1 --Subject.data_path "${DPFACE_SHARED_DIR:-$ROOT/../shared}/data" > $d.synth.log 2>&1
  s=$(date +%s); $NEW automatic_reconstructor --image_path $d/images --workspace_path ws_new_$d --MeshRefiner.enabled 1 > ws_new_$d.log 2>&1; e=$(( $(date +%s)-s ))
  echo "$d new ${e}s $(ev ws_new_$d $d)"
  s=$(date +%s); [[ -n "$OLD" ]] && DPFACE_MODELS_DIR="${OLD_MODELS:-}" $OLD automatic_reconstructor --image_path $d/images --workspace_path ws_old_$d --MeshRefiner.enabled 1 > ws_old_$d.log 2>&1; e=$(( $(date +%s)-s ))
  echo "$d old ${e}s $(ev ws_old_$d $d)"
done
echo EXTRA_DONE
