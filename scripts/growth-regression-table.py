#!/usr/bin/env python3
"""The growth table of issue 26 item 3 with the regression estimator beside the pooled one.

usage: scripts/growth-regression-table.py DIR [DIR ...]   (scan or merge folders with report.json)

Per (e, φ, L/d, mode) of each report.json's `growth`: the pooled rate ± 95% [window], the
regression rate ± 95% [origins] (src/scan/growth_regression.rs), whether each meets the target
(95% half-width ≤ max(10% of |rate|, 0.005) per cpp), the regression's rates at τ = 1..5 cpp
and the theory's s(k) per cpp (standard, modified; with the measured ζ where the report has it).
"""
import json, sys

if len(sys.argv) < 2 or sys.argv[1] in ('-h', '--help'):
    print(__doc__.strip())
    sys.exit(0)

def met(rate, ci):
    return 'yes' if ci is not None and ci <= max(0.1 * abs(rate), 0.005) else 'no'

print('| e | φ | L/d | mode | seed | replicas | pooled ± 95% [window] | met | regression ± 95% [origins] | met | s(τ = 1..5 cpp) | s std | s mod | s std, ζ meas | s mod, ζ meas |')
print('|' + ' --- |' * 15)
for d in sys.argv[1:]:
    r = json.load(open(f'{d}/report.json'))
    seed = '?'
    try:
        seed = json.loads(open(f'{d}/replicas.jsonl').readline()).get('scan_seed', '?')
    except OSError:
        pass
    for g in r['growth']:
        p, q = g.get('pooled'), g.get('regression')
        ps = f"{p['rate']:.4f} ± {p['ci95']:.4f} [{p['from_cpp']:g}, {p['to_cpp']:g}]" if p and p['ci95'] is not None else '–'
        pm = met(p['rate'], p['ci95']) if p else '–'
        qs = f"{q['rate']:.4f} ± {q['ci95']:.4f} [{q['from_cpp']:g}, {q['to_cpp']:g}]" if q and q['ci95'] is not None else '–'
        qm = met(q['rate'], q['ci95']) if q else '–'
        lags = ', '.join('–' if x is None else f'{x:.3f}' for x in q['lag_rates']) if q else '–'
        z = g.get('theory_measured_zeta')
        zs = (f"{z['standard']:.4f} | {z['modified']:.4f}") if z else '– | –'
        print(f"| {g['e']} | {g['phi']} | {g['l_over_d']:g} | {g['mode']} | {seed} | {q['replicas'] if q else '–'} | {ps} | {pm} | {qs} | {qm} | {lags} | {g['theory']['standard']:.4f} | {g['theory']['modified']:.4f} | {zs} |")
