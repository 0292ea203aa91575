#!/usr/bin/env bash
# Measurements of the model fitter (flame/model_fitter.h), printed to stdout:
#   1. self-consistency of ICT-FaceKit and the default model (sampled shapes, partial noisy clouds),
#      with the fit time and its ratio to a plain rigid ICP of the same points;
#   2. the Lee Perry-Smith scan's frontal surface (50k points) fitted by both models: closest-point
#      distances scan -> fitted surface (mean / median / p90), fit time vs a similarity ICP.
# Usage: scripts/bench_fit.sh [build folder] [shared folder]   (taskset -c 0,1 for "2 cores")
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
shared="${2:-$root/../shared}"
bench="$build/eval/dpface_fit_benchmark"
cmake --build "$build" --target dpface_fit_benchmark -j2 >/dev/null
model="$root/models/default_model.npz"
[[ -f "$model" ]] || "$bench" build "$model"
"$bench" synthetic ict "$shared/data/ict_facekit" 3
"$bench" synthetic "$model" "" 3
"$bench" lps ict "$shared"
"$bench" lps "$model" "$shared"
