# accept_cpu_horse_gt_pair_swing.py: the ground truth's in-phase and anti-phase leg swing on a
# synthetic dataset's test split, to set beside `pony eval`'s swing_in_phase_std_deg and
# swing_anti_phase_std_deg (docs/accept_cpu_horse.md, "Session 11").
# Per sequence and leg (0 A.D. horse skeleton, upper arm or thigh to hoof: the shoulders and the
# femurs of a pair coincide), the leg's signed sagittal angle in the root bone's frame: its
# direction with the lateral component (the axis from the right legs' tops to the left legs')
# removed, measured about that axis from its mean direction. For each left/right pair (front, hind), the temporal standard deviations of
# (a + b) / 2 and (a - b) / 2 in degrees, averaged over the pairs and the sequences.
# Needs numpy (not part of the tests).
#   python accept_cpu_horse_gt_pair_swing.py DATASET
import glob, json, os, sys
import numpy as np
root = sys.argv[1]
legs = {'l_front': (13, 17), 'r_front': (19, 23), 'l_hind': (26, 30), 'r_hind': (32, 36)}
pairs = [('l_front', 'r_front'), ('l_hind', 'r_hind')]
inph, anti = [], []
for seq in sorted(glob.glob(os.path.join(root, 'test', '*'))):
    files = sorted(glob.glob(os.path.join(seq, '*_gt.json')))
    if len(files) < 2: continue
    P = []
    for f in files:
        W = [np.array(b['world']).reshape(4, 4) for b in json.load(open(f))['bones']]
        inv = np.linalg.inv(W[0])
        P.append([(inv @ w)[:3, 3] for w in W])
    P = np.array(P)  # [T, bones, 3]
    lat = P[:, [13, 26]].mean((0, 1)) - P[:, [19, 32]].mean((0, 1))
    lat /= np.linalg.norm(lat)
    theta = {}
    for name, (a, b) in legs.items():
        u = P[:, b] - P[:, a]
        u -= np.outer(u @ lat, lat)
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        m = u.mean(0); m /= np.linalg.norm(m)
        theta[name] = np.degrees(np.arctan2(np.cross(m, u) @ lat, u @ m))
    for a, b in pairs:
        inph.append(np.std((theta[a] + theta[b]) / 2)); anti.append(np.std((theta[a] - theta[b]) / 2))
print(json.dumps({'sequences': len(inph) // 2, 'swing_in_phase_std_deg': float(np.mean(inph)),
                  'swing_anti_phase_std_deg': float(np.mean(anti))}))
