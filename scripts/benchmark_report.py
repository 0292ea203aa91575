#!/usr/bin/python3
"""Tables and figures of scripts/benchmark.sh from its run folders (never hand-edited).

Reads OUT/eval/<case>/<method>/{metrics.json,cdf.csv,FAILED} and OUT/runs/<case>/<method>/report.json,
writes OUT/results.json, OUT/tables.md and OUT/index.html (offline: inline SVG, relative PNGs), and
prints the tables. Only Debian's python3 (+ numpy) is needed.

With --random 1 (scripts/benchmark_random.sh) the tables are per split (dev_*, test_*, devcase_*
cases) and, within each, overall and per condition from OUT/data/<case>/conditions.json; they add
the focal error (estimated vs cameras.json, in %) and the relative rotation error between the
views (deg), both from the result iteration's cameras (WS/iterations/<k>/done.json, else the
COLMAP model WS/sparse/0).
"""
import argparse
import hashlib
import html
import json
import os
import struct
import sys

import numpy as np

METHOD_LABELS = {
    "ours": "Ours (PnP prior + stereo + fit, 3 FPR)",
    "ours.iter0": "Ours without FPR",
    "ours.deformed": "Ours + non-rigid deformation",
    "baseline": "COLMAP SfM/MVS (plain)",
    "mean_face": "Mean face alone",
    "gt_landmarks": "GT landmarks",
    "gt_prior": "GT face as prior",
    "gt_both": "GT landmarks + GT face (~known cameras)",
    "ict_prior": "ICT mean as prior",
    "focal_given": "Focal given",
    "fpr_fitted": "FPR against the fitted face",
    "sgbm": "SGBM backend",
}


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def collect(out):
    """results[case][method] = {"similarity": {...}, "rigid": {...}} or {"failed": reason}."""
    results = {}
    eval_dir = os.path.join(out, "eval")
    for case in sorted(os.listdir(eval_dir)) if os.path.isdir(eval_dir) else []:
        for method in sorted(os.listdir(os.path.join(eval_dir, case))):
            folder = os.path.join(eval_dir, case, method)
            metrics = load_json(os.path.join(folder, "metrics.json"))
            if metrics and not os.path.exists(os.path.join(folder, "FAILED")):
                entry = {v: {k: metrics[v][k] for k in ("mean_mm", "median_mm", "m90_mm", "scale")}
                         for v in ("similarity", "rigid")}
                for v in ("similarity", "rigid"):  # per ring and region (when the GT had landmarks)
                    for part in ("rings", "regions"):
                        if metrics[v].get(part):
                            entry[v][part] = {g["name"]: g for g in metrics[v][part]}
                cdf = os.path.join(folder, "cdf.csv")
                if os.path.exists(cdf):
                    entry["cdf"] = np.loadtxt(cdf, delimiter=",", skiprows=1).tolist()
            else:
                reason = "failed"
                failed = os.path.join(folder, "FAILED")
                if os.path.exists(failed):
                    reason = open(failed).read().strip()[:200] or "failed"
                entry = {"failed": reason}
            results.setdefault(case, {})[method] = entry
    return results


def case_kind(case):
    if case.endswith("_fifty"):
        return "fifty"
    if case.endswith("_three"):
        return "three"
    return "two"


def aggregate(results, cases, method, variant):
    values = [results[c][method][variant] for c in cases
              if method in results[c] and "failed" not in results[c][method]]
    failures = sum(1 for c in cases if method in results[c] and "failed" in results[c][method])
    if not values:
        return None, failures
    return ({k: float(np.mean([v[k] for v in values])) for k in ("mean_mm", "median_mm", "m90_mm")},
            failures)


