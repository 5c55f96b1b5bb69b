#!/usr/bin/env python3
"""The regression table of issue 26 item 3: the regression growth rate at every size of each
point (stable sizes included) beside the pooled rate and the theory with each set of inputs, then
the regression rates' zero crossings in L beside the theory's critical lengths.

usage: scripts/growth-regression-table.py [--mode vortex|cluster] DIR [DIR ...]
       (scan or merge folders with report.json; `merge --transport` for the transport column)

Per (e, φ, mode, L/d) of each report.json's `regression_rates` (src/scan/regression_sizes.rs):
the pooled rate ± 95% [window] where the size has a growth point, the regression rate ± 95%
[origins], whether each meets the target (95% half-width ≤ max(10% of |rate|, 0.005) per cpp),
the regression's rates at τ = 1..5 cpp and the theory's s(k) per cpp: standard, modified, both with
the measured ζ, and modified with the measured transport. Older reports without
`regression_rates` give their `growth` points' regression only (unstable sizes).
"""
import json, sys

args = sys.argv[1:]
if not args or args[0] in ('-h', '--help'):
    print(__doc__.strip())
    sys.exit(0)
only = None
if args[0] == '--mode':
    only, args = args[1], args[2:]

def met(rate, ci):
    return 'yes' if ci is not None and ci <= max(0.1 * abs(rate), 0.005) else 'no'

def f4(x):
    return '–' if x is None else f'{x:.4f}'

def f2(x):
    return '–' if x is None else f'{x:.2f}'

rows, crossings = [], []
for d in args:
    r = json.load(open(f'{d}/report.json'))
    seed = '?'
    try:
        seed = json.loads(open(f'{d}/replicas.jsonl').readline()).get('scan_seed', '?')
    except OSError:
        pass
    growth = {(g['e'], g['phi'], g['mode'], g['l_over_d']): g for g in r['growth']}
    points = r.get('regression_rates')
    if points is None:  # an older report: the growth points' regression only
        points = [{'e': g['e'], 'phi': g['phi'], 'mode': g['mode'], 'zero_crossing': None,
                   'sizes': [{'l_over_d': g['l_over_d'], 'replicas': (g['regression'] or {}).get('replicas'),
                              'unstable': g['unstable'], 'regression': g['regression'], 'theory': g['theory'],
                              'theory_measured_zeta': g.get('theory_measured_zeta'),
                              'theory_measured_transport': None}]}
                  for g in r['growth'] if g.get('regression')]
    lengths = {(p['e'], p['phi'], p['mode']): p['theory'] for p in r['points']}
    for p in points:
        if only and p['mode'] != only:
            continue
        for s in p['sizes']:
            q = s['regression']
            g = growth.get((p['e'], p['phi'], p['mode'], s['l_over_d']))
            pl = g.get('pooled') if g else None
            ps = f"{pl['rate']:.4f} ± {f4(pl['ci95'])} [{pl['from_cpp']:g}, {pl['to_cpp']:g}]" if pl else '–'
            pm = met(pl['rate'], pl['ci95']) if pl else '–'
            qs = f"{q['rate']:+.4f} ± {f4(q['ci95'])} [{q['from_cpp']:g}, {q['to_cpp']:g}]"
            lags = ', '.join('–' if x is None else f'{x:+.3f}' for x in q['lag_rates'])
            z = s.get('theory_measured_zeta')
            rows.append(f"| {p['e']} | {p['phi']:.2f} | {s['l_over_d']:g} | {p['mode']} | {seed} | {s['replicas']} | {s['unstable']} "
                        f"| {ps} | {pm} | {qs} | {met(q['rate'], q['ci95'])} | {lags} "
                        f"| {s['theory']['standard']:.4f} | {s['theory']['modified']:.4f} "
                        f"| {f4(z['standard'] if z else None)} | {f4(z['modified'] if z else None)} | {f4(s.get('theory_measured_transport'))} |")
        c = p.get('zero_crossing')
        t = lengths.get((p['e'], p['phi'], p['mode']), {})
        cs = (f"{c['l_zero']:.2f} [{f2(c['l_zero_lower95'])}, {f2(c['l_zero_upper95'])}]" if c else '–')
        fitted = ', '.join(f'{x:.2f}' for x in c['sizes_fitted']) if c else '–'
        chi = f"{c['chi2']:.2f} ({c['dof']})" if c else '–'
        ext = ('yes' if c['extrapolated'] else 'no') if c else '–'
        crossings.append(f"| {p['e']} | {p['phi']:.2f} | {p['mode']} | {seed} | {cs} | {fitted} | {chi} | {ext} | {f2(t.get('standard'))} | {f2(t.get('modified'))} |")

print('| e | φ | L/d | mode | seed | replicas | unstable | pooled ± 95% [window] | met | regression ± 95% [origins] | met | s(τ = 1..5 cpp) | s std | s mod | s std, ζ meas | s mod, ζ meas | s mod, transport meas |')
print('|' + ' --- |' * 17)
print('\n'.join(rows))
print()
print('| e | φ | mode | seed | L₀ [95%] | sizes fitted | χ² (dof) | extrapolated | L std | L mod |')
print('|' + ' --- |' * 10)
print('\n'.join(crossings))
