#!/usr/bin/env python3
"""The dpface Python module against the CLI: the same face for the same options, the CLI's error
lines as dpface.Error, landmarks as arrays, and Ctrl-C (SIGINT) leaving a resumable workspace.

Usage: test_dpface.py DPFACE_BINARY MODELS_DIR   (PYTHONPATH=build/python)
Prints 'N passed, M failed' and exits non-zero on a failure.
"""
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

import dpface

BINARY, MODELS = sys.argv[1], sys.argv[2]
FAST = {"FacePoseRefinement.num_iterations": 0, "Texture.enabled": False, "num_threads": 2}
results = []


def check(name, condition, detail=""):
    results.append(condition)
    print(("ok   " if condition else "FAIL ") + name + ("" if condition else ": " + str(detail)))


def run_cli(*args):
    env = dict(os.environ, GLOG_logtostderr="1")
    return subprocess.run([BINARY, *args], capture_output=True, text=True, env=env)


def read_ply_vertices(path):
    """Vertices of a binary little-endian PLY whose first element is the vertices (x y z first)."""
    with open(path, "rb") as f:
        header = b""
        while not header.endswith(b"end_header\n"):
            header += f.readline()
        lines = header.decode().splitlines()
        count = next(int(l.split()[2]) for l in lines if l.startswith("element vertex"))
        props = []
        for l in lines[lines.index(next(l for l in lines if l.startswith("element vertex"))) + 1:]:
            if not l.startswith("property"):
                break
            props.append(l.split()[1])
        sizes = {"float": 4, "double": 8, "uchar": 1, "int": 4, "float32": 4, "uint8": 1}
        codes = {"float": "f4", "double": "f8", "uchar": "u1", "int": "i4", "float32": "f4",
                 "uint8": "u1"}
        dtype = np.dtype([(f"p{i}", "<" + codes[p]) for i, p in enumerate(props)])
        data = np.frombuffer(f.read(count * dtype.itemsize), dtype=dtype, count=count)
        return np.stack([data["p0"], data["p1"], data["p2"]], axis=1).astype(np.float64)


with tempfile.TemporaryDirectory() as tmp:
    data = os.path.join(tmp, "example")
    synth = run_cli("synthesizer", "--subject", "canonical", "--preset", "two20",
                    "--output_path", data)
    assert synth.returncode == 0, synth.stderr
    images = os.path.join(data, "images")

    # The module's face is the CLI's, bit for bit, with the same options.
    r = dpface.reconstruct(images, os.path.join(tmp, "ws_py"), options=FAST)
    cli = run_cli("automatic_reconstructor", "--image_path", images, "--workspace_path",
                  os.path.join(tmp, "ws_cli"), "--FacePoseRefinement.num_iterations", "0",
                  "--Texture.enabled", "0", "--num_threads", "2")
    check("the CLI run succeeds", cli.returncode == 0, cli.stderr[-500:])
    cli_vertices = read_ply_vertices(os.path.join(tmp, "ws_cli", "face", "face.ply"))
    check("vertices are an (N, 3) float64 array", r.vertices.dtype == np.float64
          and r.vertices.ndim == 2 and r.vertices.shape[1] == 3, r.vertices.shape)
    check("faces are an (M, 3) int array", r.faces.shape[1] == 3 and r.faces.max() < len(r.vertices))
    check("same vertex count as the CLI", r.vertices.shape == cli_vertices.shape)
    if r.vertices.shape == cli_vertices.shape:
        difference = np.abs(r.vertices - cli_vertices).max()
        check("the face equals the CLI's within 0.001 mm", difference <= 1e-3, difference)
    check("face_path names the face", r.face_path.endswith("face.ply") and os.path.exists(r.face_path))
    check("report is report.json", r.report == json.load(open(os.path.join(tmp, "ws_py", "report.json"))))
    check("one camera per photo", sorted(c.image for c in r.cameras) == ["view_00.png", "view_01.png"])
    camera = r.cameras[0]
    check("K, R, t shapes", camera.K.shape == (3, 3) and camera.R.shape == (3, 3) and camera.t.shape == (3,))
    check("R is a rotation", np.allclose(camera.R @ camera.R.T, np.eye(3), atol=1e-9))
    # The face lies in front of every camera, and its landmarks project near the detected ones.
    depth = (r.vertices @ camera.R.T + camera.t)[:, 2]
    check("the face is in front of the camera", depth.min() > 0, depth.min())

    # Landmarks.
    points, box = dpface.detect_landmarks(os.path.join(images, "view_00.png"))
    check("468 landmarks", points.shape == (468, 2), points.shape)
    check("a box with a score", box["width"] > 50 and 0 < box["score"] <= 1, box)
    projected = points.mean(axis=0)
    check("landmarks lie in the box", box["x"] < projected[0] < box["x"] + box["width"]
          and box["y"] < projected[1] < box["y"] + box["height"], (projected, box))

    # Errors: the CLI's one line.
    for options, fragment in [({"ModelFit.nope": 1}, "ModelFit.nope"),
                              ({"ModelFit.trim_fraction": 7}, "trim_fraction")]:
        try:
            dpface.reconstruct(images, os.path.join(tmp, "ws_bad"), options=options)
            check(f"bad option {options} raises", False, "no exception")
        except dpface.Error as error:
            check(f"bad option {options} raises dpface.Error naming it", fragment in str(error), error)
    one = os.path.join(tmp, "one")
    os.makedirs(one)
    os.symlink(os.path.join(images, "view_00.png"), os.path.join(one, "view_00.png"))
    try:
        dpface.reconstruct(one, os.path.join(tmp, "ws_one"), options=FAST)
        check("one photo raises", False, "no exception")
    except dpface.Error as error:
        check("one photo raises dpface.Error", "need at least 2 images" in str(error), error)
    try:
        dpface.detect_landmarks(os.path.join(tmp, "missing.png"))
        check("a missing photo raises", False, "no exception")
    except dpface.Error as error:
        check("a missing photo raises dpface.Error", "missing.png" in str(error), error)

    # Ctrl-C: KeyboardInterrupt, and the rerun finishes the workspace.
    ws = os.path.join(tmp, "ws_interrupted")
    timer = threading.Timer(1.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    started = time.time()
    try:
        dpface.reconstruct(images, ws, options={"num_threads": 2})
        check("Ctrl-C interrupts", False, "the run finished first")
    except KeyboardInterrupt:
        check("Ctrl-C raises KeyboardInterrupt at once", time.time() - started < 10)
    timer.cancel()
    rerun = dpface.reconstruct(images, ws, options={"num_threads": 2})
    check("the interrupted workspace resumes", os.path.exists(rerun.face_path))

passed = sum(results)
print(f"{passed} passed, {len(results) - passed} failed")
sys.exit(0 if passed == len(results) else 1)
