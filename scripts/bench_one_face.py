#!/usr/bin/python3
"""The labelled set of the input check "one face, overlapping views" and each pair's evidence.

One-person pairs: the two views of `dpface synthesizer --preset random2` renders (dev seeds
1000-, test seeds 2000-; the preset draws the subject: an ICT-FaceKit identity from the seed, or
the Lee Perry-Smith head scan in 1 of 6), of `--preset phone2` renders (12 MP JPEG, EXIF), and
the two-view cases of ../shared/data/dev_cases (converted by scripts/dev_case_to_dataset.py).
Different-person pairs: one view of a render with the other view of a render of another
identity from the same split (seed s with s + 1 and with s + 7; two head-scan renders are one
person and are not paired), view 0 of each ICT dev case with view 1 of the next, and every pair of two different people among the real photos of
../shared/reference/images (its README says who is who: the two Willis photos are one person and
are a one-person pair here).

Every pair runs `dpface automatic_reconstructor` (fast settings after the pose stage: no FPR, no
mesh refinement, stereo at 320 px with 3 PatchMatch iterations; the input check runs on the
pose stage's evidence and does not depend on them). Recorded per pair: the run's exit code, wall
time, report.json's `seconds`, `failed_stage`, `message`, its `input_pairs[0]` (inlier ratio,
inlier epipolar residual, shading change, landmark epipolar, landmark residual and ratio,
baseline) and, for runs that got that far, the first fusion's point count and fit residual.

Usage: scripts/bench_one_face.py [--out DIR] [--dev N] [--test N] [--phone N] [--bin DPFACE]
                                 [--only REGEX] [--only-summary] [-- automatic_reconstructor flags...]
  defaults: DIR bench_out_one_face/ (git-ignored), 50 dev + 50 test random2 seeds, 2 + 2 phone2
  seeds; DPFACE_BIN or --bin picks the binary (copy it before a long run).
Output: DIR/evidence.json (one record per pair), DIR/summary.md (counts, refusals per class and
split, min/max of each feature per class and split); the summary is printed.
Only Debian's python3.
"""
import argparse
import itertools
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.environ.get("DPFACE_SHARED_DIR", os.path.join(ROOT, "..", "shared"))
FAST_FLAGS = ["--FacePoseRefinement.num_iterations", "0", "--MeshRefiner.enabled", "0",
              "--DenseWorkspace.max_image_size", "320", "--PatchMatchStereo.num_iterations", "3"]
# Who is in each real photo (../shared/reference/images/PROVENANCE.md).
REAL_PEOPLE = {
    "astronaut.png": "collins",
    "bald_guys_johnson.png": "johnson",
    "bald_guys_willis_phone.png": "willis",
    "bald_guys_willis_smile.png": "willis",
    "tom_cruise.png": "cruise",
    "voc2008_001322_left.png": "voc2008_001322_left",
    "voc2008_001322_right.png": "voc2008_001322_right",
    "voc2008_002470_man.png": "voc2008_002470_man",
    "voc2009_004587_man.png": "voc2009_004587_man",
}
# InputCheckOptions' defaults (min_inlier_ratio; min_inlier_epipolar x the 1 px RANSAC threshold).
RULE_RATIO = 0.7
RULE_EPIPOLAR_PX = 0.33
RULE_SIGMAS = 0.5  # InputCheck.evidence_sigmas
FEATURES = ["inlier_ratio", "num_inliers", "num_candidates", "inlier_epipolar_px",
            "shading_change", "landmark_epipolar", "landmark_residual", "residual_ratio",
            "baseline_deg", "num_fused_points", "fit_median_residual_mm", "seconds"]


def run(cmd, log):
    with open(log, "w") as f:
        return subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT)


def synth(binary, out, name, seed, preset):
    """Renders seed's dataset into out/data/name (kept when there); its identity or None."""
    directory = os.path.join(out, "data", name)
    if not os.path.exists(os.path.join(directory, "cameras.json")):
        code = run([binary, "synthesizer", "--output_path", directory, "--subject", "ict",
                    "--seed", str(seed), "--preset", preset, "--Subject.data_path",
                    os.path.join(SHARED, "data")], os.path.join(out, "logs", f"synth_{name}.log"))
        if code != 0:
            print(f"bench_one_face: synthesizer failed for {name}", file=sys.stderr)
            return None
    return identity(directory)


def identity(directory):
    """The person a dataset shows: 'lps' for the head scan, else 'ict:<seed>'."""
    with open(os.path.join(directory, "subject.json")) as f:
        subject = json.load(f)
    name = subject.get("subject", "")
    if name == "lps" or "lps" in str(subject.get("source", "")).lower():
        return "lps"
    return f"{name or 'ict'}:{subject.get('seed', directory)}"


