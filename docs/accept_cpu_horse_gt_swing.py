# accept_cpu_horse_gt_swing.py: the ground truth's leg swing on a synthetic dataset's test split,
# to set beside `pony eval --motion`'s recon_angles (docs/accept_cpu_horse.md, "Session 8").
# Per sequence, over its first T frames (the evaluation's window): for each leg segment of the
# 0 A.D. horse skeleton (upper: shoulder/thigh to elbow/shin; lower: to the hoof; whole), the RMS
# angle in degrees between the segment's direction in the root bone's frame and its mean
# direction, averaged over the four legs. Needs numpy (not part of the tests).
#   python accept_cpu_horse_gt_swing.py DATASET [T]
import json, glob, sys, os
import numpy as np
root = sys.argv[1]; T = int(sys.argv[2]) if len(sys.argv) > 2 else 10
segs = {'upper': [(13, 15), (19, 21), (26, 28), (32, 34)], 'whole': [(12, 17), (18, 23), (25, 30), (31, 36)],
        'lower': [(15, 17), (21, 23), (28, 30), (34, 36)]}
allv = {k: [] for k in segs}
for seq in sorted(glob.glob(os.path.join(root, 'test', '*'))):
    files = sorted(glob.glob(os.path.join(seq, '*_gt.json')))[:T]
    if len(files) < T: continue
    P = []
    for f in files:
        d = json.load(open(f))
        W = [np.array(b['world']).reshape(4, 4) for b in d['bones']]
        inv = np.linalg.inv(W[0])
        P.append([ (inv @ w)[:3, 3] for w in W ])
    P = np.array(P)  # [T, bones, 3]
    row = []
    for k, pairs in segs.items():
        vals = []
        for a, b in pairs:
            u = P[:, b] - P[:, a]; u /= np.linalg.norm(u, axis=1, keepdims=True)
            m = u.mean(0); m /= np.linalg.norm(m)
            ang = np.degrees(np.arccos(np.clip(u @ m, -1, 1)))
            vals.append(np.sqrt((ang ** 2).mean()))
        allv[k].append(np.mean(vals)); row.append(f'{k} {np.mean(vals):5.1f}')
    print(os.path.basename(seq)[:40].ljust(40), ' '.join(row))
print('mean over sequences:', {k: round(float(np.mean(v)), 2) for k, v in allv.items()})
