#!/usr/bin/env python3
"""Convert a licensed FLAME model (.pkl) to the .npz that dpface reads (flame/flame_model.h).

Run this on YOUR machine with YOUR copy of FLAME (https://flame.is.tue.mpg.de, registration and
licence required; dpface never ships or downloads it). Needs Python 3 with numpy, plus chumpy and
scipy to unpickle the file (pip install numpy scipy chumpy); only numpy is used to write.

    python3 flame_pkl_to_npz.py generic_model.pkl flame.npz [--embedding mediapipe468.npz]
    dpface model_fitter --Models.morphable_model flame.npz ...

--embedding: an optional .npz with lmk_face_idx (468,) and lmk_b_coords (468, 3), a 468-point
MediaPipe embedding on FLAME's triangles (FLAME's own mediapipe_landmark_embedding.npz has only
105 points and is not used). --masks: FLAME_masks.pkl, whose regions become region_<name>
(the fitter uses region_face).

Keys written (../shared/data/FLAME_FORMAT.md section 6): v_template, f, shapedirs, n_shape,
posedirs, J_regressor (dense), weights, kintree_table, and the optional embedding and regions.
"""
import argparse
import pickle
import sys

import numpy as np


def dense(value):
    """chumpy / scipy.sparse / numpy -> a C-order numpy array."""
    if hasattr(value, "toarray"):
        value = value.toarray()
    elif hasattr(value, "r"):  # chumpy
        value = value.r
    return np.ascontiguousarray(np.asarray(value))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("pkl")
    parser.add_argument("npz")
    parser.add_argument("--embedding", help="468-point MediaPipe embedding .npz (optional)")
    parser.add_argument("--masks", help="FLAME_masks.pkl (optional)")
    args = parser.parse_args()
    with open(args.pkl, "rb") as stream:
        model = pickle.load(stream, encoding="latin1")
    out = {
        "v_template": dense(model["v_template"]).astype(np.float64),
        "f": dense(model["f"]).astype(np.int32),
        "shapedirs": dense(model["shapedirs"]).astype(np.float64),
        "n_shape": np.array(300, dtype=np.int32),
        "posedirs": dense(model["posedirs"]).astype(np.float64),
        "J_regressor": dense(model["J_regressor"]).astype(np.float64),
        "weights": dense(model["weights"]).astype(np.float64),
        "kintree_table": dense(model["kintree_table"]).astype(np.int64),
    }
    if out["v_template"].shape != (5023, 3) or out["f"].max() != 5022:
        sys.exit("error: not a FLAME model (expected 5023 vertices)")
    if args.embedding:
        embedding = np.load(args.embedding)
        if embedding["lmk_face_idx"].shape != (468,):
            sys.exit("error: the embedding must have 468 landmarks")
        out["mediapipe468_lmk_face_idx"] = embedding["lmk_face_idx"].astype(np.int32)
        out["mediapipe468_lmk_b_coords"] = embedding["lmk_b_coords"].astype(np.float64)
    if args.masks:
        with open(args.masks, "rb") as stream:
            masks = pickle.load(stream, encoding="latin1")
        for name, vertices in masks.items():
            out["region_" + name] = np.asarray(vertices, dtype=np.int32)
    np.savez(args.npz, **out)
    print("wrote", args.npz, {key: value.shape for key, value in out.items()})


if __name__ == "__main__":
    main()