def table(results, cases, methods, title):
    lines = [f"### {title}", "",
             "| method | cases | failed | sim. mean | sim. median | sim. M90 | rigid mean | rigid median | rigid M90 |",
             "|---|---|---|---|---|---|---|---|---|"]
    for method in methods:
        present = [c for c in cases if method in results[c]]
        if not present:
            continue
        sim, failed = aggregate(results, present, method, "similarity")
        rig, _ = aggregate(results, present, method, "rigid")
        fmt = lambda m, k: f"{m[k]:.3f}" if m else "—"
        if method == "baseline":  # SfM has no metric scale: rigid numbers are meaningless
            rig = None
        lines.append(f"| {METHOD_LABELS.get(method, method)} | {len(present)} | {failed} | "
                     f"{fmt(sim, 'mean_mm')} | {fmt(sim, 'median_mm')} | {fmt(sim, 'm90_mm')} | "
                     f"{fmt(rig, 'mean_mm')} | {fmt(rig, 'median_mm')} | {fmt(rig, 'm90_mm')} |")
    return "\n".join(lines) + "\n"


def per_case_table(results, cases, methods, title, variant="similarity"):
    lines = [f"### {title} ({variant} mean, mm)", "",
             "| case | " + " | ".join(METHOD_LABELS.get(m, m) for m in methods) + " |",
             "|---|" + "---|" * len(methods)]
    for case in cases:
        cells = []
        for m in methods:
            e = results[case].get(m)
            cells.append("—" if e is None else ("fail" if "failed" in e else f"{e[variant]['mean_mm']:.3f}"))
        lines.append(f"| {case} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def fpr_curve(results, cases, prefix="ours"):
    curve = []
    for k in range(0, 10):
        method = f"{prefix}.iter{k}"
        sim, _ = aggregate(results, [c for c in cases if method in results[c]], method, "similarity")
        if sim is None:
            break
        curve.append((k, sim["mean_mm"]))
    return curve


def svg_lines(series, xlabel, ylabel, xmax=None, ymax=None, width=520, height=320):
    """series: [(label, [(x, y), ...])] -> inline SVG."""
    colours = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2",
               "#7f7f7f", "#bcbd22", "#17becf", "#000000", "#aec7e8"]
    xs = [x for _, pts in series for x, _ in pts] or [1]
    ys = [y for _, pts in series for _, y in pts] or [1]
    xmax = xmax or max(xs) or 1
    ymax = ymax or (max(ys) * 1.1 if max(ys) > 0 else 1)
    left, top, w, h = 60, 20, width - 80, height - 70
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'font-family="sans-serif" font-size="11">',
           f'<rect x="{left}" y="{top}" width="{w}" height="{h}" fill="none" stroke="#444"/>']
    for i in range(6):
        gx = left + w * i / 5
        gy = top + h - h * i / 5
        out.append(f'<text x="{gx:.0f}" y="{top + h + 14}" text-anchor="middle">{xmax * i / 5:.2g}</text>')
        out.append(f'<text x="{left - 6}" y="{gy + 4:.0f}" text-anchor="end">{ymax * i / 5:.2g}</text>')
    out.append(f'<text x="{left + w / 2}" y="{height - 20}" text-anchor="middle">{html.escape(xlabel)}</text>')
    out.append(f'<text x="14" y="{top + h / 2}" transform="rotate(-90 14 {top + h / 2})" '
               f'text-anchor="middle">{html.escape(ylabel)}</text>')
    for i, (label, pts) in enumerate(series):
        c = colours[i % len(colours)]
        p = " ".join(f"{left + w * min(x, xmax) / xmax:.1f},{top + h - h * min(y, ymax) / ymax:.1f}"
                     for x, y in pts)
        out.append(f'<polyline fill="none" stroke="{c}" stroke-width="2" points="{p}"/>')
        out.append(f'<line x1="{left + w - 190}" y1="{top + 14 + 14 * i}" x2="{left + w - 170}" '
                   f'y2="{top + 14 + 14 * i}" stroke="{c}" stroke-width="2"/>'
                   f'<text x="{left + w - 165}" y="{top + 18 + 14 * i}">{html.escape(label)}</text>')
    out.append("</svg>")
    return "\n".join(out)


