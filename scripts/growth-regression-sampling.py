#!/usr/bin/env python3
"""What recording the amplitudes at every cpp did to the regression rate (issue 26 item 3;
VALIDATION.md "Every cpp to 100 cpp, landed"): the cluster regression of
src/scan/growth_regression.rs redone in numpy (scripts/growth-regression-floor.py's functions) on a
folder whose lines hold the amplitudes at every cpp (NEW), restricted to the samples the adaptive
sampler had taken in an older folder of the same replicas (OLD), and the difference.

usage: scripts/growth-regression-sampling.py OLD NEW L [OLD NEW L ...]
       (scan or merge folders with replicas.jsonl; L their L/d)

Per size: the rule's rate (τ = 1 cpp, origins 5–99) ± the delete-one jackknife's 95% half-width
on OLD's lines, on NEW's lines at OLD's samples only (a pair needs both ends among them: this
reproduces OLD's rate where the trajectories agree to 100 cpp), on NEW's every cpp; the
difference every cpp − OLD's samples with its jackknife 95% half-width (the same delete-one
replicas); the left-out pairs alone; and NEW's pairs at even and at odd origins only (what halving
the origins costs, the scale of what a denser sampler could still give).
"""
import importlib.util, json, os, sys
import numpy as np

here = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location('floor', os.path.join(here, 'growth-regression-floor.py'))
f = importlib.util.module_from_spec(spec)
spec.loader.exec_module(f)


def load(path, L):
    """{replica: ((cpp, x), collisions)} of the lines at size L."""
    out = {}
    for line in open(f'{path}/replicas.jsonl'):
        d = json.loads(line)
        s = f.amplitudes(d, L)
        if s is not None:
            out[d['replica']] = (s, d['collisions'])
    return out


def est(P):
    P = [p for p in P if p]
    s, ci, _ = f.jack(P, f.rate)
    return f'{s:+.4f} ± {ci:.4f} ({sum(map(len, P))} pairs)'


def main(args):
    for i in range(0, len(args), 3):
        old_dir, new_dir, L = args[i], args[i + 1], float(args[i + 2])
        old, new = load(old_dir, L), load(new_dir, L)
        keys = sorted(k for k in new if k in old)
        p_old = [f.pairs(old[k][0], 1, 5, 100) for k in keys]
        p_new = [f.pairs(new[k][0], 1, 5, 100) for k in keys]
        kept = [set(old[k][0][0].tolist()) for k in keys]
        p_mask = [{t: v for t, v in p.items() if t in s and t + 1 in s} for p, s in zip(p_new, kept)]
        p_left = [{t: v for t, v in p.items() if t not in m} for p, m in zip(p_new, p_mask)]
        same = sum(old[k][1] == new[k][1] for k in keys)
        print(f'{old_dir} → {new_dir}, L {L:g}: {len(keys)} replicas, {same} with the same collisions at the end')
        print(f'  old lines {est(p_old)}; new lines at the old samples {est(p_mask)}; every cpp {est(p_new)}')
        idx = [j for j in range(len(keys)) if p_new[j] and p_mask[j]]
        diff = lambda ii: f.rate([p_new[j] for j in ii]) - f.rate([p_mask[j] for j in ii])
        th = np.array([diff(idx[:j] + idx[j + 1:]) for j in range(len(idx))])
        m = len(idx)
        half = f.T95 * np.sqrt((m - 1) / m * np.sum((th - th.mean()) ** 2))
        print(f'  every cpp − old samples {diff(idx):+.4f} ± {half:.4f}; the left-out pairs alone {est(p_left)}')
        parity = [est([{t: v for t, v in p.items() if t % 2 == r} for p in p_new]) for r in (0, 1)]
        print(f'  every cpp, even origins {parity[0]}; odd origins {parity[1]}')
        sys.stdout.flush()


if __name__ == '__main__':
    if len(sys.argv) < 4 or sys.argv[1] in ('-h', '--help') or (len(sys.argv) - 1) % 3:
        print(__doc__.strip())
        sys.exit(0)
    main(sys.argv[1:])
