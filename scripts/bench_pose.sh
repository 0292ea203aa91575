#!/usr/bin/env bash
# Pose-estimation benchmark: synthetic renders with exact cameras (dpface synthesizer),
# landmarks from dpface face_detector (MediaPipe FaceMesh in C++) or the exact projections plus
# noise, then dpface pose_estimator with each solver, prior and focal mode, scored against the
# ground-truth cameras. Optionally, COLMAP's own SfM on a 50-view case for time and accuracy.
#
# Usage: scripts/bench_pose.sh [BUILD_DIR=build] [OUT_DIR=/tmp/dpface_bench_pose]
# Environment:
#   SEEDS="1 2 ... 10"   ICT identities (presets two15, two20, two25 in turn, camera jitter on)
#   LPS=1                also the Lee Perry-Smith head scan (preset two20)
#   LANDMARKS=detector   detector | gt (exact projections) | noisy (exact + NOISE_PX Gaussian
#                        noise and 5% outliers)
#   NOISE_PX=1.5
#   PRIORS="canonical ict"
#   SOLVERS="epnp upnp sqpnp"
#   EXTRA=""             extra pose_estimator flags for every run (e.g. weights)
#   VARIANTS="default="  ';'-separated LABEL=FLAGS variants, each run for every prior, solver and
#                        focal mode and reported as its own rows (before/after in one run), e.g.
#                        VARIANTS="landmarks=--PoseEstimation.image_matches 0;matches=--PoseEstimation.image_matches 1"
#   FIFTY=0              1: also the 50-view case, ours versus colmap feature_extractor +
#                        exhaustive_matcher + mapper (CPU; minutes)
# Metrics per two-view case (degrees unless noted): relative rotation error |R2 R1^T (est) vs
# (GT)|; baseline direction error (angle between c2 - c1 in camera 1, est vs GT); focal error in %;
# camera-centre error in mm after a similarity alignment of the cameras (centres and points 100 mm
# along each optical axis) to GT; printed as median / worst per (prior, solver, focal mode).
set -euo pipefail

BUILD=${1:-build}
OUT=${2:-/tmp/dpface_bench_pose}
DPFACE="$BUILD/dpface"
SEEDS=${SEEDS:-"1 2 3 4 5 6 7 8 9 10"}
LPS=${LPS:-1}
LANDMARKS=${LANDMARKS:-detector}
NOISE_PX=${NOISE_PX:-1.5}
PRIORS=${PRIORS:-"canonical ict"}
SOLVERS=${SOLVERS:-"epnp upnp sqpnp"}
EXTRA=${EXTRA:-}
VARIANTS=${VARIANTS:-"default="}
FIFTY=${FIFTY:-0}
PYTHON=${PYTHON:-/usr/bin/python3}  # Debian python3 with python3-numpy
export GLOG_minloglevel=${GLOG_minloglevel:-1}

mkdir -p "$OUT"
presets=(two15 two20 two25)
cases=()
i=0
for seed in $SEEDS; do
  cases+=("ict|$seed|${presets[$((i % 3))]}")
  i=$((i + 1))
done
if [ "$LPS" = 1 ]; then cases+=("lps|0|two20"); fi

make_landmarks() {  # dataset folder -> landmark folder for $LANDMARKS
  local data=$1
  case "$LANDMARKS" in
    detector)
      [ -d "$data/landmarks_detector" ] ||
        "$DPFACE" face_detector --image_path "$data/images" --output_path "$data/landmarks_detector" \
          > "$data/face_detector.log" 2>&1
      echo "$data/landmarks_detector" ;;
    gt) echo "$data/landmarks_gt" ;;
    noisy)
      "$PYTHON" - "$data/landmarks_gt" "$data/landmarks_noisy" "$NOISE_PX" <<'PY'
import json, os, sys, zlib
import numpy as np
source, target, sigma = sys.argv[1], sys.argv[2], float(sys.argv[3])
os.makedirs(target, exist_ok=True)
for name in sorted(os.listdir(source)):
    data = json.load(open(os.path.join(source, name)))
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    points = np.array(data["faces"][0]["landmarks"], float)
    points[:, :2] += rng.normal(0, sigma, (len(points), 2))
    bad = rng.choice(len(points), len(points) // 20, replace=False)
    angle = rng.uniform(0, 2 * np.pi, len(bad))
    points[bad, 0] += 25 * np.cos(angle)
    points[bad, 1] += 25 * np.sin(angle)
    data["faces"][0]["landmarks"] = points.tolist()
    json.dump(data, open(os.path.join(target, name), "w"))
PY
      echo "$data/landmarks_noisy" ;;
    *) echo "LANDMARKS must be detector, gt or noisy" >&2; exit 2 ;;
  esac
}