def cdf_series(results, cases, methods):
    series = []
    for m in methods:
        curves = [np.asarray(results[c][m]["cdf"]) for c in cases
                  if m in results[c] and "cdf" in results[c][m]]
        if curves:
            mean = np.mean(curves, axis=0)
            series.append((METHOD_LABELS.get(m, m), list(zip(mean[:, 0], mean[:, 1]))))
    return series


def stage_times(out, cases, method="ours"):
    rows = []
    for case in cases:
        report = load_json(os.path.join(out, "runs", case, method, "report.json"))
        if not report:
            continue
        stages = {}
        for it in report.get("iterations", []):
            for stage, seconds in it.get("stage_seconds", {}).items():
                stages[stage] = stages.get(stage, 0.0) + seconds
        rows.append((case, report.get("seconds", 0.0), stages))
    return rows


def markdown_page(md):
    """The blocks of markdown `md` as the start of an HTML page (a list of lines)."""
    page = ["<!doctype html><html><head><meta charset='utf-8'><title>dpface benchmark</title>",
            "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:"
            "collapse}td,th{border:1px solid #ccc;padding:3px 6px}img{width:200px}</style></head><body>"]
    for block in md:
        for line in block.splitlines():
            if line.startswith("# "):
                page.append(f"<h1>{html.escape(line[2:])}</h1>")
            elif line.startswith("### "):
                page.append(f"<h3>{html.escape(line[4:])}</h3>")
            elif line.startswith("|---"):
                continue
            elif line.startswith("|"):
                cells = [html.escape(c.strip()) for c in line.strip("|").split("|")]
                page.append("<table><tr>" if not page[-1].startswith("<tr") and not page[-1].startswith("<table") else "")
                page.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
            else:
                if page and page[-1].startswith("<tr"):
                    page.append("</table>")
                if line.strip():
                    page.append(f"<p>{html.escape(line)}</p>")
        if page and page[-1].startswith("<tr"):
            page.append("</table>")
    return page


def write_results(out, results):
    with open(os.path.join(out, "results.json"), "w") as f:
        json.dump({k: {m: {kk: vv for kk, vv in e.items() if kk != "cdf"} for m, e in v.items()}
                   for k, v in results.items()}, f, indent=1)


# ---- the randomised benchmark (--random 1) ----

SPLITS = [("dev", "dev: seeds 1000-"), ("test", "test: seeds 2000- (never tuned on)"),
          ("devcase", "dev_cases: another renderer (../shared/data/dev_cases)")]


def quaternion_to_matrix(w, x, y, z):
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


# COLMAP camera models: id -> number of parameters (focal first).
COLMAP_MODEL_PARAMS = {0: 3, 1: 4, 2: 4, 3: 5, 4: 8, 5: 8, 6: 12, 7: 5, 8: 4, 9: 5, 10: 12}


def read_colmap_binary(sparse):
    """{image name: (focal_px, R_cam_from_world)} from cameras.bin and images.bin."""
    cameras = {}
    with open(os.path.join(sparse, "cameras.bin"), "rb") as f:
        for _ in range(struct.unpack("<Q", f.read(8))[0]):
            camera_id, model, _, _ = struct.unpack("<iiQQ", f.read(24))
            params = struct.unpack(f"<{COLMAP_MODEL_PARAMS[model]}d",
                                   f.read(8 * COLMAP_MODEL_PARAMS[model]))
            cameras[camera_id] = params[0]
    views = {}
    with open(os.path.join(sparse, "images.bin"), "rb") as f:
        for _ in range(struct.unpack("<Q", f.read(8))[0]):
            values = struct.unpack("<i7di", f.read(64))
            name = b""
            while (c := f.read(1)) != b"\0":
                name += c
            num_points = struct.unpack("<Q", f.read(8))[0]
            f.seek(24 * num_points, 1)
            views[name.decode()] = (cameras[values[8]], quaternion_to_matrix(*values[1:5]))
    return views


