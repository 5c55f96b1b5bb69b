#!/usr/bin/env python3
"""The growth-rate table of VALIDATION.md "Growth rates you can lean on (issue 26 item 3)": per
(e, phi, L/d, mode) with at least 10 unstable replicas, the per-replica mean with its 95% half-width
(t at ~49 dof times report.json's sem), the pooled rate with its CI, the aligned pooled rate
(`pooled_aligned`: replicas shifted to cross their own half-rise at tau = 0) with its CI and the
sd of the crossings, whether each meets the target half-width max(10% of the value, 0.005), and
the theory.

usage: scripts/growth-rates-table.py DIR [DIR ...]  (scan folders whose report.json has `pooled`
and `pooled_aligned`)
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
        a=g.get('pooled_aligned')
        row['a']=a['rate'] if a else None; row['a_ci']=a['ci95'] if a else None
        row['a_win']=(a['from_tau'],a['to_tau']) if a else None; row['a_sd']=a['crossing_sd'] if a else None
        row['a_ok']= a is not None and a['ci95'] is not None and a['ci95']<=tgt(a['rate'])
        row['old_ok']= old_ci is not None and old_ci<=tgt(row['old'])
        row['p_ok']= p is not None and p['ci95'] is not None and p['ci95']<=tgt(p['rate'])
        rows.append(row)
f=lambda v: '–' if v is None else '%.4f'%v
print('| e | φ | L/d | mode | seed | unstable | per-replica mean ± 95% | target met | pooled ± 95% [window cpp] | target met | aligned ± 95% [τ window] | target met | crossing sd | s std | s mod | s mod, ζ meas |')
print('|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|')
for r in sorted(rows,key=lambda r:(r['mode']!='vortex',r['e'],r['phi'],r['L'],r['seed'])):
    tol=max(0.1*abs(r['p'] or 0),0.005)
    aligned='%s ± %s (%s) [%s] | %s | %s'%(f(r['a']),f(r['a_ci']),('%.0f%%'%(100*r['a_ci']/r['a'])) if r['a_ci'] else '–',('%g, %g'%r['a_win']) if r['a_win'] else '–','yes' if r['a_ok'] else 'no',('%.1f'%r['a_sd']) if r['a_sd'] is not None else '–')
    print('| %s | %s | %s | %s | %d | %d | %s ± %s (%.0f%%) | %s | %s ± %s (%s) [%s] | %s | %s | %s | %s | %s |'%(r['e'],r['phi'],r['L'],r['mode'],r['seed'],r['unst'],f(r['old']),f(r['old_ci']),100*r['old_ci']/r['old'],'yes' if r['old_ok'] else 'no',
      f(r['p']),f(r['p_ci']),('%.0f%%'%(100*r['p_ci']/r['p'])) if r['p_ci'] else '–', ('%g, %g'%r['win']) if r['win'] else '–','yes' if r['p_ok'] else 'no',aligned,f(r['std']),f(r['mod']),f(r['zm'])))
pv=[r for r in rows if r['mode']=='vortex']; pc=[r for r in rows if r['mode']=='cluster']
print()
print('vortex: pooled target met %d/%d, aligned %d/%d, per-replica %d/%d; cluster: pooled %d/%d, aligned %d/%d, per-replica %d/%d'%(sum(r['p_ok'] for r in pv),len(pv),sum(r['a_ok'] for r in pv),len(pv),sum(r['old_ok'] for r in pv),len(pv),sum(r['p_ok'] for r in pc),len(pc),sum(r['a_ok'] for r in pc),len(pc),sum(r['old_ok'] for r in pc),len(pc)))
agree=[r for r in rows if r['p'] is not None]
ag=sum(abs(r['p']-r['old'])<=math.hypot(r['p_ci'] or 0,r['old_ci'] or 0) for r in agree)
print('pooled and per-replica agree within the quadrature sum of their 95%% half-widths at %d/%d'%(ag,len(agree)))
bothp=[r for r in rows if r['p'] is not None and r['a'] is not None]
ag=sum(abs(r['p']-r['a'])<=math.hypot(r['p_ci'] or 0,r['a_ci'] or 0) for r in bothp)
print('pooled and aligned agree within the quadrature sum of their 95%% half-widths at %d/%d'%(ag,len(bothp)))
