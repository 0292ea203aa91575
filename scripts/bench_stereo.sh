#!/usr/bin/env bash
# Dense stereo benchmark: synthetic faces with their GT cameras written as the sparse
# model, the real `colmap image_undistorter` (via `dpface image_undistorter`), `dpface
# patch_match_stereo` with each backend, the real `colmap stereo_fusion`, and the errors against
# the rendered ground truth.
#
# Usage: scripts/bench_stereo.sh [BUILD_DIR] [OUT_DIR] [CASES...]
#   BUILD_DIR  folder holding the built `dpface` (default: build)
#   OUT_DIR    scratch folder (default: /tmp/dpface_bench_stereo)
#   CASES      subject:preset[:seed] items (default: ict:two20:1 ict:two20:2 lps:two20:0
#              canonical:two20:0 ict:three:1 ict:fifty:1); BACKENDS="cpu sgbm" picks backends
#              (sgbm runs on two-view cases only); THREADS=2 the threads; MAX_REFS=5: with more
#              than 3 views only this many evenly spaced reference views are computed (each with
#              its "__auto__, 4" sources from all views, photometric pass only), to keep the run
#              short on 2 cores; MAX_REFS=0 computes all of them with both passes;
#              STEREO_FLAGS="--PatchMatchStereo.window_radius 7 ..." passes options to every run.
#
# Depth metrics, per reference view, over the face pixels (face mask of the dense workspace AND
# rendered GT depth > 0): completeness = share of them with a depth after filtering; median and
# p90 of |depth - GT depth| in mm. The dense workspace's pixel (col, row) looks through the pixel
# centre (principal point shifted by -0.5 px), which is where the renderer's GT depth is sampled,
# so the comparison is per pixel; a depth difference along the ray bounds the distance to the
# surface from above. Fusion metrics: number of fused points, and the share whose depth in view 0
# is within 1 mm of the GT depth there (again along the ray, an upper bound on the distance).
set -euo pipefail
BUILD_DIR=${1:-build}
OUT_DIR=${2:-/tmp/dpface_bench_stereo}
shift $(( $# > 2 ? 2 : $# )) || true
CASES=${*:-"ict:two20:1 ict:two20:2 lps:two20:0 canonical:two20:0 ict:three:1 ict:fifty:1"}
BACKENDS=${BACKENDS:-"cpu sgbm"}
THREADS=${THREADS:-2}
PYTHON=${PYTHON:-/usr/bin/python3}  # Debian python3 with python3-numpy
MAX_REFS=${MAX_REFS:-5}
DPFACE="$BUILD_DIR/dpface"
[ -x "$DPFACE" ] || { echo "error: $DPFACE not found (build first)" >&2; exit 1; }
mkdir -p "$OUT_DIR"
HELPER="$OUT_DIR/bench_stereo_helper.py"
cat > "$HELPER" <<'PY'
import json, sys, os, struct
import numpy as np

def read_map(path):
    data = open(path, 'rb').read()
    fields, pos = [], 0
    for _ in range(3):
        amp = data.index(b'&', pos)
        fields.append(int(data[pos:amp]))
        pos = amp + 1
    w, h, c = fields
    values = np.frombuffer(data, dtype='<f4', count=w * h * c, offset=pos)
    return values.reshape(c, h, w)

def quat_from_R(R):
    # Hamilton quaternion (w, x, y, z) of a rotation matrix.
    t = np.trace(R)
    if t > 0:
        s = np.sqrt(t + 1.0) * 2
        return np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    i = int(np.argmax(np.diag(R)))
    if i == 0:
        s = np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        return np.array([(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s])
    if i == 1:
        s = np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        return np.array([(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s])
    s = np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
    return np.array([(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s])

def sparse(dataset, out):
    """GT cameras + GT 3D landmarks -> COLMAP text model (SfM pixel convention)."""
    cams = json.load(open(os.path.join(dataset, 'cameras.json')))['images']
    lms = np.array(json.load(open(os.path.join(dataset, 'gt_landmarks3d.json')))['landmarks'])
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, 'cameras.txt'), 'w') as f:
        for i, c in enumerate(cams):
            K = np.array(c['K'])
            f.write(f"{i+1} PINHOLE {c['width']} {c['height']} {K[0,0]!r} {K[1,1]!r} {K[0,2]!r} {K[1,2]!r}\n")
    tracks = [[] for _ in lms]
    with open(os.path.join(out, 'images.txt'), 'w') as f:
        for i, c in enumerate(cams):
            K, R, t = np.array(c['K']), np.array(c['R']), np.array(c['t'])
            q = quat_from_R(R)
            f.write(f"{i+1} {q[0]!r} {q[1]!r} {q[2]!r} {q[3]!r} {t[0]!r} {t[1]!r} {t[2]!r} {i+1} {c['name']}\n")
            x = (K @ (R @ lms.T + t[:, None])).T
            uv = x[:, :2] / x[:, 2:3]
            f.write(' '.join(f"{u!r} {v!r} {k+1}" for k, (u, v) in enumerate(uv)) + "\n")
            for k in range(len(lms)):
                tracks[k].append((i + 1, k))
    with open(os.path.join(out, 'points3D.txt'), 'w') as f:
        for k, p in enumerate(lms):
            tr = ' '.join(f"{a} {b}" for a, b in tracks[k])
            f.write(f"{k+1} {p[0]!r} {p[1]!r} {p[2]!r} 128 128 128 0.5 {tr}\n")

def depth_metrics(dataset, dense, input_type):
    import glob
    rows = []
    for gt_path in sorted(glob.glob(os.path.join(dataset, 'depth', '*.bin'))):
        name = os.path.basename(gt_path)[:-4]
        ours = os.path.join(dense, 'stereo', 'depth_maps', f'{name}.{input_type}.bin')
        if not os.path.exists(ours):
            continue
        gt = read_map(gt_path)[0]
        d = read_map(ours)[0]
        if d.shape != gt.shape:
            rows.append({'view': name, 'error': f'shape {d.shape} vs {gt.shape}'})
            continue
        face = gt > 0
        mask_path = os.path.join(dense, 'masks', name + '.png')
        if os.path.exists(mask_path):
            face &= read_png_mask(mask_path, gt.shape)
        valid = face & (d > 0)
        err = np.abs(d[valid] - gt[valid])
        rows.append({'view': name, 'face_pixels': int(face.sum()),
                     'completeness': float(valid.sum() / max(1, face.sum())),
                     'median_mm': float(np.median(err)) if err.size else None,
                     'p90_mm': float(np.percentile(err, 90)) if err.size else None})
    return rows

def read_png_mask(path, shape):
    # The masks are 8-bit grey PNGs; decode with the dense map trick: ask dpface? Use a tiny
    # PNG decoder (zlib, filter types 0-4) to stay within python3 + numpy.
    import zlib
    data = open(path, 'rb').read()
    pos, chunks, w, h, color, depth = 8, b'', 0, 0, 0, 8
    while pos < len(data):
        n = struct.unpack('>I', data[pos:pos + 4])[0]
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + n]
        if kind == b'IHDR':
            w, h, depth, color = struct.unpack('>IIBB', body[:10])
        elif kind == b'IDAT':
            chunks += body
        pos += 12 + n
    channels = {0: 1, 2: 3, 4: 2, 6: 4}[color]
    raw = zlib.decompress(chunks)
    stride = w * channels
    out = np.zeros((h, stride), dtype=np.int32)
    prev = np.zeros(stride, dtype=np.int32)
    p = 0
    for r in range(h):
        f = raw[p]; line = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=p + 1).astype(np.int32); p += 1 + stride
        cur = line.copy()
        if f == 1:
            for i in range(channels, stride): cur[i] = (cur[i] + cur[i - channels]) & 255
        elif f == 2:
            cur = (line + prev) & 255
        elif f == 3:
            for i in range(stride):
                left = cur[i - channels] if i >= channels else 0
                cur[i] = (line[i] + ((left + prev[i]) >> 1)) & 255
        elif f == 4:
            for i in range(stride):
                a = cur[i - channels] if i >= channels else 0
                b = prev[i]; c = prev[i - channels] if i >= channels else 0
                pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                pred = a if (pa <= pb and pa <= pc) else (b if pb <= pc else c)
                cur[i] = (line[i] + pred) & 255
        out[r] = cur; prev = cur
    return out[:, ::channels][:shape[0], :shape[1]] > 0

def fused_metrics(dataset, ply):
    data = open(ply, 'rb').read()
    header_end = data.index(b'end_header\n') + len(b'end_header\n')
    header = data[:header_end].decode().splitlines()
    count = next(int(l.split()[2]) for l in header if l.startswith('element vertex'))
    props = [l.split() for l in header if l.startswith('property')]
    types = {'float': 'f4', 'double': 'f8', 'uchar': 'u1', 'int': 'i4', 'uint': 'u4'}
    dtype = np.dtype([(p[2], '<' + types[p[1]]) for p in props])
    v = np.frombuffer(data, dtype=dtype, count=count, offset=header_end)
    X = np.stack([v['x'], v['y'], v['z']], 1).astype(np.float64)
    cams = json.load(open(os.path.join(dataset, 'cameras.json')))['images']
    c = cams[0]
    K, R, t = np.array(c['K']), np.array(c['R']), np.array(c['t'])
    gt = read_map(os.path.join(dataset, 'depth', c['name'] + '.bin'))[0]
    Xc = (R @ X.T + t[:, None]).T
    uv = (K @ Xc.T).T
    u = uv[:, 0] / uv[:, 2] - 0.5; w_ = uv[:, 1] / uv[:, 2] - 0.5   # pixel index of the centre
    ui, vi = np.round(u).astype(int), np.round(w_).astype(int)
    ok = (ui >= 0) & (vi >= 0) & (ui < gt.shape[1]) & (vi < gt.shape[0])
    g = np.zeros(count); g[ok] = gt[vi[ok], ui[ok]]
    seen = ok & (g > 0)
    err = np.abs(Xc[seen, 2] - g[seen])
    return {'points': int(count), 'seen_in_view0': int(seen.sum()),
            'within_1mm': float((err <= 1.0).mean()) if err.size else None,
            'median_mm': float(np.median(err)) if err.size else None}

if __name__ == '__main__':
    cmd = sys.argv[1]
    if cmd == 'sparse':
        sparse(sys.argv[2], sys.argv[3])
    elif cmd == 'depth':
        print(json.dumps(depth_metrics(sys.argv[2], sys.argv[3], sys.argv[4])))
    elif cmd == 'fused':
        print(json.dumps(fused_metrics(sys.argv[2], sys.argv[3])))
PY

for case in $CASES; do
  IFS=: read -r subject preset seed <<< "$case"
  seed=${seed:-0}
  name="${subject}_${preset}_${seed}"
  dataset="$OUT_DIR/$name/dataset"
  ws="$OUT_DIR/$name/ws"
  if [ ! -f "$dataset/cameras.json" ]; then
    "$DPFACE" synthesizer --output_path "$dataset" --subject "$subject" --preset "$preset" \
      --seed "$seed" > "$OUT_DIR/$name.synth.log" 2>&1
  fi
  rm -rf "$ws"
  "$PYTHON" "$HELPER" sparse "$dataset" "$ws/sparse/0"
  "$DPFACE" image_undistorter --image_path "$dataset/images" --input_path "$ws/sparse/0" \
    --output_path "$ws/dense" > "$OUT_DIR/$name.undistort.log" 2>&1
  nviews=$(ls "$dataset/images" | wc -l)
  extra="${STEREO_FLAGS:-}"
  if [ "$nviews" -gt 3 ] && [ "$MAX_REFS" -gt 0 ]; then
    # The geometric pass needs every source's photometric map: photometric only for a subset.
    extra="$extra --PatchMatchStereo.geom_consistency 0"
    ls "$dataset/images" | sort | awk -v n="$nviews" -v k="$MAX_REFS" \
      'BEGIN { step = (n - 1) / (k - 1) } { name[NR - 1] = $0 }
       END { for (i = 0; i < k; ++i) { print name[int(i * step + 0.5)]; print "__auto__, 4" } }' \
      > "$ws/dense/stereo/patch-match.cfg"
  fi
  for backend in $BACKENDS; do
    if [ "$backend" = sgbm ] && [ "$nviews" -ne 2 ]; then continue; fi
    log="$OUT_DIR/$name.$backend.log"
    /usr/bin/time -f "wall %e s, user %U s, sys %S s, peak %M KB" \
      "$DPFACE" patch_match_stereo --workspace_path "$ws/dense" --overwrite 1 \
      --PatchMatchStereo.backend "$backend" --PatchMatchStereo.num_threads "$THREADS" $extra \
      > "$log" 2>&1
    input_type=$("$PYTHON" -c "import json;print(json.load(open('$ws/dense/stereo/dpface_stereo_summary.json'))['input_type'])")
    timing=$(tail -1 "$log")
    depth=$("$PYTHON" "$HELPER" depth "$dataset" "$ws/dense" "$input_type")
    "$DPFACE" stereo_fusion --workspace_path "$ws/dense" --StereoFusion.input_type "$input_type" \
      > "$OUT_DIR/$name.$backend.fusion.log" 2>&1 || true
    fused='{}'
    [ -f "$ws/dense/fused.ply" ] && fused=$("$PYTHON" "$HELPER" fused "$dataset" "$ws/dense/fused.ply")
    sgbm_alone=$(grep -o "StereoSGBM [0-9.e-]* s" "$log" | head -3 | tr '\n' ' ' || true)
    echo "$name $backend views=$nviews | $timing | depth $depth | fused $fused | $sgbm_alone"
    rm -f "$ws/dense/fused.ply" "$ws/dense/fused.ply.vis"
  done
done
