#!/usr/bin/env python3
"""Table of scripts/bench_focal.sh: per lighting mode and overall, the focal error (median, 90th
percentile, worst, %), the relative rotation error between the two views (median, 90th
percentile, worst, deg) and the image matches
after the fundamental-matrix RANSAC (median), from OUT/poses/TAG/<case> (pose_estimator's model
and .log) and OUT/data/<case> (cameras.json, conditions.json).

Usage: bench_focal_report.py OUT TAG CASE..."""
import os
import re
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from benchmark_report import load_json, read_colmap_binary, rotation_angle_deg  # noqa: E402


def case_row(out, tag, case):
    truth = load_json(os.path.join(out, "data", case, "cameras.json"))
    conditions = load_json(os.path.join(out, "data", case, "conditions.json")) or {}
    mode = conditions.get("lighting", {}).get("mode", "?")
    exif = conditions.get("image", {}).get("exif", "none")
    log = os.path.join(out, "poses", tag, f"{case}.log")
    matches = None
    source = "?"
    if os.path.exists(log):
        text = open(log, errors="replace").read()
        found = re.findall(r"Face matches .*?: (\d+) of (\d+) candidates", text)
        if found:
            matches = int(found[0][0])
        sources = re.findall(r": f [0-9.e+]+ px \(([a-z ]+)[,)]", text)
        if sources:
            source = sources[0]
    try:
        estimated = read_colmap_binary(os.path.join(out, "poses", tag, case))
    except (OSError, KeyError, ValueError):
        return mode, exif, source, None, None, matches
    views = [(v["name"], v["K"][0][0], np.asarray(v["R"])) for v in truth["images"]
             if v["name"] in estimated]
    if len(views) < 2:
        return mode, exif, source, None, None, matches
    focal = float(np.mean([abs(estimated[n][0] - f) / f * 100 for n, f, _ in views]))
    (_, _, Ri), (_, _, Rj) = views[0], views[1]
    Ei, Ej = estimated[views[0][0]][1], estimated[views[1][0]][1]
    rotation = rotation_angle_deg((Ej @ Ei.T) @ (Rj @ Ri.T).T)
    return mode, exif, source, focal, rotation, matches


def main():
    out, tag, cases = sys.argv[1], sys.argv[2], sys.argv[3:]
    rows = {case: case_row(out, tag, case) for case in cases}
    print("| case | lighting | EXIF | focal source | focal err. % | rel. rotation deg | matches |")
    print("|---|---|---|---|---|---|---|")
    for case, (mode, exif, source, focal, rotation, matches) in rows.items():
        f = "failed" if focal is None else f"{focal:.1f}"
        r = "failed" if rotation is None else f"{rotation:.2f}"
        print(f"| {case} | {mode} | {exif} | {source} | {f} | {r} | {matches} |")
    print()
    print("| lighting | cases | failed | focal err. median % | p90 % | worst % "
          "| rel. rotation median deg | p90 deg | worst deg | matches median |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    modes = sorted({row[0] for row in rows.values()}) + ["all", "all, no EXIF focal"]
    for mode in modes:
        group = [row for row in rows.values()
                 if mode in ("all", row[0]) or (mode == "all, no EXIF focal" and row[1] == "none")]
        good = [row for row in group if row[3] is not None]
        matches = [row[5] for row in group if row[5] is not None]
        if not good:
            print(f"| {mode} | {len(group)} | {len(group)} | - | - | - | - | - | - | - |")
            continue
        focal = [row[3] for row in good]
        rotation = [row[4] for row in good]
        print(f"| {mode} | {len(group)} | {len(group) - len(good)} | {np.median(focal):.1f} | "
              f"{np.percentile(focal, 90):.1f} | {np.max(focal):.1f} | "
              f"{np.median(rotation):.2f} | {np.percentile(rotation, 90):.2f} | "
              f"{np.max(rotation):.2f} | {np.median(matches) if matches else '-'} |")


if __name__ == "__main__":
    main()
