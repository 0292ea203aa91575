#!/usr/bin/python3
"""Converts a case of ../shared/data/dev_cases (README.md there) to the layout of a
`dpface synthesizer` dataset (eval/synthesizer.h), so that `dpface evaluator --ground_truth DIR`
and scripts/benchmark_report.py score it like a synthesized one.

Usage: scripts/dev_case_to_dataset.py CASE_DIR OUT_DIR

Writes OUT_DIR/images/ (the PNGs, copied), cameras.json ({name, width, height, K, R, t}: the
same conventions, K's principal point as given), gt_mesh.ply (the GT vertices of gt_region.npy
and the triangles among them: the evaluator then crops this region again with its own
landmark crop, see eval/evaluator.h), gt_landmarks3d.json (points_3d_mm), subject.json and
conditions.json (the case's draws in the synthesizer's terms: lighting "camera" for a light
moving with the camera, "world" for a world-fixed one (`_wl`), per the README's naming rule).
Only Debian's python3 + numpy.
"""
import json
import os
import shutil
import struct
import sys

import numpy as np


def read_obj(path):
    vertices, faces = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                vertices.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                corners = [int(c.split("/")[0]) - 1 for c in line.split()[1:]]
                for k in range(1, len(corners) - 1):
                    faces.append([corners[0], corners[k], corners[k + 1]])
    return np.asarray(vertices, np.float64), np.asarray(faces, np.int64)


def write_ply(path, vertices, faces):
    with open(path, "wb") as f:
        f.write((f"ply\nformat binary_little_endian 1.0\nelement vertex {len(vertices)}\n"
                 "property float x\nproperty float y\nproperty float z\n"
                 f"element face {len(faces)}\nproperty list uchar int vertex_indices\n"
                 "end_header\n").encode())
        f.write(np.asarray(vertices, "<f4").tobytes())
        for face in faces:
            f.write(struct.pack("<B3i", 3, *face))


def convert(case_dir, out_dir):
    case = json.load(open(os.path.join(case_dir, "case.json")))
    cameras = json.load(open(os.path.join(case_dir, "cameras.json")))
    os.makedirs(os.path.join(out_dir, "images"), exist_ok=True)
    images = []
    for view in cameras:
        shutil.copyfile(os.path.join(case_dir, "images", view["image"]),
                        os.path.join(out_dir, "images", view["image"]))
        images.append({"name": view["image"], "width": view["width"], "height": view["height"],
                       "K": view["K"], "R": view["R_cam_from_world"],
                       "t": view["t_cam_from_world"]})
    json.dump({"units": "mm", "source": case_dir, "images": images},
              open(os.path.join(out_dir, "cameras.json"), "w"), indent=1)

    vertices, faces = read_obj(os.path.join(case_dir, "gt_mesh.obj"))
    region = np.load(os.path.join(case_dir, "gt_region.npy")).astype(np.int64)
    new_index = -np.ones(len(vertices), np.int64)
    new_index[region] = np.arange(len(region))
    kept = faces[(new_index[faces] >= 0).all(axis=1)]
    write_ply(os.path.join(out_dir, "gt_mesh.ply"), vertices[region], new_index[kept])

    landmarks = json.load(open(os.path.join(case_dir, "gt_landmarks.json")))["points_3d_mm"]
    json.dump({"units": "mm", "landmarks": landmarks},
              open(os.path.join(out_dir, "gt_landmarks3d.json"), "w"))

    name = case["case"]
    world_light = name.endswith("_wl")
    width, height = case["image_size"]
    focal = case["focal_px"]
    subject = "lps" if case["subject"]["kind"] == "scan" else "ict"
    conditions = {
        "source": "dev_cases (another renderer)",
        "seed": case.get("seed"),
        "subject": {"subject": subject,
                    "expression_max": 1.0 if case["subject"].get("w_ex") else 0.0},
        "lighting": {"mode": "world" if world_light else "camera"},
        "camera": {"width": width, "height": height, "focal_px": focal,
                   "focal_factor": focal / max(width, height),
                   "distance_mm": case.get("base_distance_mm")},
        "image": {"format": "png", "exif": "none", "background": "plain"},
        "views": [{k: v[k] for k in ("yaw_deg", "pitch_deg", "roll_deg", "distance_mm")}
                  for v in case["views"]],
    }
    json.dump(conditions, open(os.path.join(out_dir, "conditions.json"), "w"), indent=1)
    json.dump({"subject": subject, "source": case_dir, "num_views": len(images),
               "credit": case["subject"].get("credit", ""), "conditions": "conditions.json"},
              open(os.path.join(out_dir, "subject.json"), "w"), indent=1)
    print(f"{name}: {len(images)} views, {len(region)} GT region vertices, {len(kept)} triangles")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    convert(sys.argv[1], sys.argv[2])
