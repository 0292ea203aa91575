"""Per ring of the evaluation crop: how much of the GT has stereo, the error with and without it,
and the GT the prediction does not reach. Reads a benchmark_random.sh output folder.
usage: /usr/bin/python3 scripts/bench_border.py BENCH_OUT [method=ours.deformed] [prediction=face/face.ply]"""
import sys, os, json, numpy as np
def read_ply(path):
    b = open(path, 'rb').read(); h = b.index(b'end_header\n') + 11
    lines = b[:h].decode().split('\n'); props = []; n = nf = 0; cur = None
    for l in lines:
        t = l.split()
        if not t: continue
        if t[0] == 'element':
            cur = t[1]
            if cur == 'vertex': n = int(t[2])
            if cur == 'face': nf = int(t[2])
        elif t[0] == 'property' and cur == 'vertex':
            props.append((t[2], {'float': '<f4', 'double': '<f8', 'uchar': 'u1', 'int': '<i4'}[t[1]]))
    dt = np.dtype(props); v = np.frombuffer(b[h:h + n * dt.itemsize], dtype=dt)
    xyz = np.stack([v['x'], v['y'], v['z']], 1).astype(np.float64)
    faces = None
    if nf:
        fb = np.frombuffer(b[h + n * dt.itemsize:h + n * dt.itemsize + nf * 13], dtype=np.dtype([('c', 'u1'), ('i', '<i4', 3)]))
        faces = fb['i'].astype(np.int64)
    return xyz, faces
def nearest(a, b, chunk=512):
    d = np.empty(len(a)); idx = np.empty(len(a), np.int64)
    bb = (b * b).sum(1)
    for s in range(0, len(a), chunk):
        q = a[s:s + chunk]; D = bb[None, :] - 2 * q @ b.T
        i = D.argmin(1); idx[s:s + chunk] = i
        d[s:s + chunk] = np.sqrt(np.maximum(0, D[np.arange(len(q)), i] + (q * q).sum(1)))
    return d, idx
out = sys.argv[1]; method = sys.argv[2] if len(sys.argv) > 2 else 'ours.deformed'
pred_name = sys.argv[3] if len(sys.argv) > 3 else 'face/face.ply'
RINGS = ["0.00-0.50", "0.50-0.70", "0.70-0.85", "0.85-1.00"]
rows = {}
for case in sorted(os.listdir(os.path.join(out, 'eval'))):
    ev = os.path.join(out, 'eval', case, method)
    if not os.path.exists(os.path.join(ev, 'metrics.json')) or os.path.exists(os.path.join(ev, 'FAILED')): continue
    m = json.load(open(os.path.join(ev, 'metrics.json')))['similarity']
    R = np.array(m['rotation']); t = np.array(m['translation_mm']); s = m['scale']
    ws = os.path.join(out, 'runs', case, 'ours')
    gt, _ = read_ply(os.path.join(out, 'data', case, 'gt_mesh.ply'))
    E = np.genfromtxt(os.path.join(ev, 'errors.csv'), delimiter=',', skip_header=1, dtype=None, encoding=None)
    vid = np.array([e[0] for e in E]); err = np.array([e[1] for e in E]); ring = np.array([e[3] for e in E])
    region = np.array([e[4] for e in E])
    P = gt[vid]
    fused, _ = read_ply(os.path.join(ws, 'dense', 'fused.ply'))
    fused = s * fused @ R.T + t
    pred, faces = read_ply(os.path.join(ws, pred_name)); pred = s * pred @ R.T + t
    # boundary vertices of the prediction
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), 1)
    u, c = np.unique(e, axis=0, return_counts=True); bverts = np.zeros(len(pred), bool); bverts[u[c == 1].ravel()] = True
    ds, _ = nearest(P, fused); dp, ip = nearest(P, pred)
    stereo = ds < 2.0; uncovered = bverts[ip] & (dp > 1.0)
    rows[case] = {}
    for r in RINGS + ['all']:
        k = (ring == r) if r != 'all' else np.ones(len(ring), bool)
        rows[case][r] = dict(n=int(k.sum()), err=err[k].mean(), stereo=stereo[k].mean(), uncovered=uncovered[k].mean(),
                             err_stereo=err[k & stereo].mean() if (k & stereo).any() else np.nan,
                             err_nostereo=err[k & ~stereo].mean() if (k & ~stereo).any() else np.nan,
                             err_uncovered=err[k & uncovered].mean() if (k & uncovered).any() else np.nan,
                             share_uncov_err=(err[k & uncovered].sum() / err[k].sum()))
groups = {'synth dev/test': [c for c in rows if not c.startswith('devcase')], 'dev_cases': [c for c in rows if c.startswith('devcase')]}
for g, cs in groups.items():
    if not cs: continue
    print(f"## {g} ({len(cs)} cases), method {method}")
    print("| ring | error | stereo within 2 mm | error where stereo | error where no stereo | prediction does not reach | error there | share of ring error there |")
    print("|---|---|---|---|---|---|---|---|")
    for r in RINGS + ['all']:
        f = lambda key: np.nanmean([rows[c][r][key] for c in cs])
        print(f"| {r} | {f('err'):.3f} | {100*f('stereo'):.0f}% | {f('err_stereo'):.3f} | {f('err_nostereo'):.3f} | {100*f('uncovered'):.1f}% | {f('err_uncovered'):.3f} | {100*f('share_uncov_err'):.0f}% |")
