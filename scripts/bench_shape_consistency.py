#!/usr/bin/python3
"""Does the landmarks' 3-D shape tell one face from two? A measurement for issue 28's "one face"
rule (docs/benchmarks.md, "exact inputs"); nothing in dpface uses it.

Per pair of photos, the default morphable model (models/default_model.npz: its identity and
expression modes sampled at the 468 FaceMesh landmarks by mediapipe468_barycentric) is fitted to
the two views' detector landmarks with a weak-perspective pose per view, twice: one identity
shared by the views, and one identity per view (expressions per view in both). The feature is the
shared fit's cost minus the separate fits' (landmarks normalised to an rms radius of 1; the
coefficients' weight --weight). One face should cost little to share; two faces more.

Pairs, as scripts/bench_one_face.py builds them: the two views of each random2 seed (one person);
view 0 of seed s with view 1 of s + 1, and view 1 of s with view 0 of s + 7 (two people, skipping
two head-scan renders); every pair of the real photos (one person only for the two Willis
photos).

Usage: scripts/bench_shape_consistency.py --focal_out DIR [--real_landmarks DIR] [--first 1000]
           [--count 50] [--identity_modes 60] [--expression_modes 40] [--weight 0.01]
           [--threshold T]
  DIR: scripts/bench_focal.sh's --out (its data/ and landmarks/); --real_landmarks: `dpface
  face_detector` run on ../shared/reference/images. Prints, per class, the feature's range and
  how many two-person pairs lie above the one-person maximum (or above --threshold, and how many
  one-person pairs too). Only Debian's python3 and numpy.
"""
import argparse
import glob
import json
import os

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAME_PERSON = {"bald_guys_willis_phone": "willis", "bald_guys_willis_smile": "willis"}


class LandmarkModel:
    def __init__(self, path, identity_modes, expression_modes):
        z = np.load(path)
        faces = z["faces"]
        corners = faces[z["mediapipe468_face_index"][:, 0]]
        weights = z["mediapipe468_barycentric"]
        num_vertices = z["mean"].shape[0]

        def at_landmarks(values):
            values = values.reshape(num_vertices, 3, -1)
            return np.einsum("nk,nkcm->ncm", weights, values[corners])

        self.mean = at_landmarks(z["mean"])[:, :, 0]
        self.identity = at_landmarks(z["identity_basis"])[:, :, :identity_modes]
        self.expression = at_landmarks(z["expression_basis"])[:, :, :expression_modes]


def read_landmarks(path):
    points = np.array(json.load(open(path))["faces"][0]["landmarks"])[:, :2]
    centred = points - points.mean(0)
    return centred / np.sqrt((centred ** 2).sum(1).mean())


def weak_perspective_pose(points3d, points2d):
    """Scale s, the first two rows of a rotation R and the offset t: points2d ~ s R points3d + t."""
    mean3, mean2 = points3d.mean(0), points2d.mean(0)
    affine = np.linalg.lstsq(points3d - mean3, points2d - mean2, rcond=None)[0].T
    u, singular, vt = np.linalg.svd(affine, full_matrices=False)
    rows, scale = u @ vt, singular.mean()
    return scale, rows, mean2 - scale * rows @ mean3


