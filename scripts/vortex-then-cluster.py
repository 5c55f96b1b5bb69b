#!/usr/bin/env python3
"""Do MD's clusters grow out of the HCS, or out of a gas already full of vortices? (issue 26 item
5, part 3; VALIDATION.md, "Why the cooling state's viscosity exceeds Enskog's").

Reads a `granhcs-gpu run --replicas R` folder: per replica its verdicts (replicas.jsonl: the
paper's detector's vortex and cluster onsets) and its timeseries.csv (R1, the density spectrum of
shell 1; ke_t1_eq, the |n|² = 1 shear energy in multiples of equipartition). Prints per replica
the two onsets, the shear energy at the cluster onset (and the summary its largest value in the
run), and the slope of ln R1 per cpp before the
vortex onset and from it to the cluster onset (least squares over the samples in each window),
then the summary: how many cluster onsets follow the vortex onset, and the mean slopes with
their standard errors over the replicas.

Why it tests the claim: with the measured transport the HCS's linear cluster threshold lies above
the box (docs/finite-k.md §7.1), so the HCS's density mode should not grow; if R1 stays flat while
the gas is vortex-free and grows only once the shear modes are far above equipartition, the
clusters are the vortices' (nonlinear), not the HCS's heat mode.

    python3 scripts/vortex-then-cluster.py RUN_DIR [--from CPP]
    python3 scripts/vortex-then-cluster.py --self-test

--from: the first cpp of the "before" window (default 10: after the melt's transient).
"""
import csv
import json
import math
import os
import sys


def slope(points):
    """Least-squares slope of y on x; None with fewer than 3 points."""
    if len(points) < 3:
        return None
    n = len(points)
    mx = sum(p[0] for p in points) / n
    my = sum(p[1] for p in points) / n
    sxx = sum((p[0] - mx) ** 2 for p in points)
    if sxx == 0:
        return None
    return sum((p[0] - mx) * (p[1] - my) for p in points) / sxx


def replica_row(verdict, rows, start):
    """The per-replica numbers from its verdict line and timeseries rows (dicts of floats)."""
    tv = verdict["vortex"]["onset_cpp"] if verdict["vortex"]["unstable"] else None
    # The cluster onset only where the detector's verdict is "unstable" (an onset is also
    # recorded where the condition held once but the verdict is stable, or was withheld).
    tc = verdict["cluster"]["onset_cpp"] if verdict["cluster"]["unstable"] is True else None
    ln_r = [(r["cpp"], math.log(r["R1"])) for r in rows if r["R1"] > 0]
    before = after = None
    if tv is not None:
        before = slope([p for p in ln_r if start <= p[0] <= tv])
        if tc is not None and tc > tv:
            after = slope([p for p in ln_r if tv <= p[0] <= tc])
    ke_at_tc = None
    if tc is not None:
        at = [r for r in rows if r["cpp"] >= tc]
        ke_at_tc = at[0]["ke_t1_eq"] if at else None
    return {
        "replica": verdict["replica"],
        "collapsed": verdict.get("collapsed"),
        "vortex_onset": tv,
        "cluster_onset": tc,
        "ke_t1_eq_at_cluster_onset": ke_at_tc,
        "slope_before": before,
        "slope_after": after,
        "ke_t1_eq_max": max(r["ke_t1_eq"] for r in rows),
    }


def mean_se(xs):
    xs = [x for x in xs if x is not None]
    if len(xs) < 2:
        return None, None, len(xs)
    m = sum(xs) / len(xs)
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1))
    return m, sd / math.sqrt(len(xs)), len(xs)


def read(run_dir):
    verdicts = [json.loads(l) for l in open(os.path.join(run_dir, "replicas.jsonl")) if l.strip()]
    out = []
    for v in verdicts:
        path = os.path.join(run_dir, f"replica-{v['replica']:03d}", "timeseries.csv")
        with open(path) as f:
            rows = [{k: float(x) for k, x in r.items()} for r in csv.DictReader(f)]
        out.append((v, rows))
    return out


def report(data, start):
    rows = [replica_row(v, ts, start) for v, ts in data]
    f = lambda x, nd=1: "–" if x is None else f"{x:.{nd}f}"
    print("| replica | collapsed | vortex onset | cluster onset | ke_t1/eq at cluster onset "
          "| d ln R1/dcpp before vortex onset | from it to cluster onset |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['replica']} | {r['collapsed']} | {f(r['vortex_onset'], 0)} | {f(r['cluster_onset'], 0)} "
              f"| {f(r['ke_t1_eq_at_cluster_onset'])} | {f(r['slope_before'], 4)} | {f(r['slope_after'], 4)} |")
    both = [r for r in rows if r["vortex_onset"] is not None and r["cluster_onset"] is not None]
    later = sum(1 for r in both if r["cluster_onset"] > r["vortex_onset"])
    print(f"\ncluster onsets after the vortex onset: {later} of {len(both)} replicas with both "
          f"({len(rows)} replicas; {sum(1 for r in rows if r['vortex_onset'] is not None)} with "
          f"vortices, {sum(1 for r in rows if r['cluster_onset'] is not None)} with clusters)")
    for key in ("slope_before", "slope_after", "ke_t1_eq_at_cluster_onset", "ke_t1_eq_max"):
        m, se, n = mean_se([r[key] for r in rows])
        print(f"{key}: mean {f(m, 4)} ± {f(se, 4)} (se over {n} replicas)")
    return rows


def self_test():
    """Synthetic replicas with a known answer: R1 flat (slope 0) until the vortex onset at 40 cpp,
    then growing at 0.02 per cpp; the cluster onset at 120; ke_t1_eq = 5 before 40 and 50 after."""
    data = []
    for i in range(3):
        v = {"replica": i, "collapsed": False, "vortex": {"unstable": True, "onset_cpp": 40.0},
             "cluster": {"unstable": True, "onset_cpp": 120.0}}
        ts = []
        for c in range(0, 402, 2):
            ln_r1 = 3.0 + (0.02 * (c - 40) if c > 40 else 0.0)
            ts.append({"cpp": float(c), "R1": math.exp(ln_r1), "ke_t1_eq": 5.0 if c < 40 else 50.0})
        data.append((v, ts))
    rows = report(data, 10.0)
    for r in rows:
        assert abs(r["slope_before"]) < 1e-12, r
        assert abs(r["slope_after"] - 0.02) < 1e-12, r
        assert r["ke_t1_eq_at_cluster_onset"] == 50.0, r
    print("self-test passed")


def main():
    args = sys.argv[1:]
    if not args or args[0] in ("-h", "--help"):
        print(__doc__.strip().replace("    python3", "usage: python3", 1))
        sys.exit(0 if args else 2)
    if args[0] == "--self-test":
        self_test()
        return
    start = 10.0
    if "--from" in args:
        i = args.index("--from")
        start = float(args[i + 1])
        del args[i : i + 2]
    report(read(args[0]), start)


if __name__ == "__main__":
    main()