def images_of(directory):
    folder = os.path.join(directory, "images")
    return sorted(os.path.join(folder, f) for f in os.listdir(folder))


def record(binary, out, pair, flags):
    """Runs the reconstructor on pair's photos; the pair's record with its evidence."""
    case = os.path.join(out, "pairs", pair["name"])
    shutil.rmtree(case, ignore_errors=True)
    os.makedirs(os.path.join(case, "images"))
    for source, name in pair["photos"]:
        shutil.copyfile(source, os.path.join(case, "images", name))
    log = os.path.join(case, "log.txt")
    start = time.time()
    code = run([binary, "automatic_reconstructor", "--image_path", os.path.join(case, "images"),
                "--workspace_path", os.path.join(case, "ws")] + FAST_FLAGS + flags, log)
    wall = time.time() - start
    result = {key: pair[key] for key in ("name", "label", "split", "kind")}
    result["photos"] = [name for _, name in pair["photos"]]
    result.update(exit_code=code, wall_seconds=round(wall, 3))
    with open(log) as f:
        errors = [line.strip() for line in f if line.startswith("error:")]
    result["error"] = errors[-1] if errors else ""
    report_path = os.path.join(case, "ws", "report.json")
    result["report_html"] = os.path.exists(os.path.join(case, "ws", "report.html"))
    if os.path.exists(report_path):
        with open(report_path) as f:
            report = json.load(f)
        result.update(success=report.get("success"), seconds=report.get("seconds"),
                      failed_stage=report.get("failed_stage", ""),
                      warnings=report.get("warnings", []))
        if report.get("input_pairs"):
            result.update(report["input_pairs"][0])
        iterations = report.get("iterations") or []
        if iterations:
            result["num_fused_points"] = iterations[0].get("num_fused_points")
            result["fit_median_residual_mm"] = iterations[0].get("fit_median_residual_mm")
    # The workspaces are large (dense maps): keep the log and report only.
    for keep in ("report.json", "report.html"):
        path = os.path.join(case, "ws", keep)
        if os.path.exists(path):
            shutil.copyfile(path, os.path.join(case, keep))
    shutil.rmtree(os.path.join(case, "ws"), ignore_errors=True)
    return result


def build_pairs(args, binary):
    out = args.out
    pairs = []
    renders = {"dev": [], "test": []}
    for split, first, count in (("dev", 1000, args.dev), ("test", 2000, args.test)):
        for seed in range(first, first + count):
            name = f"{split}_{seed}_random2"
            person = synth(binary, out, name, seed, "random2")
            if person is None:
                continue
            photos = images_of(os.path.join(out, "data", name))
            renders[split].append((seed, person, photos))
            pairs.append(dict(name=name, label="one", split=split, kind="render",
                              photos=[(p, os.path.basename(p)) for p in photos]))
    for split, first in (("dev", 1000), ("test", 2000)):
        for seed in range(first, first + args.phone):
            name = f"{split}_{seed}_phone2"
            person = synth(binary, out, name, seed, "phone2")
            if person is None:
                continue
            photos = images_of(os.path.join(out, "data", name))
            pairs.append(dict(name=name, label="one", split=split, kind="phone",
                              photos=[(p, os.path.basename(p)) for p in photos]))
            renders.setdefault(split + "_phone", []).append((seed, person, photos))
    dev_cases = os.path.join(SHARED, "data", "dev_cases")
    for case in sorted(os.listdir(dev_cases)) if os.path.isdir(dev_cases) else []:
        if not os.path.isdir(os.path.join(dev_cases, case)):
            continue
        target = os.path.join(out, "data", "devcase_" + case)
        if not os.path.exists(os.path.join(target, "cameras.json")):
            code = run(["/usr/bin/python3", os.path.join(ROOT, "scripts", "dev_case_to_dataset.py"),
                        os.path.join(dev_cases, case), target],
                       os.path.join(out, "logs", f"convert_{case}.log"))
            if code != 0:
                continue
        photos = images_of(target)
        if len(photos) != 2:
            continue
        pairs.append(dict(name="devcase_" + case, label="one", split="dev", kind="dev_case",
                          photos=[(p, os.path.basename(p)) for p in photos]))
    # Different people: view 0 of seed s with view 1 of seed s + offset (and the reverse views
    # for the second offset), within a split; never two head-scan renders (one person).
    for split in ("dev", "test", "dev_phone", "test_phone"):
        items = renders.get(split, [])
        for offset, (view_a, view_b) in ((1, (0, 1)), (7, (1, 0))):
            if len(items) <= offset:
                continue
            for i, (seed, person, photos) in enumerate(items):
                other_seed, other_person, other_photos = items[(i + offset) % len(items)]
                if person == other_person:
                    continue
                a, b = photos[view_a], other_photos[view_b]
                kind = "render_mixed" if "lps" in (person, other_person) else "render"
                if split.endswith("_phone"):
                    kind = "phone"
                pairs.append(dict(
                    name=f"two_{split}_{seed}_{other_seed}_v{view_a}{view_b}", label="two",
                    split=split.replace("_phone", ""), kind=kind,
                    photos=[(a, f"s{seed}_{os.path.basename(a)}"),
                            (b, f"s{other_seed}_{os.path.basename(b)}")]))
    # Different people among the dev cases' ICT identities (341 x 512): view 0 of one with view 1
    # of the next.
    ict_cases = [p for p in pairs if p["kind"] == "dev_case" and "_ict_s3" in p["name"]]
    for case, other in zip(ict_cases, ict_cases[1:] + ict_cases[:1]):
        (a, name_a), (b, name_b) = case["photos"][0], other["photos"][1]
        short_a, short_b = case["name"].split("_s3")[-1], other["name"].split("_s3")[-1]
        pairs.append(dict(name=f"two_{case['name']}_s3{short_b}", label="two", split="dev",
                          kind="dev_case", photos=[(a, f"s3{short_a}_{name_a}"),
                                                   (b, f"s3{short_b}_{name_b}")]))
    real = os.path.join(SHARED, "reference", "images")
    for a, b in itertools.combinations(sorted(REAL_PEOPLE), 2):
        label = "one" if REAL_PEOPLE[a] == REAL_PEOPLE[b] else "two"
        pairs.append(dict(name=f"real_{os.path.splitext(a)[0]}_{os.path.splitext(b)[0]}",
                          label=label, split="real", kind="real",
                          photos=[(os.path.join(real, a), a), (os.path.join(real, b), b)]))
    return pairs