def fit_cost(model, views, shared, weight, iterations=15):
    """Alternates the poses and a linear solve of the coefficients; returns the final cost."""
    ki, ke, n = model.identity.shape[2], model.expression.shape[2], len(views)
    num_identity = ki if shared else ki * n
    identity = [np.zeros(ki)] * n
    expression = [np.zeros(ke)] * n
    for _ in range(iterations):
        blocks, targets = [], []
        for v, x in enumerate(views):
            shape = model.mean + model.identity @ identity[v] + model.expression @ expression[v]
            s, rows, t = weak_perspective_pose(shape, x)
            jacobian = np.zeros((x.size, num_identity + ke * n))
            column = 0 if shared else v * ki
            jacobian[:, column:column + ki] = s * np.einsum(
                "rc,ick->irk", rows, model.identity).reshape(-1, ki)
            jacobian[:, num_identity + v * ke:num_identity + (v + 1) * ke] = s * np.einsum(
                "rc,ick->irk", rows, model.expression).reshape(-1, ke)
            blocks.append(jacobian)
            targets.append((x - (s * model.mean @ rows.T + t)).reshape(-1))
        jacobian, target = np.vstack(blocks), np.concatenate(targets)
        solution = np.linalg.solve(jacobian.T @ jacobian + weight * np.eye(jacobian.shape[1]),
                                   jacobian.T @ target)
        for v in range(n):
            column = 0 if shared else v * ki
            identity[v] = solution[column:column + ki]
            expression[v] = solution[num_identity + v * ke:num_identity + (v + 1) * ke]
    residual = target - jacobian @ solution
    return residual @ residual + weight * solution @ solution


def render_pairs(out, first, count):
    def views(seed):
        return sorted(glob.glob(os.path.join(out, "landmarks", f"seed_{seed}", "view_*.json")))

    def subject(seed):
        return json.load(open(os.path.join(out, "data", f"seed_{seed}", "subject.json")))["subject"]

    one, two = [], []
    for s in range(first, first + count):
        if len(views(s)) < 2:
            continue
        one.append((str(s), views(s)[0], views(s)[1]))
        for step, (i, j) in ((1, (0, 1)), (7, (1, 0))):
            t = first + (s - first + step) % count
            if len(views(t)) < 2 or (subject(s) == "lps" and subject(t) == "lps"):
                continue
            two.append((f"{s}+{t}", views(s)[i], views(t)[j]))
    return one, two


def real_pairs(folder):
    files = sorted(glob.glob(os.path.join(folder, "*.json")))
    one, two = [], []
    for i, a in enumerate(files):
        for b in files[i + 1:]:
            na, nb = (os.path.basename(f).split(".")[0] for f in (a, b))
            same = SAME_PERSON.get(na, na) == SAME_PERSON.get(nb, nb)
            (one if same else two).append((f"{na}+{nb}", a, b))
    return one, two


def report(name, model, one, two, weight, threshold):
    def feature(pair):
        views = [read_landmarks(pair[1]), read_landmarks(pair[2])]
        return fit_cost(model, views, True, weight) - fit_cost(model, views, False, weight)

    f1 = np.array([feature(p) for p in one])
    f2 = np.array([feature(p) for p in two])
    limit = f1.max() if threshold is None else threshold
    line = (f"{name}: one person {len(f1)}, feature {f1.min():.4f} / {np.median(f1):.4f} / "
            f"{f1.max():.4f} (min / median / max); two people {len(f2)}, {f2.min():.4f} / "
            f"{np.median(f2):.4f} / {f2.max():.4f}; above {limit:.4f}: two people "
            f"{(f2 > limit).sum()} / {len(f2)}")
    if threshold is not None:
        line += f", one person {(f1 > limit).sum()} / {len(f1)}"
    print(line)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--focal_out", required=True)
    parser.add_argument("--real_landmarks")
    parser.add_argument("--first", type=int, default=1000)
    parser.add_argument("--count", type=int, default=50)
    parser.add_argument("--identity_modes", type=int, default=60)
    parser.add_argument("--expression_modes", type=int, default=40)
    parser.add_argument("--weight", type=float, default=0.01)
    parser.add_argument("--threshold", type=float)
    args = parser.parse_args()
    model = LandmarkModel(os.path.join(ROOT, "models", "default_model.npz"), args.identity_modes,
                          args.expression_modes)
    one, two = render_pairs(args.focal_out, args.first, args.count)
    report(f"renders {args.first}-{args.first + args.count - 1}", model, one, two, args.weight,
           args.threshold)
    if args.real_landmarks:
        one, two = real_pairs(args.real_landmarks)
        report("real photos", model, one, two, args.weight, args.threshold)


if __name__ == "__main__":
    main()
