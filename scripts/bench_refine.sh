#!/usr/bin/env bash
# Measures the mesh refiner (flame/mesh_refiner.h).
#
#   scripts/bench_refine.sh [BUILD_DIR] [WORKSPACE ...]
#
# 1. The synthetic acceptance case (a height-field face with 1 mm / 10 mm bumps, sigma 0.3 mm
#    noise, 5% outliers, a hole): recovered bump amplitude, noise left, pull inside the hole.
# 2. Timing at realistic sizes: an ICT-like fitted head of ~11k vertices (2 mm edges, upsampled to
#    ~44k) and fused clouds of 20k / 40k / 60k points; per-stage seconds.
# 3. For each WORKSPACE given (a dpface workspace with face/face.ply and dense/fused.ply): runs
#    `dpface mesh_refiner` and prints its summary (written to WORKSPACE/face/refine_summary.json).
# Wall times depend on the load of the machine: run it on an idle one (check `uptime`).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
shift || true
test_binary="$build/flame/dpface_flame_test"
if [[ ! -x "$test_binary" ]]; then
  echo "build $test_binary first: cmake --build $build --target dpface_flame_test" >&2
  exit 1
fi
echo "== load: $(uptime)"
echo "== synthetic acceptance case"
"$test_binary" --gtest_filter='MeshRefiner.RecoversMidFrequencyBumpsWithoutPullInHoles' 2>&1 |
  grep -E "^refined|^recovered|OK|FAILED"
echo "== timing at realistic sizes"
/usr/bin/time -f "user %U s, system %S s, wall %e s (all three sizes)" \
  "$test_binary" --gtest_also_run_disabled_tests \
  --gtest_filter='MeshRefiner.DISABLED_TimingAtRealisticSizes' 2>&1 | grep -E "^TIMING|^user"
for workspace in "$@"; do
  echo "== workspace $workspace"
  "$build/dpface" mesh_refiner --mesh "$workspace/face/face.ply" \
    --points "$workspace/dense/fused.ply" --output_path "$workspace/face/face_deformed.ply" \
    --summary_path "$workspace/face/refine_summary.json"
  cat "$workspace/face/refine_summary.json"
  echo
done