runs="$OUT/runs.txt"
: > "$runs"
for entry in "${cases[@]}"; do
  IFS='|' read -r subject seed preset <<< "$entry"
  data="$OUT/${subject}_${seed}_${preset}"
  if [ ! -f "$data/cameras.json" ]; then
    "$DPFACE" synthesizer --subject "$subject" --seed "$seed" --preset "$preset" \
      --Camera.jitter 1 --output_path "$data" > "$OUT/synth_${subject}_${seed}.log" 2>&1
  fi
  landmarks=$(make_landmarks "$data")
  mkdir -p "$data/poses_${LANDMARKS}"
  gt_focal=$("$PYTHON" -c "import json,sys; print(json.load(open(sys.argv[1]))['images'][0]['K'][0][0])" "$data/cameras.json")
  IFS=';' read -r -a variants <<< "$VARIANTS"
  for variant in "${variants[@]}"; do
    label=${variant%%=*}
    variant_flags=${variant#*=}
    for prior in $PRIORS; do
      for solver in $SOLVERS; do
        for focal in gt estimated; do
          run="$data/poses_${LANDMARKS}/${label}_${prior}_${solver}_${focal}"
          flags=(--PoseEstimation.solver "$solver" --Models.prior "$prior" --output_type TXT --color_points 0)
          if [ "$focal" = gt ]; then flags+=(--Camera.focal_length_px "$gt_focal"); fi
          start=$(date +%s.%N)
          # shellcheck disable=SC2086  # EXTRA and the variant's flags are word lists
          if "$DPFACE" pose_estimator --image_path "$data/images" --landmarks_path "$landmarks" \
               --output_path "$run" "${flags[@]}" $EXTRA $variant_flags > "$run.log" 2>&1; then
            seconds=$("$PYTHON" -c "import sys; print(float(sys.argv[2]) - float(sys.argv[1]))" "$start" "$(date +%s.%N)")
            echo "$label|$prior|$solver|$focal|$subject$seed|$run|$data/cameras.json|$seconds" >> "$runs"
          else
            echo "$label|$prior|$solver|$focal|$subject$seed|FAILED|$data/cameras.json|0" >> "$runs"
            tail -1 "$run.log" >&2
          fi
        done
      done
    done
  done
done

"$PYTHON" - "$runs" <<'PY'
import json, sys
import numpy as np

def quaternion_to_matrix(w, x, y, z):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])

def read_model(folder):
    cameras, images = {}, {}
    for line in open(folder + "/cameras.txt"):
        if line.startswith("#") or not line.strip(): continue
        f = line.split(); cameras[int(f[0])] = float(f[4])
    lines = [l for l in open(folder + "/images.txt") if not l.startswith("#")]
    for header in lines[0::2]:
        f = header.split()
        if len(f) < 10: continue
        q = [float(v) for v in f[1:5]]; t = np.array([float(v) for v in f[5:8]])
        images[f[9]] = (quaternion_to_matrix(*q), t, cameras[int(f[8])])
    return images

def angle(a, b):
    return np.degrees(np.arccos(np.clip((np.trace(a.T @ b) - 1) / 2, -1, 1)))

def umeyama(source, target):
    ms, mt = source.mean(0), target.mean(0)
    s, t = source - ms, target - mt
    u, d, vt = np.linalg.svd(t.T @ s / len(s))
    e = np.eye(3); e[2, 2] = np.sign(np.linalg.det(u @ vt))
    r = u @ e @ vt
    scale = np.trace(np.diag(d) @ e) / (s ** 2).sum(1).mean()
    return scale, r, mt - scale * r @ ms

rows = []
for line in open(sys.argv[1]):
    variant, prior, solver, focal, case, run, gt_path, seconds = line.strip().split("|")
    prior = variant + " " + prior
    if run == "FAILED":
        rows.append((prior, solver, focal, case, None)); continue
    gt = {i["name"]: i for i in json.load(open(gt_path))["images"]}
    est = read_model(run)
    names = sorted(gt)
    if any(n not in est for n in names):
        rows.append((prior, solver, focal, case, None)); continue
    R = {n: est[n][0] for n in names}; T = {n: est[n][1] for n in names}
    Rg = {n: np.array(gt[n]["R"]) for n in names}; Tg = {n: np.array(gt[n]["t"]) for n in names}
    C = {n: -R[n].T @ T[n] for n in names}; Cg = {n: -Rg[n].T @ Tg[n] for n in names}
    a, b = names[0], names[-1]
    rel = angle(R[b] @ R[a].T, Rg[b] @ Rg[a].T)
    base = R[a] @ (C[b] - C[a]); base_g = Rg[a] @ (Cg[b] - Cg[a])
    base_err = np.degrees(np.arccos(np.clip(base @ base_g / np.linalg.norm(base) / np.linalg.norm(base_g), -1, 1)))
    focal_err = np.median([abs(est[n][2] / gt[n]["K"][0][0] - 1) * 100 for n in names])
    src = np.array([C[n] for n in names] + [C[n] + 100 * R[n][2] for n in names])
    dst = np.array([Cg[n] for n in names] + [Cg[n] + 100 * Rg[n][2] for n in names])
    s, r, t = umeyama(src, dst)
    centre_err = np.mean([np.linalg.norm(s * r @ C[n] + t - Cg[n]) for n in names])
    rows.append((prior, solver, focal, case, (rel, base_err, focal_err, centre_err, float(seconds))))