def estimated_cameras(ws):
    """{image name: (focal_px, R_cam_from_world)} of the result iteration, or None."""
    report = load_json(os.path.join(ws, "report.json")) or {}
    done = load_json(os.path.join(ws, "iterations", str(report.get("result_iteration", 0)),
                                  "done.json"))
    if done and "views" in done:
        return {v["image"]: (v["focal_length_px"], quaternion_to_matrix(*v["qvec_wxyz"]))
                for v in done["views"]}
    try:
        return read_colmap_binary(os.path.join(ws, "sparse", "0"))
    except (OSError, KeyError, struct.error):
        return None


def rotation_angle_deg(R):
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))))


def camera_errors(out, case):
    """(mean |f - f_true| / f_true in %, median relative-rotation error over view pairs, deg)."""
    truth = load_json(os.path.join(out, "data", case, "cameras.json"))
    estimated = estimated_cameras(os.path.join(out, "runs", case, "ours"))
    if not truth or not estimated:
        return None, None
    views = [(v["name"], v["K"][0][0], np.asarray(v["R"])) for v in truth["images"]
             if v["name"] in estimated]
    if not views:
        return None, None
    focal = float(np.mean([abs(estimated[n][0] - f) / f * 100 for n, f, _ in views]))
    pairs = []
    for i in range(len(views)):
        for j in range(i + 1, len(views)):
            Ri, Rj = views[i][2], views[j][2]
            Ei, Ej = estimated[views[i][0]][1], estimated[views[j][0]][1]
            pairs.append(rotation_angle_deg((Ej @ Ei.T) @ (Rj @ Ri.T).T))
    return focal, (float(np.median(pairs)) if pairs else None)


def focal_bin(factor):
    if factor < 1.2:
        return "focal 0.7-1.2 x long side"
    if factor < 1.7:
        return "focal 1.2-1.7 x long side"
    return "focal 1.7-2.2 x long side"


def size_bin(width, height):
    long_side = max(width, height)
    orientation = "landscape" if width > height else "portrait"
    if long_side <= 512:
        return f"size <= 512 px ({orientation})"
    if long_side <= 1024:
        return f"size 640-1024 px ({orientation})"
    if long_side <= 1440:
        return f"size 1440 px ({orientation})"
    return f"size 12 MP ({orientation})"


def case_conditions(out, case):
    """[(condition group, value)] of a case from its conditions.json."""
    c = load_json(os.path.join(out, "data", case, "conditions.json")) or {}
    camera, image, lighting = c.get("camera", {}), c.get("image", {}), c.get("lighting", {})
    groups = [("lighting", lighting.get("mode", "?"))]
    if lighting.get("specular"):
        groups.append(("lighting", "with specular lobe"))
    if lighting.get("per_view_exposure"):
        groups.append(("lighting", "exposure/WB differ per view"))
    if "focal_factor" in camera:
        groups.append(("focal", focal_bin(camera["focal_factor"])))
    if "width" in camera:
        groups.append(("size", size_bin(camera["width"], camera["height"])))
    fmt = image.get("format", "png")
    groups.append(("format", "png" if fmt == "png" else
                   ("jpg, no EXIF" if image.get("exif", "none") == "none" else "jpg + EXIF focal")))
    if camera.get("lens"):
        groups.append(("lens", f"phone {camera['lens']} lens"))
    if any(v.get("orientation", 1) not in (0, 1) for v in c.get("views", [])):
        groups.append(("image", "stored turned (EXIF orientation)"))
    if image.get("blur_sigma_px"):
        groups.append(("image", "defocus"))
    if image.get("background") == "texture":
        groups.append(("image", "textured background"))
    subject = c.get("subject", {})
    groups.append(("subject", subject.get("subject", "?") +
                   (" + expression" if subject.get("expression_max") else "")))
    return groups


def condition_groups(out, cases):
    """[((kind, value), member cases)]: all cases first, then each condition's."""
    groups = {}
    for case in cases:
        for group in case_conditions(out, case):
            groups.setdefault(group, []).append(case)
    return [(("all", "overall"), cases)] + sorted(groups.items())


