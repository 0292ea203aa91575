#!/usr/bin/env bash
# Many views: dpface automatic_reconstructor against COLMAP 3.8's own SfM (CPU: SIFT
# feature_extractor + exhaustive_matcher + mapper) on the same randomised 50-view renders
# (`dpface synthesizer --preset fifty --Synthesizer.randomize 1`: 10 yaws in +-45 deg x 5 pitches,
# with the seed's lighting, camera, image and subject draws), in the same run.
#
# Usage: scripts/bench_fifty.sh [--seeds "2000 2001 ..."] [--out DIR] [-- extra dpface flags]
#   default seeds: the test range's first seed of each lighting mode (world, flash, head_turn,
#   two_lights), found by drawing seeds from 2000 on; never tuned on.
# Per case: the lighting mode and image size; the pairwise relative rotation error against the
# ground truth (median / p90 / worst, deg) of dpface's final sparse model, of COLMAP's SfM on the
# photos as they are, and of COLMAP's SfM with dpface's face masks (ImageReader.mask_path: the
# renders' backdrop shifts between views, which no rigid scene explains); the focal error; the
# time of dpface's pose stage (landmarks + iteration 0's pose estimation + bundle adjustment),
# of its whole pipeline with the stage split and peak memory, and of COLMAP's extract + match +
# map, as ratios; face.ply's similarity mean (dpface evaluator).
# Output: DIR/tables.md (printed), DIR/results.json. Default DIR: bench_out_fifty/ (git-ignored).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${DPFACE_BIN:-$ROOT/build/dpface}"
OUT="$ROOT/bench_out_fifty"
SEEDS=""
EXTRA=()
while (($#)); do
  case "$1" in
    --seeds) SEEDS="$2"; shift ;;
    --out) OUT="$2"; shift ;;
    --) shift; EXTRA=("$@"); break ;;
    *) echo "bench_fifty: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
[[ -x "$BIN" ]] || { echo "bench_fifty: $BIN not built (run scripts/setup.sh)" >&2; exit 1; }
SHARED="${DPFACE_SHARED_DIR:-$ROOT/../shared}"
[[ -d "$SHARED/data" ]] || { echo "bench_fifty: shared data not found at $SHARED" >&2; exit 1; }
command -v colmap >/dev/null || { echo "bench_fifty: colmap not on PATH" >&2; exit 1; }
PYTHON=${PYTHON:-/usr/bin/python3}  # Debian's, with python3-numpy
export GLOG_logtostderr=1 QT_QPA_PLATFORM=offscreen
mkdir -p "$OUT"

synth() {  # seed -> $OUT/s<seed>/data
  local data="$OUT/s$1/data"
  [[ -f "$data/cameras.json" ]] && return 0
  "$BIN" synthesizer --subject ict --seed "$1" --preset fifty --Synthesizer.randomize 1 \
    --Subject.data_path "$SHARED/data" --output_path "$data" > "$OUT/s$1/synth.log" 2>&1
}
mode_of() { "$PYTHON" -c "import json,sys; print(json.load(open(sys.argv[1]))['lighting']['mode'])" "$1"; }
now() { date +%s.%N; }