def refused(result):
    return result.get("exit_code", 0) != 0


def rule_refuses(result, ratio, epipolar_px, sigmas=None):
    """The pose-stage rule of face_prior/input_checks.h (NotOneFaceEvidence) on a record: both
    statistics past their limits by `sigmas` standard errors of their sample."""
    sigmas = RULE_SIGMAS if sigmas is None else sigmas
    p = result.get("inlier_ratio", -1)
    n = result.get("num_candidates", 0)
    if p < 0 or n <= 0:
        return False
    distance = result.get("inlier_epipolar_px", -1)
    ratio_error = math.sqrt(max(p * (1 - p), 1e-6) / n)
    distance_error = 1.2533 * distance / math.sqrt(max(1, result.get("num_inliers", 0)))
    return p + sigmas * ratio_error < ratio and distance - sigmas * distance_error > epipolar_px


def rule_lines(results, ratio, epipolar_px):
    """Per class and split: how many pairs the rule refuses, and its margins."""
    lines = ["", f"The rule: refused when inlier_ratio < {ratio} and inlier_epipolar_px > "
             f"{epipolar_px}, each by {RULE_SIGMAS} standard errors of its sample (pairs without a RANSAC are left to the checks for pairs without "
             "image matches).", "",
             "| class | split | pairs with a RANSAC | refused by the rule | margin: ratio | "
             "margin: epipolar px |", "|---|---|---|---|---|---|"]
    for label in ("one", "two"):
        for split in ("dev", "test", "real"):
            items = [r for r in results if r["label"] == label and r["split"] == split and
                     r.get("inlier_ratio", -1) >= 0]
            if not items:
                continue
            hit = [r for r in items if rule_refuses(r, ratio, epipolar_px)]
            if label == "one":  # nearest one-face pair to each threshold
                ratio_margin = min(r["inlier_ratio"] - ratio for r in items)
                epipolar_margin = min(epipolar_px - r["inlier_epipolar_px"] for r in items)
            else:  # nearest refused two-face pair to each threshold
                ratio_margin = min((ratio - r["inlier_ratio"] for r in hit), default=float("nan"))
                epipolar_margin = min((r["inlier_epipolar_px"] - epipolar_px for r in hit),
                                      default=float("nan"))
            lines.append(f"| {label} | {split} | {len(items)} | {len(hit)} | "
                         f"{ratio_margin:+.3f} | {epipolar_margin:+.3f} |")
    lines.append("")
    lines.append("One-person margins are the nearest example to each threshold on its own side "
                 "(negative: past it; the pair is kept by the other feature); two-person margins "
                 "are those of the refused pairs.")
    return lines


