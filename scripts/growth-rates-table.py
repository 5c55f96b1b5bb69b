#!/usr/bin/env python3
"""The growth-rate table of VALIDATION.md "Growth rates you can lean on (issue 26 item 3)": per
(e, phi, L/d, mode) with at least 10 unstable replicas, the per-replica mean with its 95% half-width
(t at ~49 dof times report.json's sem), the pooled rate with its CI, whether each meets the
target half-width max(10% of the value, 0.005), and the theory.

usage: scripts/growth-rates-table.py DIR [DIR ...]  (scan folders whose report.json has `pooled`)
"""
import json, math, sys

if len(sys.argv) < 2 or sys.argv[1] in ('-h', '--help'):
    print(__doc__)
    sys.exit(0)
rows=[]
for d in sys.argv[1:]:
    r=json.load(open('%s/report.json'%d))
    seed=json.load(open('%s/scan.json'%d))['seed']
    for g in r['growth']:
        p=g.get('pooled')
        n=g['fitted']
        if g['unstable']<10: continue
        old_ci = 2.01*g['sem'] if g['sem'] is not None else None  # approx t at ~49
        def tgt(rate): return max(0.1*abs(rate),0.005)
        row=dict(d=d,seed=seed,e=g['e'],phi=g['phi'],L=g['l_over_d'],mode=g['mode'],unst=g['unstable'],
                 old=g['mean'],old_ci=old_ci,p=p['rate'] if p else None,p_ci=p['ci95'] if p else None,
                 win=(p['from_cpp'],p['to_cpp']) if p else None,std=g['theory']['standard'],mod=g['theory']['modified'],
                 zm=g['theory_measured_zeta']['modified'] if g.get('theory_measured_zeta') else None)
        row['old_ok']= old_ci is not None and old_ci<=tgt(row['old'])
        row['p_ok']= p is not None and p['ci95'] is not None and p['ci95']<=tgt(p['rate'])
        rows.append(row)
f=lambda v: '–' if v is None else '%.4f'%v
print('| e | φ | L/d | mode | seed | unstable | per-replica mean ± 95% | target met | pooled ± 95% [window cpp] | target met | s std | s mod | s mod, ζ meas |')
print('|---|---|---|---|---|---|---|---|---|---|---|---|---|')
for r in sorted(rows,key=lambda r:(r['mode']!='vortex',r['e'],r['phi'],r['L'],r['seed'])):
    tol=max(0.1*abs(r['p'] or 0),0.005)
    print('| %s | %s | %s | %s | %d | %d | %s ± %s (%.0f%%) | %s | %s ± %s (%s) [%s] | %s | %s | %s | %s |'%(r['e'],r['phi'],r['L'],r['mode'],r['seed'],r['unst'],f(r['old']),f(r['old_ci']),100*r['old_ci']/r['old'],'yes' if r['old_ok'] else 'no',
      f(r['p']),f(r['p_ci']),('%.0f%%'%(100*r['p_ci']/r['p'])) if r['p_ci'] else '–', ('%g, %g'%r['win']) if r['win'] else '–','yes' if r['p_ok'] else 'no',f(r['std']),f(r['mod']),f(r['zm'])))
pv=[r for r in rows if r['mode']=='vortex']; pc=[r for r in rows if r['mode']=='cluster']
print()
print('vortex: pooled target met %d/%d, per-replica %d/%d; cluster: pooled %d/%d, per-replica %d/%d'%(sum(r['p_ok'] for r in pv),len(pv),sum(r['old_ok'] for r in pv),len(pv),sum(r['p_ok'] for r in pc),len(pc),sum(r['old_ok'] for r in pc),len(pc)))
agree=[r for r in rows if r['p'] is not None]
ag=sum(abs(r['p']-r['old'])<=math.hypot(r['p_ci'] or 0,r['old_ci'] or 0) for r in agree)
print('pooled and per-replica agree within the quadrature sum of their 95%% half-widths at %d/%d'%(ag,len(agree)))