if [[ -z "$SEEDS" ]]; then
  declare -A FOUND=()
  for ((seed = 2000; seed < 2100 && ${#FOUND[@]} < 4; seed++)); do
    mkdir -p "$OUT/s$seed"
    synth "$seed"
    mode=$(mode_of "$OUT/s$seed/data/conditions.json")
    if [[ -z "${FOUND[$mode]:-}" ]]; then FOUND[$mode]=$seed; SEEDS+="$seed "; else rm -rf "$OUT/s$seed"; fi
  done
fi

for seed in $SEEDS; do
  case_dir="$OUT/s$seed"; data="$case_dir/data"; mkdir -p "$case_dir"
  synth "$seed"
  echo "bench_fifty: seed $seed ($(mode_of "$data/conditions.json"))"
  ws="$case_dir/ws"; rm -rf "$ws"
  start=$(now)
  /usr/bin/time -v "$BIN" automatic_reconstructor --image_path "$data/images" --workspace_path "$ws" \
    "${EXTRA[@]}" > "$case_dir/dpface.log" 2>&1 || echo "bench_fifty: dpface failed on $seed" >&2
  echo "$(now) $start" > "$case_dir/dpface.time"
  # As scripts/benchmark_random.sh scores: the dataset's GT and landmarks (NoW-style crop); the
  # head scan's GT includes neck and shoulders.
  "$BIN" evaluator --prediction "$ws/face/face.ply" --ground_truth "$data" \
    --prediction_landmarks "$ws/face/landmarks3d.json" --Evaluator.max_face_width_mm 600 \
    > "$case_dir/eval.log" 2>&1 || true
  for variant in raw masked; do
    c="$case_dir/colmap_$variant"; rm -rf "$c"; mkdir -p "$c/sparse"
    masks=()
    [[ "$variant" == masked ]] && masks=(--ImageReader.mask_path "$ws/dense/masks")
    t0=$(now)
    colmap feature_extractor --database_path "$c/db.db" --image_path "$data/images" \
      --ImageReader.single_camera 1 --ImageReader.camera_model SIMPLE_PINHOLE \
      --SiftExtraction.use_gpu 0 "${masks[@]}" > "$c/log.txt" 2>&1 || true
    t1=$(now)
    colmap exhaustive_matcher --database_path "$c/db.db" --SiftMatching.use_gpu 0 >> "$c/log.txt" 2>&1 || true
    t2=$(now)
    colmap mapper --database_path "$c/db.db" --image_path "$data/images" --output_path "$c/sparse" \
      >> "$c/log.txt" 2>&1 || true
    t3=$(now)
    echo "$t0 $t1 $t2 $t3" > "$c/time"
  done
done

"$PYTHON" - "$ROOT/scripts" "$OUT" $SEEDS <<'PY'
import glob, json, os, re, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from benchmark_report import read_colmap_binary, rotation_angle_deg
out, seeds = sys.argv[2], sys.argv[3:]
def read_model(folder):
    """{name: R_cam_from_world} and the first focal of a binary model; the largest of
    folder/*/ when folder holds numbered models (COLMAP's mapper)."""
    candidates = [folder] if os.path.exists(folder + "/images.bin") else sorted(
        glob.glob(folder + "/*/"))
    best = None
    for candidate in candidates:
        try:
            views = read_colmap_binary(candidate)
        except (OSError, KeyError):
            continue
        if best is None or len(views) > len(best):
            best = views
    if not best:
        return None, None
    return {name: r for name, (f, r) in best.items()}, next(iter(best.values()))[0]
def pairwise(gt, est):
    names = sorted(n for n in gt if n in est)
    errors = [rotation_angle_deg((est[b] @ est[a].T).T @ (gt[b] @ gt[a].T))
              for i, a in enumerate(names) for b in names[i + 1:]]
    return len(names), np.array(errors)
results = []
for seed in seeds:
    case = f"{out}/s{seed}"
    data = case + "/data"
    conditions = json.load(open(data + "/conditions.json"))
    gt_json = json.load(open(data + "/cameras.json"))
    gt = {i["name"]: np.array(i["R"]) for i in gt_json["images"]}
    true_focal = gt_json["images"][0]["K"][0][0]
    result = {"seed": int(seed), "lighting": conditions["lighting"]["mode"],
              "size": f'{conditions["camera"]["width"]}x{conditions["camera"]["height"]}',
              "true_focal_px": true_focal}
    t_end, t_start = map(float, open(case + "/dpface.time").read().split())
    result["dpface_seconds"] = t_end - t_start
    log = open(case + "/dpface.log").read()
    peak = re.search(r"Maximum resident set size \(kbytes\): (\d+)", log)
    result["dpface_peak_mb"] = int(peak.group(1)) / 1024 if peak else None
    stages = {}
    report_path = case + "/ws/report.json"
    if os.path.exists(report_path):
        report = json.load(open(report_path))
        landmarks = re.search(r"Landmarks took ([\d.]+) s", log)
        result["landmark_seconds"] = float(landmarks.group(1)) if landmarks else 0.0
        for it in report.get("iterations", []):
            for stage, seconds in it.get("stage_seconds", {}).items():
                stages[stage] = stages.get(stage, 0) + seconds
        first = report["iterations"][0].get("stage_seconds", {}) if report.get("iterations") else {}
        result["pose_stage_seconds"] = (result["landmark_seconds"] + first.get("pose", 0) +
                                        first.get("bundle_adjustment", 0))
        result["result_iteration"] = report.get("result_iteration")
    result["stage_seconds"] = stages
    ev = re.search(r"similarity mean ([\d.]+) median ([\d.]+) M90 ([\d.]+)", open(case + "/eval.log").read())
    result["face_similarity_mean_mm"] = float(ev.group(1)) if ev else None
    for label, folder in (("dpface", case + "/ws/sparse/0"), ("colmap_raw", case + "/colmap_raw/sparse"),
                          ("colmap_masked", case + "/colmap_masked/sparse")):
        rotations, focal = read_model(folder)
        entry = {}
        if rotations:
            n, e = pairwise(gt, rotations)
            entry = {"views": n, "median_deg": float(np.median(e)), "p90_deg": float(np.percentile(e, 90)),
                     "worst_deg": float(e.max()), "focal_error_pct": 100 * abs(focal / true_focal - 1)}
        if label != "dpface":
            t = list(map(float, open(case + f"/{label}/time").read().split()))
            entry.update({"extract_s": t[1] - t[0], "match_s": t[2] - t[1], "map_s": t[3] - t[2],
                          "total_s": t[3] - t[0]})
        result[label] = entry
    results.append(result)
json.dump(results, open(out + "/results.json", "w"), indent=1)
def rot(entry):
    if not entry.get("views"): return "no model"
    return "%.2f / %.2f / %.2f (%d views, f %.1f %%)" % (entry["median_deg"], entry["p90_deg"], entry["worst_deg"],
                                                      entry["views"], entry["focal_error_pct"])
lines = ["# dpface at 50 views against COLMAP 3.8 SfM (same images, same run)", "",
         "Relative rotation error between every two views against the ground truth: median / p90 / worst, deg.", "",
         "| seed | lighting | size | dpface | COLMAP SfM | COLMAP SfM, face masks | face.ply sim. mean (mm) |",
         "|---|---|---|---|---|---|---|"]
for r in results:
    face = "%.3f" % r["face_similarity_mean_mm"] if r["face_similarity_mean_mm"] is not None else "failed"
    lines.append(f'| {r["seed"]} | {r["lighting"]} | {r["size"]} | {rot(r["dpface"])} | {rot(r["colmap_raw"])} | '
                 f'{rot(r["colmap_masked"])} | {face} |')
lines += ["", "Time, s (ratio = COLMAP's extract + match + map over dpface's pose stage: landmarks + iteration 0's pose + bundle adjustment).", "",
          "| seed | dpface pose stage | COLMAP (raw) extract + match + map | ratio | COLMAP (masked) | dpface pipeline | stage split | peak MB | result iteration |",
          "|---|---|---|---|---|---|---|---|---|"]
for r in results:
    raw, masked = r["colmap_raw"], r["colmap_masked"]
    pose = r.get("pose_stage_seconds", float("nan"))
    split = ", ".join("%s %.0f" % (k, v) for k, v in sorted(r["stage_seconds"].items(), key=lambda kv: -kv[1]))
    lines.append("| %d | %.1f | %.1f + %.1f + %.1f = %.1f | %.2f | %.1f | %.1f | %s | %.0f | %s |" % (
        r["seed"], pose, raw["extract_s"], raw["match_s"], raw["map_s"], raw["total_s"], raw["total_s"] / pose,
        masked["total_s"], r["dpface_seconds"], split, r["dpface_peak_mb"] or 0, r.get("result_iteration")))
open(out + "/tables.md", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