def random_rows(results, out, cases, method):
    """Per case: (similarity, rigid, focal error %, relative rotation deg) or None if failed."""
    rows = {}
    for case in cases:
        entry = results.get(case, {}).get(method)
        if entry is None or "failed" in entry:
            rows[case] = None
            continue
        focal, rotation = camera_errors(out, case)
        rows[case] = (entry["similarity"], entry["rigid"], focal, rotation)
    return rows


def random_table(out, rows, cases, title):
    header = ("| condition | cases | failed | sim. mean | sim. median | sim. M90 | rigid mean | "
              "focal err. median (%) | rel. rotation median (deg) |")
    lines = [f"### {title}", "", header, "|---|---|---|---|---|---|---|---|---|"]
    ordered = condition_groups(out, cases)
    for (kind, value), members in ordered:
        ok = [rows[c] for c in members if rows.get(c)]
        failed = sum(1 for c in members if rows.get(c) is None)
        fmt = lambda values: f"{np.mean(values):.3f}" if values else "—"
        med = lambda values, digits: f"{np.median(values):.{digits}f}" if values else "—"
        focal = [r[2] for r in ok if r[2] is not None]
        rotation = [r[3] for r in ok if r[3] is not None]
        label = value if kind == "all" else f"{kind}: {value}"
        lines.append(f"| {label} | {len(members)} | {failed} | "
                     f"{fmt([r[0]['mean_mm'] for r in ok])} | {fmt([r[0]['median_mm'] for r in ok])} | "
                     f"{fmt([r[0]['m90_mm'] for r in ok])} | {fmt([r[1]['mean_mm'] for r in ok])} | "
                     f"{med(focal, 1)} | {med(rotation, 2)} |")
    return "\n".join(lines) + "\n"


RINGS = ("0.00-0.50", "0.50-0.70", "0.70-0.85", "0.85-1.00")
REGIONS = ("forehead", "eyes", "nose", "cheeks", "mouth", "chin_jaw")


def breakdown_table(out, rows, cases, title):
    """Per condition: the similarity mean of each ring of the crop radius and each region (means
    over cases), the worst case's outer ring, and the outer ring's share of the error."""
    header = ("| condition | cases | " + " | ".join(f"ring {r}" for r in RINGS) +
              " | outer ring: worst case | outer ring: share of error | outer ring: points > 2 mm | " +
              " | ".join(REGIONS) + " |")
    lines = [f"### {title}", "", header, "|---|---|" + "---|" * (len(RINGS) + 3 + len(REGIONS))]
    ordered = condition_groups(out, cases)
    for (kind, value), members in ordered:
        ok = [rows[c][0] for c in members if rows.get(c) and "rings" in rows[c][0]]
        if not ok:
            continue
        mean = lambda part, name, key="mean_mm": f"{np.mean([s[part][name][key] for s in ok]):.3f}"
        outer = [s["rings"][RINGS[-1]]["mean_mm"] for s in ok]
        label = value if kind == "all" else f"{kind}: {value}"
        lines.append(f"| {label} | {len(ok)} | " + " | ".join(mean("rings", r) for r in RINGS) +
                     f" | {max(outer):.3f} | {mean('rings', RINGS[-1], 'share_of_error')} | "
                     f"{mean('rings', RINGS[-1], 'fraction_over_2mm')} | " +
                     " | ".join(mean("regions", r) for r in REGIONS) + " |")
    return "\n".join(lines) + "\n"


