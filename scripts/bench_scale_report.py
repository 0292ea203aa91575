#!/usr/bin/env python3
"""The metric scale of a benchmark_random.sh run against the truth: per split (dev, test) and
source of the scale (a marker, triangulated or seen by one photo; the prior), the faces'
similarity- and rigid-aligned mean errors (the fitted face, `ours`), the true scale error and
whether the reported interval (scale * (1 +- interval_sigmas * relative_sigma), report.json
"scale") holds it.

The true relative size error of a face is 1 / s - 1, s the evaluator's similarity scale
(gt = s * R * prediction + t).

Usage: scripts/bench_scale_report.py OUT   (prints a markdown table)
"""
import json
import os
import statistics
import sys


def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def main():
    out = sys.argv[1]
    rows = {}
    for case in sorted(os.listdir(os.path.join(out, "runs"))):
        report = load(os.path.join(out, "runs", case, "ours", "report.json"))
        metrics = load(os.path.join(out, "eval", case, "ours", "metrics.json"))
        split = case.split("_")[0]
        if not report or not report.get("success") or not metrics or "scale" not in report:
            rows.setdefault((split, "failed"), []).append(None)
            continue
        scale = report["scale"]
        source = scale["source"] + ("/" + scale["method"] if "method" in scale else "")
        error = 1 / metrics["similarity"]["scale"] - 1
        k = scale.get("interval_sigmas", 2)
        rows.setdefault((split, source), []).append({
            "sim": metrics["similarity"]["mean_mm"],
            "rigid": metrics["rigid"]["mean_mm"],
            "error": error,
            "sigma": scale["relative_sigma"],
            "covered": abs(error) <= k * scale["relative_sigma"],
            "k": k,
        })
    print("| split | scale from | cases | sim. mean | rigid mean | rigid / sim. | median abs. "
          "scale error | mean reported sigma | covered by +-k sigma |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (split, source), cases in sorted(rows.items()):
        done = [c for c in cases if c]
        if not done:
            print(f"| {split} | {source} | {len(cases)} | | | | | | |")
            continue
        sim = statistics.mean(c["sim"] for c in done)
        rigid = statistics.mean(c["rigid"] for c in done)
        print(f"| {split} | {source} | {len(done)} | {sim:.3f} | {rigid:.3f} | {rigid / sim:.3f} | "
              f"{100 * statistics.median(abs(c['error']) for c in done):.2f} % | "
              f"{100 * statistics.mean(c['sigma'] for c in done):.2f} % | "
              f"{sum(c['covered'] for c in done)} / {len(done)} (k = {done[0]['k']:g}) |")


if __name__ == "__main__":
    main()