def summary(results):
    lines = ["# One face, overlapping views: the labelled set", ""]
    lines.append("| class | split | kind | pairs | refused | refused in the pose stage |")
    lines.append("|---|---|---|---|---|---|")
    groups = {}
    for r in results:
        groups.setdefault((r["label"], r["split"], r["kind"]), []).append(r)
    for (label, split, kind), items in sorted(groups.items()):
        pose = sum(1 for r in items if r.get("failed_stage") == "iteration 0: pose")
        lines.append(f"| {label} | {split} | {kind} | {len(items)} | "
                     f"{sum(map(refused, items))} | {pose} |")
    lines += ["", "Min / max per class and split (refused pairs have no fused points or fit):", ""]
    lines.append("| feature | " + " | ".join(f"{l} {s}" for l in ("one", "two")
                                              for s in ("dev", "test", "real")) + " |")
    lines.append("|---" * 7 + "|")
    for feature in FEATURES:
        cells = []
        for label in ("one", "two"):
            for split in ("dev", "test", "real"):
                values = [r[feature] for r in results if r["label"] == label and
                          r["split"] == split and isinstance(r.get(feature), (int, float)) and
                          not isinstance(r.get(feature), bool)]
                cells.append(f"{min(values):.4g} / {max(values):.4g} ({len(values)})"
                             if values else "-")
        lines.append(f"| {feature} | " + " | ".join(cells) + " |")
    lines += rule_lines(results, RULE_RATIO, RULE_EPIPOLAR_PX)
    lines += ["", "Wrongly decided:", ""]
    for r in results:
        if (r["label"] == "one") == refused(r):
            lines.append(f"- {r['name']} ({r['label']}): exit {r['exit_code']}, "
                         f"{r.get('error', '')[:300]}")
    lines += ["", "Refusal times (report.json seconds) of the different-person pairs: "]
    times = sorted(r["seconds"] for r in results
                   if r["label"] == "two" and refused(r) and r.get("seconds") is not None)
    if times:
        lines[-1] += f"min {times[0]:.2f} s, median {times[len(times) // 2]:.2f} s, " \
                     f"max {times[-1]:.2f} s over {len(times)}"
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=os.path.join(ROOT, "bench_out_one_face"))
    parser.add_argument("--dev", type=int, default=50)
    parser.add_argument("--test", type=int, default=50)
    parser.add_argument("--phone", type=int, default=2)
    parser.add_argument("--bin", default=os.environ.get("DPFACE_BIN",
                                                        os.path.join(ROOT, "build", "dpface")))
    parser.add_argument("--only-summary", action="store_true",
                        help="summarise DIR/evidence.json again without running anything")
    parser.add_argument("--only", default="",
                        help="run only the pairs whose name matches this regular expression and "
                             "replace their records in DIR/evidence.json")
    parser.add_argument("flags", nargs="*", help="after --: automatic_reconstructor flags")
    args = parser.parse_args()
    os.environ.setdefault("GLOG_logtostderr", "1")
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    evidence = os.path.join(args.out, "evidence.json")
    if not args.only_summary:
        for sub in ("data", "logs", "pairs"):
            os.makedirs(os.path.join(args.out, sub), exist_ok=True)
        start = time.time()
        pairs = build_pairs(args, args.bin)
        print(f"bench_one_face: {len(pairs)} pairs ready after {time.time() - start:.0f} s",
              flush=True)
        results = []
        if args.only:
            pairs = [p for p in pairs if re.search(args.only, p["name"])]
            if os.path.exists(evidence):
                with open(evidence) as f:
                    names = {p["name"] for p in pairs}
                    results = [r for r in json.load(f) if r["name"] not in names]
        for i, pair in enumerate(pairs):
            results.append(record(args.bin, args.out, pair, args.flags))
            r = results[-1]
            print(f"bench_one_face: {i + 1} / {len(pairs)} {pair['name']} ({pair['label']}): "
                  f"exit {r['exit_code']}, inlier ratio {r.get('inlier_ratio')}, landmark "
                  f"epipolar {r.get('landmark_epipolar')}, {r['wall_seconds']:.1f} s", flush=True)
        with open(evidence + ".part", "w") as f:
            json.dump(results, f, indent=1)
        os.replace(evidence + ".part", evidence)
    with open(evidence) as f:
        results = json.load(f)
    text = summary(results)
    with open(os.path.join(args.out, "summary.md"), "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
