#!/usr/bin/env python3
"""What limits the regression rate's CI (issue 26 item 3; VALIDATION.md "What limits the cluster
rate's CI"): the cluster regression of src/scan/growth_regression.rs redone in numpy on a scan
folder's lines (it reproduces report.json's `regression_rates` to the printed digits), beside the
variants the section measures.

usage: scripts/growth-regression-floor.py [--windows] DIR:L [DIR:L ...]
       (DIR a scan or merge folder with replicas.jsonl; L its L/d; every line with
       `growth_amplitudes` at that size)

Per size: the rule's rate (τ = 1 cpp, origins 5–99, each origin's pairs over their mean |x|²,
largest real eigenvalue of G = C₁C₀⁻¹) ± the delete-one jackknife's 95% half-width (Student's t);
the τ = 1 pairs; the same 95% half-width from the first-order (delta-method) variance of the
eigenvalue with independent pairs ("pair floor") and with each replica's pairs summed before
squaring ("replica"); the largest replicas' shares of the jackknife variance; the variants: weights
1/σ²(t) from the per-origin residual power of a first fit (GLS), the left eigenvector taken from the
other folds (5-fold cross-fit) and held at the full fit's (a bound, not an estimator); the scalar
regression of ρ alone (the same origin weights); the lag
rates s(τ), τ = 1..5, their jackknife half-widths, s(2) − s(1) ± 95% and the χ² of a common rate
across τ (GLS with the jackknife covariance). --windows adds the rate over sub-windows of origins.
"""
import json, sys
import numpy as np

T95 = 2.0096  # Student's t, 49 degrees of freedom (50 replicas)


def amplitudes(d, L):
    """A replica line's samples (cpp as integers, x of shape (samples, 3 k, 3): ρ, ε, i·j∥), or
    None where the line has no amplitudes or is not at size L."""
    a = d.get('growth_amplitudes')
    if a is None or abs(d['l_over_d'] - L) > 0.01:
        return None
    c = np.round(np.array(a['cpp'])).astype(int)
    z = lambda k: (lambda v: v[..., 0] + 1j * v[..., 1])(np.array(a[k], float).reshape(len(c), -1, 2))
    return c, np.stack([z('rho'), z('energy'), 1j * z('j_long')], axis=-1)


def load(path, L):
    """Per replica: {origin cpp: (x(t), x(t+1) rows)} is built later; here x per sample."""
    return [s for s in (amplitudes(json.loads(line), L) for line in open(path)) if s is not None]


def pairs(rep, tau, t0, t1):
    """{origin: (A, B)}: the real 6×3 regressors x(t) and responses x(t+τ) (re, im of 3 k)."""
    c, x = rep
    at = {int(v): i for i, v in enumerate(c)}
    out = {}
    for i, t in enumerate(c):
        j = at.get(int(t) + tau)
        if t < t0 or t + tau > t1 or j is None:
            continue
        out[int(t)] = (np.concatenate([x[i].real, x[i].imag]), np.concatenate([x[j].real, x[j].imag]))
    return out


def stack(P):
    ts = sorted({t for p in P for t in p})
    X = {t: np.concatenate([p[t][0] for p in P if t in p]) for t in ts}
    Y = {t: np.concatenate([p[t][1] for p in P if t in p]) for t in ts}
    return ts, X, Y


def G_of(P, w=None):
    ts, X, Y = stack(P)
    w = w or {t: len(X[t]) / np.sum(X[t] ** 2) for t in ts}
    A1 = sum(w[t] * Y[t].T @ X[t] for t in ts)
    A0 = sum(w[t] * X[t].T @ X[t] for t in ts)
    return A1 @ np.linalg.inv(A0), A0, w


def largest_real(G):
    ev, V = np.linalg.eig(G)
    k = np.argmax(np.where(np.abs(ev.imag) < 1e-12, ev.real, -np.inf))
    evl, U = np.linalg.eig(G.T)
    kk = np.argmin(np.abs(evl - ev[k]))
    return ev[k].real, np.real(V[:, k]), np.real(U[:, kk])


def rate(P, tau=1):
    lam = largest_real(G_of(P)[0])[0]
    return np.log(lam) / tau if lam > 0 else np.nan


def gls_rate(P):
    G, _, _ = G_of(P)
    ts, X, Y = stack(P)
    s2 = {t: np.mean(np.sum((Y[t] - X[t] @ G.T) ** 2, axis=1)) for t in ts}
    lam = largest_real(G_of(P, {t: 1 / s2[t] for t in ts})[0])[0]
    return np.log(lam)


def projected(P, u, w):
    num = den = 0.0
    for p in P:
        for t, (A, B) in p.items():
            num += w[t] * (B @ u) @ (A @ u)
            den += w[t] * (A @ u) @ (A @ u)
    return np.log(num / den)


def rho_rate(P):
    """The scalar regression of ρ alone (not the mode's rate: ρ is driven by j∥)."""
    _, X, Y = stack(P)
    w = {t: len(X[t]) / np.sum(X[t] ** 2) for t in X}
    return np.log(sum(w[t] * Y[t][:, 0] @ X[t][:, 0] for t in X) / sum(w[t] * X[t][:, 0] @ X[t][:, 0] for t in X))


