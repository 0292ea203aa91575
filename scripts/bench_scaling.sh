#!/usr/bin/env bash
# Time and peak memory of `dpface automatic_reconstructor` against the image size and the view
# count, with the stage split: one phone-preset face (`dpface synthesizer --preset phoneN`,
# eval/random_conditions.h) rendered at 0.2, 1, 3 and 12 MP (Synthesizer.image_scale 0.127,
# 0.289, 0.5, 1 of 3024 x 4032) for 2 views, and at 12 MP for 3 and 10 views (phone3,
# phone10: the same seed's subject, their own cameras; `--views 50`: phone50). Every run is
# timed by /usr/bin/time -v (wall clock, peak resident memory of the pipeline and its COLMAP
# children) and split by the log's "<stage> took N s" lines (summed over the FPR iterations).
#
# Usage: scripts/bench_scaling.sh [--seed S] [--sizes "0.127 0.289 0.5 1"] [--views "3 10"]
#                                 [--baseline BIN] [--out DIR] [-- FLAGS...]
#   --seed S: the phone seed (default 2000, a test seed: reported, never tuned on)
#   --views: the view counts run at 12 MP besides the pair
#   --baseline BIN: also run each case with another dpface binary, just before ours (rows
#     <case>_baseline; "x first" is against that binary's first case), for ratios from one sitting
#   FLAGS after --: passed to every automatic_reconstructor run
# Default DIR: bench_out_scaling/ (git-ignored). Output: DIR/scaling.md (printed), DIR/runs.json.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${DPFACE_BIN:-$ROOT/build/dpface}"
OUT="$ROOT/bench_out_scaling"
SEED=2000
SIZES="0.127 0.289 0.5 1"
VIEWS="3 10"
BASELINE=""
FLAGS=()
while (($#)); do
  case "$1" in
    --seed) SEED="$2"; shift ;;
    --sizes) SIZES="$2"; shift ;;
    --views) VIEWS="$2"; shift ;;
    --baseline) BASELINE="$2"; shift ;;
    --out) OUT="$2"; shift ;;
    --) shift; FLAGS=("$@"); break ;;
    *) echo "bench_scaling: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
source "$ROOT/scripts/bench_common.sh"
bench_check_inputs bench_scaling
mkdir -p "$OUT"/{data,runs,logs}

reconstruct() {  # binary data run-name
  rm -rf "$OUT/runs/$3"
  echo "bench_scaling: $3"
  /usr/bin/time -v "$1" automatic_reconstructor --image_path "$2/images" \
    --workspace_path "$OUT/runs/$3" --MeshRefiner.enabled 1 "${FLAGS[@]}" \
    >"$OUT/logs/$3.log" 2>&1 || echo "bench_scaling: $3 failed (see $OUT/logs/$3.log)" >&2
}

CASES=()
run_case() {  # name preset scale
  local name=$1 data="$OUT/data/$1"
  [[ -f "$data/cameras.json" ]] ||
    "$BIN" synthesizer --output_path "$data" --seed "$SEED" --preset "$2" \
      --Synthesizer.image_scale "$3" --Subject.data_path "$SHARED/data" \
      >"$OUT/logs/synth_$name.log" 2>&1 ||
    { echo "bench_scaling: synthesizer failed for $name" >&2; return 1; }
  if [[ -n "$BASELINE" ]]; then
    reconstruct "$BASELINE" "$data" "${name}_baseline"
    CASES+=("${name}_baseline")
  fi
  reconstruct "$BIN" "$data" "$name"
  CASES+=("$name")
}

for scale in $SIZES; do run_case "pair_$scale" phone2 "$scale" || true; done
for views in $VIEWS; do run_case "views${views}_1" "phone$views" 1 || true; done

/usr/bin/python3 - "$OUT" "${CASES[@]}" <<'EOF'
import json, os, re, sys
out, cases = sys.argv[1], sys.argv[2:]
STAGES = ["Landmarks", "Pose estimation", "Bundle adjustment", "Dense workspace", "Dense stereo",
          "Stereo fusion", "Model fit", "Mesh refinement", "Texture and stereo support"]
rows, runs = [], {}
for case in cases:
    log = open(os.path.join(out, "logs", case + ".log"), errors="replace").read()
    data = case[:-len("_baseline")] if case.endswith("_baseline") else case
    cameras = json.load(open(os.path.join(out, "data", data, "cameras.json")))["images"]
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", log)
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", log)
    seconds = 0.0
    if wall:
        for part in wall.group(1).split(":"):
            seconds = seconds * 60 + float(part)
    stages = {s: sum(float(x) for x in re.findall(re.escape(s) + r" took ([\d.]+) s", log))
              for s in STAGES}
    run = {"views": len(cameras), "width": cameras[0]["width"], "height": cameras[0]["height"],
           "wall_s": seconds, "peak_mb": int(rss.group(1)) / 1024 if rss else None,
           "stages_s": stages, "success": "Automatic reconstruction took" in log}
    runs[case] = run
def first(case):  # the first case of the same binary
    same = [c for c in cases if c.endswith("_baseline") == case.endswith("_baseline")]
    return runs[same[0]]
md = ["| case | views | image | MP | wall s | x first | peak MB | " +
      " | ".join(s.lower() for s in STAGES) + " |",
      "|---|---|---|---|---|---|---|" + "---|" * len(STAGES)]
for case in cases:
    r = runs[case]
    base = first(case)
    ratio = r["wall_s"] / base["wall_s"] if base["wall_s"] else float("nan")
    md.append(f"| {case}{'' if r['success'] else ' (failed)'} | {r['views']} | "
              f"{r['width']}x{r['height']} | {r['width'] * r['height'] / 1e6:.1f} | "
              f"{r['wall_s']:.1f} | {ratio:.1f} | {r['peak_mb']:.0f} | " +
              " | ".join(f"{r['stages_s'][s]:.1f}" for s in STAGES) + " |")
open(os.path.join(out, "scaling.md"), "w").write("\n".join(md) + "\n")
json.dump(runs, open(os.path.join(out, "runs.json"), "w"), indent=1)
print("\n".join(md))
EOF
