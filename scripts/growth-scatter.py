#!/usr/bin/env python3
"""The measures of the growth curves' scatter in VALIDATION.md "Growth rates you can lean on (issue
26 item 3)": per (scan folder, L/d), over the replicas unstable in the cluster mode, the cluster
and vortex rises (to the first saturation), the sd of ln X(1) across replicas, the replicas'
half-rise crossings (sd, median, correlation between the modes), the sd of 1-cpp increments, the
residual autocorrelation about the mean curve, and the mean curve's half-slope per 5 cpp.

usage: scripts/growth-scatter.py DIR:L [DIR:L ...]   (scan folders with growth_series lines)
"""
import sys, json, numpy as np
MIN_RISE=np.log(20); STALL=3; STALL_CPP=5
def first_sat(c,y):
    floor=y[0]; best=floor; bi=0; since=0
    for i in range(1,len(y)):
        if y[i]>best: best,bi,since=y[i],i,0
        else:
            since+=1
            if since>=STALL and c[i]-c[bi]>=STALL_CPP and best-floor>=MIN_RISE: return bi
    return None
if len(sys.argv) < 2 or sys.argv[1] in ('-h', '--help'):
    print(__doc__)
    sys.exit(0)
def rise(y):
    g=np.arange(len(y),dtype=float); last=first_sat(g,y); last=len(y)-1 if last is None else last
    return y[:last+1].max()-y[0], last
def t50(y):
    D,last=rise(y)
    if D<MIN_RISE: return None
    lev=y[0]+0.5*D
    return next(i for i in range(last+1) if y[i]>=lev)
for arg in sys.argv[1:]:
    d,L=arg.rsplit(':',1); L=float(L)
    Yc=[];Yv=[]
    for l in open('%s/replicas.jsonl'%d):
        r=json.loads(l)
        if r['l_over_d']!=L or not r['cluster']['unstable'] or r.get('growth_series') is None: continue
        s=r['growth_series']; c=np.array(s['cpp']); g=np.arange(0,int(c[-1])+1.)
        Yc.append(np.interp(g,c,np.log(np.array(s['cluster'])))); Yv.append(np.interp(g,c,np.log(np.array(s['vortex']))))
    T=min(len(y) for y in Yc); Yc=np.array([y[:T] for y in Yc]); Yv=np.array([y[:T] for y in Yv])
    Dc=np.array([rise(y)[0] for y in Yc]); Dv=np.array([rise(y)[0] for y in Yv])
    tc=[t50(y) for y in Yc]; tv=[t50(y) for y in Yv]
    ok=[i for i in range(len(tc)) if tc[i] is not None and tv[i] is not None]
    tc_=np.array([tc[i] for i in ok],float); tv_=np.array([tv[i] for i in ok],float)
    # residual about mean curve, c in 0..80: autocorrelation
    R=Yc[:,:80]-Yc[:,:80].mean(0); R=R-R.mean(1,keepdims=True)
    ac=[np.mean([np.dot(r[:-k or None],r[k:])/np.dot(r,r) for r in R]) for k in range(0,31)] 
    Rv=Yv[:,:80]-Yv[:,:80].mean(0); Rv=Rv-Rv.mean(1,keepdims=True)
    acv=[np.mean([np.dot(r[:-k or None],r[k:])/np.dot(r,r) for r in Rv]) for k in range(0,31)]
    # increments: sd of 1-cpp increments of ln R vs its mean slope in window
    inc=np.diff(Yc[:,:40],axis=1)
    print(d,L,'n',len(Yc),'rise cluster median %.2f [%.2f..%.2f], frac<1.2*ln20 %.2f; vortex median %.2f'%(np.median(Dc),Dc.min(),Dc.max(),np.mean(Dc<1.2*MIN_RISE),np.median(Dv)))
    print('  sd of ln R(1) across replicas at cpp 0,10,20,40: %s; vortex %s'%(np.round(Yc[:,[0,10,20,40]].std(0),2),np.round(Yv[:,[0,10,20,40]].std(0),2)))
    print('  t50 cluster sd %.1f median %.0f; vortex sd %.1f median %.0f; corr(t50c,t50v) %.2f'%(tc_.std(),np.median(tc_),tv_.std(),np.median(tv_),np.corrcoef(tc_,tv_)[0,1]))
    print('  sd of 1-cpp increments of ln R(1) over cpp 0-40: %.2f (mean %.3f); vortex %.2f'%(inc.std(), inc.mean(), np.diff(Yv[:,:40],axis=1).std()))
    print('  residual autocorr cluster lags 0..30:',np.round(ac,2)[::2])
    print('  residual autocorr vortex  lags 0..30:',np.round(acv,2)[::2])
    # mean curve local slope (half) per 5 cpp
    m=Yc.mean(0); print('  cluster mean-curve half-slope per 5 cpp 0-40:',np.round([(m[i+5]-m[i])/10 for i in range(0,40,5)],3))
    m=Yv.mean(0); print('  vortex  mean-curve half-slope per 5 cpp 0-40:',np.round([(m[i+5]-m[i])/10 for i in range(0,40,5)],3))