def random_per_case(out, rows_fit, rows_final, cases, title):
    lines = [f"### {title}", "",
             "| case | lighting | focal x | size | format | fit sim. mean | final sim. mean | "
             "final outer ring | final rigid mean | focal err. (%) | rel. rotation (deg) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for case in cases:
        c = load_json(os.path.join(out, "data", case, "conditions.json")) or {}
        camera, image = c.get("camera", {}), c.get("image", {})
        fit, final = rows_fit.get(case), rows_final.get(case)
        cell = lambda r, i: "fail" if r is None else f"{r[i]['mean_mm']:.3f}"
        extra = lambda r, i, d: "—" if r is None or r[i] is None else f"{r[i]:.{d}f}"
        fmt = image.get("format", "png") + ("" if image.get("exif", "none") == "none"
                                           else f" ({image['exif']})")
        ring = ("—" if final is None or "rings" not in final[0]
                else f"{final[0]['rings'][RINGS[-1]]['mean_mm']:.3f}")
        lines.append(f"| {case} | {c.get('lighting', {}).get('mode', '?')} | "
                     f"{camera.get('focal_factor', 0):.2f} | {camera.get('width')}x{camera.get('height')} | "
                     f"{fmt} | {cell(fit, 0)} | {cell(final, 0)} | {ring} | {cell(final, 1)} | "
                     f"{extra(final, 2, 1)} | {extra(final, 3, 2)} |")
    return "\n".join(lines) + "\n"


def file_digest(path):
    try:
        with open(path, "rb") as f:
            return hashlib.sha256(f.read()).hexdigest()
    except OSError:
        return None


def run_to_run_table(results, out, cases, title):
    """The spread of identical runs (workspaces ours, repeat2, ...): per case the largest minus
    the smallest final-face similarity mean, and whether every face.ply was bitwise equal."""
    spreads, equal, counted = [], 0, 0
    for case in cases:
        runs = sorted(m[:-len(".deformed")] for m in results.get(case, {})
                      if m.endswith(".deformed") and (m == "ours.deformed" or m.startswith("repeat")))
        if len(runs) < 2:
            continue
        errors = [results[case][r + ".deformed"] for r in runs]
        if any("failed" in e for e in errors):
            continue
        means = [e["similarity"]["mean_mm"] for e in errors]
        spreads.append(max(means) - min(means))
        digests = {file_digest(os.path.join(out, "runs", case, r, "face", "face.ply")) for r in runs}
        counted += 1
        equal += len(digests) == 1
    if not spreads:
        return ""
    return (f"### {title} — run-to-run spread ({len(runs)} identical runs per case)\n\n"
            f"| cases | face.ply bitwise equal | spread of sim. mean: median | max |\n"
            f"|---|---|---|---|\n| {counted} | {equal} / {counted} | "
            f"{np.median(spreads):.4f} mm | {max(spreads):.4f} mm |\n")


def random_report(results, out, seconds):
    md = [f"# dpface randomised benchmark ({seconds:.0f} s on this machine)\n",
          "Final face = the pipeline's face.ply (deformed fit, nostrils); mm; means over cases of "
          "each case's mean / median / M90; focal error and relative rotation: medians over "
          "cases.\n"]
    for prefix, title in SPLITS:
        cases = sorted(c for c in results if c.startswith(prefix + "_"))
        if not cases:
            continue
        final = random_rows(results, out, cases, "ours.deformed")
        fit = random_rows(results, out, cases, "ours")
        md.append(random_table(out, final, cases, f"{title} — final face"))
        md.append(breakdown_table(out, final, cases, f"{title} — final face per ring and region "
                                  "(similarity mean, mm)"))
        md.append(random_table(out, fit, cases, f"{title} — model fit"))
        md.append(random_per_case(out, fit, final, cases, f"{title} — per case"))
        md.append(run_to_run_table(results, out, cases, title))
    return md


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", required=True)
    parser.add_argument("--seconds", type=float, default=0)
    parser.add_argument("--quick", type=int, default=0)
    parser.add_argument("--random", type=int, default=0)
    args = parser.parse_args()
    out = args.out
    results = collect(out)
    if args.random:
        tables = "\n".join(random_report(results, out, args.seconds))
        with open(os.path.join(out, "tables.md"), "w") as f:
            f.write(tables)
        write_results(out, results)
        page = markdown_page(tables.split("\n\n"))
        page.append("</body></html>")
        with open(os.path.join(out, "index.html"), "w") as f:
            f.write("\n".join(p for p in page if p))
        print(tables)
        return 0
    two = [c for c in results if case_kind(c) == "two"]
    three = [c for c in results if case_kind(c) == "three"]
    fifty = [c for c in results if case_kind(c) == "fifty"]
    ablated = [c for c in two if "gt_landmarks" in results[c]]

    md = [f"# dpface benchmark ({'quick' if args.quick else 'full'}; {args.seconds:.0f} s on this machine)\n"]
    md.append(table(results, two, ["ours", "ours.iter0", "baseline", "mean_face"],
                    "Table 1: two views"))
    md.append(per_case_table(results, two, ["ours", "ours.iter0", "baseline", "mean_face"],
                             "Table 1 per case"))
    md.append(table(results, ablated, ["ours", "ours.iter0", "gt_landmarks", "gt_prior", "gt_both",
                                       "ict_prior", "focal_given", "fpr_fitted", "sgbm"],
                    "Table 2: ablation (two views)"))
    md.append(table(results, three, ["ours", "ours.iter0", "baseline"], "Table 3: three views"))
    md.append(table(results, fifty, ["ours", "ours.iter0", "baseline"], "50 views (upper bound)"))
    md.append(table(results, two, ["ours", "ours.deformed"],
                    "Table 4: before / after non-rigid deformation (two views)"))
    md.append(per_case_table(results, two, ["ours", "ours.deformed"], "Table 4 per case"))
    curve = fpr_curve(results, two)
    if curve:
        md.append("### Figure 5: error per FPR iteration (two views, similarity mean, mm)\n\n" +
                  " | ".join(f"iter {k}: {v:.3f}" for k, v in curve) + "\n")
    times = stage_times(out, two)
    if times:
        md.append("### Per-stage times, ours, two views (s, summed over FPR iterations)\n")
        names = sorted({s for _, _, st in times for s in st})
        md.append("| case | total | " + " | ".join(names) + " |\n|---|---|" + "---|" * len(names))
        for case, total, st in times:
            md.append(f"| {case} | {total:.1f} | " + " | ".join(f"{st.get(n, 0):.2f}" for n in names) + " |")
        md.append("")
    tables = "\n".join(md)
    with open(os.path.join(out, "tables.md"), "w") as f:
        f.write(tables)
    write_results(out, results)

    page = markdown_page(md)
    page.append("<h3>Figure 3: CDF of per-point error (two views, similarity alignment)</h3>")
    page.append(svg_lines(cdf_series(results, two, ["ours", "ours.iter0", "baseline", "mean_face",
                                                     "ours.deformed"]),
                          "error (mm)", "fraction of points", xmax=5, ymax=1))
    if curve:
        page.append("<h3>Figure 5: error per FPR iteration</h3>")
        page.append(svg_lines([("ours (similarity mean)", curve)], "FPR iteration", "mean error (mm)"))
    page.append("<h3>Figure 4: error maps (blue 0 mm → yellow ≥ 3 mm), similarity alignment</h3>")
    for case in (two[:4] + three[:1] + fifty[:1]):
        page.append(f"<p>{html.escape(case)}</p><p>")
        for m in ("ours", "ours.iter0", "baseline", "mean_face", "ours.deformed"):
            png = os.path.join("eval", case, m, "error_map_similarity.png")
            if os.path.exists(os.path.join(out, png)):
                page.append(f"<figure style='display:inline-block'><img src='{png}'>"
                            f"<figcaption>{html.escape(METHOD_LABELS.get(m, m))}</figcaption></figure>")
        page.append("</p>")
    page.append("<p>Renders of ICT-FaceKit faces use the texture of 'Infinite, 3D Head Scan' by Lee "
                "Perry-Smith (www.ir-ltd.net), CC BY 3.0.</p></body></html>")
    with open(os.path.join(out, "index.html"), "w") as f:
        f.write("\n".join(p for p in page if p))
    print(tables)
    print(f"benchmark: page {os.path.join(out, 'index.html')}")


if __name__ == "__main__":
    sys.exit(main())
