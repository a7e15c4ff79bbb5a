#!/usr/bin/env python3
"""Sizing of the decisive campaign (campaigns/paper-mu0.1), done before any result at 4000 disks.

How many training trajectories K give the collapse exponent b of A[D_{n+1} - D_n] = a n^-b a
90% interval of +-0.15 or narrower? Synthetic campaigns: K trajectories measured at n = 1 ... 10,
truth 1.18 n^-1.03 (the paper's), each D_n measured with independent noise sigma (in units of
A[D]; a per-trajectory offset would cancel in the paired differences), the fit and interval as
analysis/src/laws.rs and bootstrap.rs compute them: equal weights, y = a n^-b by least squares,
trajectories resampled with all their n, the expanded percentile interval.

sigma was taken from the committed reports (docs/campaigns.md, "The decisive campaign"):
0.45 A-units per measurement at 400 disks, mu = 0.1 (docs/results/reproduction/scaling.csv,
SD = se * sqrt(4)), scaled by (400/4000)^(1/2) to 0.142, with no gain assumed from the longer
averaging window; 0.2 = 1.4 x that, 0.3 = the 800-disk value unscaled, 0.45 = no gain with size.

    python3 scripts/size_collapse_campaign.py 0.142,0.2,0.3    (needs numpy; ~2 min a sigma)

Prints, per sigma and K, the median and 75th-percentile half-width and the coverage.
"""
import json
import math
import sys
from statistics import NormalDist

import numpy as np

ND=NormalDist()
def t_quant(p,nu):
    z=ND.inv_cdf(p); z2=z*z; z3=z**3; z5=z3*z2; z7=z5*z2; z9=z7*z2
    if nu<=1: return math.tan(math.pi*(p-0.5))
    if nu<=2: a=4*p*(1-p); return (2*p-1)*math.sqrt(2/a)
    return (z+(z3+z)/(4*nu)+(5*z5+16*z3+3*z)/(96*nu**2)+(3*z7+19*z5+17*z3-15*z)/(384*nu**3)
            +(79*z9+776*z7+1482*z5-1920*z3-945*z)/(92160*nu**4))
def expanded_tail(level,k):   # bootstrap.rs:269
    ah=(1-level)/2; nu=k-1
    return ND.cdf(-math.sqrt(k/nu)*t_quant(1-ah,nu))
BG=np.arange(-3.0,12.0001,0.01)
def fit_b(Y,ns):
    """unweighted LS of y=a n^-b (equal weights, laws.rs:339-346) via profile over b; rows of Y are point sets.
    returns b (nan = failed: minimum at the grid edge ~ LM non-convergence)"""
    F=ns[None,:]**(-BG[:,None])          # G x P
    Sff=(F*F).sum(1)                      # G
    Syf=Y@F.T                             # R x G
    S=-(Syf**2)/Sff[None,:]               # profile chi2 minus const
    i=S.argmin(1)
    ok=(i>0)&(i<len(BG)-1)
    ii=np.clip(i,1,len(BG)-2); r=np.arange(len(i))
    s0,s1,s2=S[r,ii-1],S[r,ii],S[r,ii+1]
    den=s0-2*s1+s2
    off=np.where(den>0,0.5*(s0-s2)/np.where(den>0,den,1),0)
    b=BG[ii]+off*(BG[1]-BG[0])
    return np.where(ok,b,np.nan)
def quant(v,p):   # bootstrap.rs:130 linear interpolation
    v=np.sort(v); x=min(max(p,0),1)*(len(v)-1); k=int(math.floor(x)); f=x-k
    return v[k]*(1-f)+v[min(k+1,len(v)-1)]*f
def intervals(b_hat,bs,K,level=0.9,resamples=1000):
    bs=bs[np.isfinite(bs)]
    if len(bs)<2 or 2*len(bs)<resamples: return None,None
    tail=expanded_tail(level,K)
    pct=(quant(bs,tail),quant(bs,1-tail))
    m=len(bs); below=(bs<b_hat).sum()+0.5*(bs==b_hat).sum()
    p0=min(max(below/m,1/(m+1)),m/(m+1)); z0=ND.inv_cdf(p0); z=-ND.inv_cdf(tail)
    bc=(quant(bs,ND.cdf(2*z0-z)),quant(bs,ND.cdf(2*z0+z)))
    return pct,bc
def campaign(rng,K,nshear,a,b,sigD,model='indep',rho=0.0):
    """A-scaled: y_{k,n}=A[D_{n+1}-D_n]; D measurement noise sigD (A units) independent per measurement
    (+ a shared trajectory offset that cancels in the paired difference)."""
    ns=np.arange(1,nshear)
    mu=a*ns**(-b)
    if model=='indep':
        e=rng.normal(0,sigD,(K,nshear))
        Y=mu[None,:]+e[:,1:]-e[:,:-1]
    else:  # independent noise directly on differences with SD sqrt2*sigD
        Y=mu[None,:]+rng.normal(0,math.sqrt(2)*sigD,(K,nshear-1))
    return ns.astype(float),Y
def run(K,sigD,seeds=300,R=1000,nshear=10,a=1.18,b=1.03,seed0=1,model='indep',truth=None):
    rng=np.random.default_rng(seed0)
    hw_p=[];hw_bc=[];cov_p=0;cov_bc=0;fails=0;nint=0;pointfail=0
    for s in range(seeds):
        ns,Y=campaign(rng,K,nshear,a,b,sigD,model)
        bh=fit_b(Y.mean(0)[None,:],ns)[0]
        if not np.isfinite(bh): pointfail+=1; continue
        W=rng.multinomial(K,[1.0/K]*K,size=R)/K
        bs=fit_b(W@Y,ns)
        fails+=np.isnan(bs).sum()
        pct,bc=intervals(bh,bs,K,resamples=R)
        if pct is None: pointfail+=1; continue
        nint+=1
        hw_p.append((pct[1]-pct[0])/2); hw_bc.append((bc[1]-bc[0])/2)
        tb=b if truth is None else truth
        cov_p+=pct[0]<=tb<=pct[1]; cov_bc+=bc[0]<=tb<=bc[1]
    return dict(K=K,sig=sigD,hw_pct=float(np.median(hw_p)) if hw_p else float('nan'),hw_bc=float(np.median(hw_bc)) if hw_bc else float('nan'),
                q75_pct=float(np.percentile(hw_p,75)) if hw_p else float('nan'),
                cov_pct=cov_p/max(nint,1),cov_bc=cov_bc/max(nint,1),boot_fail=fails/(seeds*R),no_interval=pointfail/seeds)


if __name__ == "__main__":
    sigmas = [float(x) for x in sys.argv[1].split(",")] if len(sys.argv) > 1 else [0.142, 0.2, 0.3]
    for sig in sigmas:
        for K in [6, 8, 10, 12, 16, 20, 30]:
            r = run(K, sig, seeds=200, R=1000, nshear=10, a=1.18, b=1.03,
                    seed0=1000 * K + int(sig * 1000))
            print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v)
                              for k, v in r.items()}), flush=True)