def crossfit_rate(P, folds=5):
    _, _, w = G_of(P)
    num = den = 0.0
    for f in range(folds):
        u = largest_real(G_of([p for i, p in enumerate(P) if i % folds != f])[0])[2]
        for p in (p for i, p in enumerate(P) if i % folds == f):
            for t, (A, B) in p.items():
                num += w[t] * (B @ u) @ (A @ u)
                den += w[t] * (A @ u) @ (A @ u)
    return np.log(num / den)


def jack(P, f):
    n = len(P)
    th = np.array([f(P[:i] + P[i + 1:]) for i in range(n)])
    return f(P), T95 * np.sqrt((n - 1) / n * np.sum((th - th.mean()) ** 2)), th


def floors(P):
    """95% half-widths of the delta-method variance: pairs independent, and replica-clustered."""
    G, A0, w = G_of(P)
    lam, v, u = largest_real(G)
    Ai = np.linalg.inv(A0)
    indep = clustered = 0.0
    for p in P:
        s = 0.0
        for t, (A, B) in p.items():
            a, b = (B - A @ G.T) @ u, A @ (Ai @ v)
            indep += w[t] ** 2 * np.sum(a ** 2 * b ** 2)
            s += w[t] * np.sum(a * b)
        clustered += s ** 2
    k = abs(u @ v) * lam
    return 1.96 * np.sqrt(indep) / k, 1.96 * np.sqrt(clustered) / k


def main(args):
    windows = '--windows' in args
    for arg in (a for a in args if a != '--windows'):
        d, L = arg.rsplit(':', 1)
        reps = load(f'{d}/replicas.jsonl', float(L))
        P = [p for p in (pairs(r, 1, 5, 100) for r in reps) if p]
        s, ci, th = jack(P, rate)
        n = len(P)
        infl = (n - 1) ** 2 * (th - th.mean()) ** 2
        share = np.sort(infl / infl.sum())[::-1]
        fi, fc = floors(P)
        print(f'{d} L {L}: rule {s:+.4f} ± {ci:.4f}, {sum(map(len, P))} pairs, {n} replicas; '
              f'pair floor ± {fi:.4f}, replica ± {fc:.4f}; largest shares {share[0]:.2f} {share[1]:.2f}')
        g, gci, _ = jack(P, gls_rate)
        cf, cfci, _ = jack(P, crossfit_rate)
        u = largest_real(G_of(P)[0])[2]
        w = G_of(P)[2]
        ku, kuci, _ = jack(P, lambda Q: projected(Q, u, w))
        rho, rci, _ = jack(P, rho_rate)
        print(f'  GLS 1/σ²(t) {g:+.4f} ± {gci:.4f}; cross-fit u {cf:+.4f} ± {cfci:.4f}; '
              f'u held (bound) {ku:+.4f} ± {kuci:.4f}; ρ alone {rho:+.4f} ± {rci:.4f}')
        lags = [[p for p in (pairs(r, tau, 5, 100) for r in reps)] for tau in range(1, 6)]
        keep = [i for i in range(len(reps)) if all(lags[k][i] for k in range(5))]
        Ps = [[lags[k][i] for i in keep] for k in range(5)]
        m = len(keep)
        full = np.array([rate(Ps[k], k + 1) for k in range(5)])
        th = np.array([[rate(Ps[k][:i] + Ps[k][i + 1:], k + 1) for k in range(5)] for i in range(m)])
        C = (m - 1) * np.cov(th.T, bias=True)
        d21 = th[:, 1] - th[:, 0]
        Ci = np.linalg.inv(C)
        one = np.ones(5)
        mean = one @ Ci @ full / (one @ Ci @ one)
        chi2 = (full - mean) @ Ci @ (full - mean)
        print('  s(τ = 1..5) ' + ', '.join(f'{x:+.4f} ± {T95 * e:.4f}' for x, e in zip(full, np.sqrt(np.diag(C))))
              + f'; s(2) − s(1) {full[1] - full[0]:+.4f} ± {T95 * np.sqrt((m - 1) / m * np.sum((d21 - d21.mean()) ** 2)):.4f}'
              + f'; corr(τ 1, 2) {C[0, 1] / np.sqrt(C[0, 0] * C[1, 1]):.2f}; common-rate χ² {chi2:.0f} (4 dof)')
        if windows:
            for t0, t1 in [(5, 20), (20, 40), (40, 60), (60, 100), (100, 150), (150, 200), (200, 300),
                           (300, 400), (5, 200), (5, 400)]:
                Q = [p for p in (pairs(r, 1, t0, t1) for r in reps) if p]
                if len(Q) < 3:
                    continue
                s, ci, _ = jack(Q, rate)
                print(f'  origins [{t0}, {t1}]: {s:+.4f} ± {ci:.4f}, {sum(map(len, Q))} pairs, {len(Q)} replicas')
        sys.stdout.flush()


if __name__ == '__main__':
    if len(sys.argv) < 2 or sys.argv[1] in ('-h', '--help'):
        print(__doc__.strip())
        sys.exit(0)
    main(sys.argv[1:])
