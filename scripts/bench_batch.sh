#!/usr/bin/env bash
# Batch throughput: N small subjects (randomised two-view renders, 341x512 to 1080x1440) run one
# by one with `dpface automatic_reconstructor --num_threads T` (the sum of the single runs), then
# as one `dpface batch_reconstructor --Batch.num_workers W` in the same sitting; prints both and
# their ratio.
# Usage: scripts/bench_batch.sh [--subjects N] [--workers W] [--threads T] [--out DIR] [extra options]
#   defaults: 12 subjects (dev seeds 1000..), 2 workers, 2 threads (the machine's cores), DIR
#   bench_out_batch/; extra options go to every run (e.g. --FacePoseRefinement.num_iterations 0).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${DPFACE_BIN:-$ROOT/build/dpface}"
SHARED="${DPFACE_SHARED_DIR:-$ROOT/../shared}"
N=12; WORKERS=2; THREADS=$(nproc); OUT="$ROOT/bench_out_batch"; EXTRA=()
while (($#)); do
  case "$1" in
    --subjects) N="$2"; shift ;;
    --workers) WORKERS="$2"; shift ;;
    --threads) THREADS="$2"; shift ;;
    --out) OUT="$2"; shift ;;
    *) EXTRA+=("$1") ;;
  esac
  shift
done
export GLOG_logtostderr=1 QT_QPA_PLATFORM=offscreen
mkdir -p "$OUT/root" "$OUT/data"
for ((i = 0; i < N; i++)); do
  seed=$((1000 + i)); name="subject_$seed"
  if [[ ! -d "$OUT/root/$name" ]]; then
    if [[ -d "$SHARED/data" ]]; then
      "$BIN" synthesizer --subject ict --seed "$seed" --preset random2 --Subject.data_path "$SHARED/data" \
        --output_path "$OUT/data/$name" >/dev/null 2>&1
    else
      "$BIN" synthesizer --subject canonical --seed "$seed" --preset two20 --output_path "$OUT/data/$name" >/dev/null 2>&1
    fi
    cp -r "$OUT/data/$name/images" "$OUT/root/$name"
  fi
done
rm -rf "$OUT/single" "$OUT/batch"
single_total=0
for ((i = 0; i < N; i++)); do
  name="subject_$((1000 + i))"
  start=$(date +%s.%N)
  "$BIN" automatic_reconstructor --image_path "$OUT/root/$name" --workspace_path "$OUT/single/$name" \
    --num_threads "$THREADS" "${EXTRA[@]}" >"$OUT/single_$name.log" 2>&1 || echo "$name: failed (see $OUT/single_$name.log)"
  seconds=$(echo "$(date +%s.%N) - $start" | bc)
  single_total=$(echo "$single_total + $seconds" | bc)
  printf '%s single run %.1f s\n' "$name" "$seconds"
done
start=$(date +%s.%N)
"$BIN" batch_reconstructor --input_path "$OUT/root" --output_path "$OUT/batch" \
  --Batch.num_workers "$WORKERS" "${EXTRA[@]}" >"$OUT/batch.log" 2>&1 || true
batch=$(echo "$(date +%s.%N) - $start" | bc)
tail -2 "$OUT/batch.log"
printf 'single runs: %.1f s in all; batch (%d workers): %.1f s; ratio %.2f\n' \
  "$single_total" "$WORKERS" "$batch" "$(echo "$batch / $single_total" | bc -l)"