groups = {}
for prior, solver, focal, case, metrics in rows:
    groups.setdefault((prior, solver, focal), []).append((case, metrics))
print("\n%-20s %-6s %-9s %4s | %-13s | %-13s | %-13s | %-13s | %s" % (
    "variant prior", "solver", "focal", "n", "rel.rot deg", "baseline deg", "focal err %", "centre mm",
    "s/run"))
print("%-44s | %-13s | %-13s | %-13s | %-13s |" % ("", "median worst", "median worst",
      "median worst", "median worst"))
for key in sorted(groups):
    values = [m for _, m in groups[key] if m is not None]
    failed = sum(1 for _, m in groups[key] if m is None)
    if not values:
        print("%-20s %-6s %-9s all %d failed" % (*key, failed)); continue
    v = np.array(values)
    cells = ["%5.2f %6.2f" % (np.median(v[:, k]), v[:, k].max()) for k in range(4)]
    print("%-20s %-6s %-9s %4d | %s | %s | %s | %s | %.2f%s" % (
        *key, len(v), *cells, np.median(v[:, 4]), "  (%d failed)" % failed if failed else ""))
print("\nper case (rel.rot deg, first prior/solver epnp):")
for key in sorted(groups):
    if key[1] != "epnp": continue
    print(" ", key, " ".join("%s:%.2f" % (c, m[0]) if m else "%s:FAIL" % c for c, m in groups[key]))
PY

if [ "$FIFTY" = 1 ]; then
  data="$OUT/ict_1_fifty"
  [ -f "$data/cameras.json" ] || "$DPFACE" synthesizer --subject ict --seed 1 --preset fifty \
    --output_path "$data" > "$OUT/synth_fifty.log" 2>&1
  landmarks=$(make_landmarks "$data")
  start=$(date +%s.%N)
  "$DPFACE" pose_estimator --image_path "$data/images" --landmarks_path "$landmarks" \
    --output_path "$data/ours" --output_type TXT --Camera.single_camera 1 $EXTRA > "$data/ours.log" 2>&1
  ours=$("$PYTHON" -c "import sys; print(float(sys.argv[2]) - float(sys.argv[1]))" "$start" "$(date +%s.%N)")
  rm -rf "$data/colmap" && mkdir -p "$data/colmap/sparse"
  start=$(date +%s.%N)
  colmap feature_extractor --database_path "$data/colmap/db.db" --image_path "$data/images" \
    --ImageReader.single_camera 1 --ImageReader.camera_model SIMPLE_PINHOLE \
    --SiftExtraction.use_gpu 0 > "$data/colmap/log.txt" 2>&1
  colmap exhaustive_matcher --database_path "$data/colmap/db.db" --SiftMatching.use_gpu 0 \
    >> "$data/colmap/log.txt" 2>&1
  colmap mapper --database_path "$data/colmap/db.db" --image_path "$data/images" \
    --output_path "$data/colmap/sparse" >> "$data/colmap/log.txt" 2>&1 || true
  theirs=$("$PYTHON" -c "import sys; print(float(sys.argv[2]) - float(sys.argv[1]))" "$start" "$(date +%s.%N)")
  if [ -d "$data/colmap/sparse/0" ]; then
    colmap model_converter --input_path "$data/colmap/sparse/0" --output_path "$data/colmap/sparse/0" \
      --output_type TXT > /dev/null 2>&1
  fi
  "$PYTHON" - "$data" "$ours" "$theirs" <<'PY'
import json, os, sys
import numpy as np
data, ours, theirs = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
def q2r(w, x, y, z):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
def read(folder):
    out = {}
    lines = [l for l in open(folder + "/images.txt") if not l.startswith("#")]
    for h in lines[0::2]:
        f = h.split()
        if len(f) >= 10: out[f[9]] = q2r(*map(float, f[1:5]))
    return out
gt = {i["name"]: np.array(i["R"]) for i in json.load(open(data + "/cameras.json"))["images"]}
def pairwise(est):
    names = sorted(n for n in gt if n in est); errors = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            a, b = names[i], names[j]
            d = (est[b] @ est[a].T).T @ (gt[b] @ gt[a].T)
            errors.append(np.degrees(np.arccos(np.clip((np.trace(d) - 1) / 2, -1, 1))))
    return len(names), np.array(errors)
for label, folder, seconds in (("dpface pose_estimator", data + "/ours", ours),
                               ("colmap SfM", data + "/colmap/sparse/0", theirs)):
    if not os.path.exists(folder + "/images.txt"):
        print("%-22s no model (%.1f s)" % (label, seconds)); continue
    n, e = pairwise(read(folder))
    print("%-22s %2d / %d views, pairwise relative rotation error median %.2f deg, p90 %.2f, "
          "worst %.2f; %.1f s" % (label, n, len(gt), np.median(e), np.percentile(e, 90), e.max(),
                                  seconds))
PY
fi
