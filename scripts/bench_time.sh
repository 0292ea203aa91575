#!/usr/bin/env bash
# End-to-end time of `dpface automatic_reconstructor` with its per-stage split and peak memory, on
# two-view datasets made by scripts/benchmark.sh (run it on an otherwise idle machine).
#
# Usage: scripts/bench_time.sh DATA_DIR [OUT_DIR] [-- extra automatic_reconstructor flags]
#   DATA_DIR  a benchmark's data folder (e.g. bench_full_s3/data); CASES="..." picks the cases
#             (default: ict01_two15 ict07_two25 lps_two15)
# Prints one line per case: total, summed stage seconds, landmarks, refinement, peak RSS, fused
# points per iteration.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${DPFACE_BIN:-$ROOT/build/dpface}"
DATA=${1:?usage: scripts/bench_time.sh DATA_DIR [OUT_DIR] [-- flags]}
OUT=${2:-/tmp/dpface_bench_time}
shift $(( $# >= 2 ? 2 : 1 ))
[[ "${1:-}" == "--" ]] && shift
CASES=${CASES:-"ict01_two15 ict07_two25 lps_two15"}
mkdir -p "$OUT"
for c in $CASES; do
  ws="$OUT/$c"
  rm -rf "$ws"
  /usr/bin/time -v "$BIN" automatic_reconstructor --image_path "$DATA/$c/images" \
    --workspace_path "$ws" "$@" >"$OUT/$c.log" 2>&1 || { echo "$c: failed (see $OUT/$c.log)"; continue; }
  /usr/bin/python3 - "$ws" "$OUT/$c.log" "$c" <<'PY'
import collections, json, re, sys
ws, log_path, name = sys.argv[1:4]
report = json.load(open(ws + "/report.json"))
log = open(log_path).read()
stages = collections.OrderedDict()
for iteration in report["iterations"]:
    for stage, seconds in iteration["stage_seconds"].items():
        stages[stage] = stages.get(stage, 0) + seconds
rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", log)
refine = re.findall(r"Mesh refinement took ([\d.]+) s", log)
landmarks = sum(float(s) for s in re.findall(r"(?:Face detection|Landmarks) took ([\d.]+) s", log))
print(name, "total %.2f s |" % report["seconds"],
      " ".join("%s %.2f" % item for item in stages.items()),
      "| landmarks %.2f | refinement %s | peak RSS %d MB | fused %s" % (
          landmarks, refine[-1] if refine else "-", int(rss.group(1)) // 1024 if rss else -1,
          [i["num_fused_points"] for i in report["iterations"]]))
PY
done
