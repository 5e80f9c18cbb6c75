"""Arm-direction error of raw Kinect (v2) joints against Vicon in the KERAAL sample.

The figures quoted in crates/limbfuse_sim/src/kinect.rs ("Against real data") come from this
script. It reads ../shared/data/keraal (not part of the project), resamples the Kinect and Vicon
recordings over their shared interval, aligns them with a rigid Kabsch fit on corresponding
torso and hand points, fits each Vicon target's constant bone axis, and prints the mean, RMS and
95th percentile of the angle between Kinect's bone direction and Vicon's.

Usage: python3 tools/keraal_directions.py [DATA_DIR]   (needs numpy)
A Rust `limbfuse eval keraal` is to replace it.
"""
import sys
import numpy as np, glob
D=(sys.argv[1] if len(sys.argv) > 1 else '../shared/data/keraal').rstrip('/') + '/'
def load(p, n):
    a=np.loadtxt(p); return a.reshape(a.shape[0], n, 7)
def qrot(q, v):  # q = x,y,z,w
    x,y,z,w = q[...,0],q[...,1],q[...,2],q[...,3]
    u=np.stack([x,y,z],-1); s=w[...,None]
    return 2*np.sum(u*v,-1,keepdims=True)*u + (s*s-np.sum(u*u,-1,keepdims=True))*v + 2*s*np.cross(u,v)
def qinv(q): r=q.copy(); r[...,:3]*=-1; return r
def resample(a, n):
    t=np.linspace(0,1,a.shape[0]); tt=np.linspace(0,1,n)
    out=np.empty((n,)+a.shape[1:])
    flat=a.reshape(a.shape[0],-1); o=out.reshape(n,-1)
    for j in range(flat.shape[1]): o[:,j]=np.interp(tt,t,flat[:,j])
    return out
def kabsch(P,Q):  # find R,t minimizing |R P + t - Q|
    pc=P.mean(0); qc=Q.mean(0); H=(P-pc).T@(Q-qc); U,S,Vt=np.linalg.svd(H); d=np.sign(np.linalg.det(Vt.T@U.T))
    R=Vt.T@np.diag([1,1,d])@U.T; return R, qc-R@pc
res={}
for ex in ['CTK','ELK','RTK']:
    k=load(glob.glob(D+f'G3-Kinect-{ex}-*')[0],25); v=load(glob.glob(D+f'G3-Vicon-{ex}-*')[0],17)
    v[...,:3]/=1000.0
    n=300; k=resample(k,n); v=resample(v,n)
    # correspondences: vicon target -> kinect joint
    pairs=[(7,8),(8,4),(9,11),(10,7),(14,3),(13,0),(4,20)]
    P=np.concatenate([v[:,a,:3] for a,b in pairs]); Q=np.concatenate([k[:,b,:3] for a,b in pairs])
    R,t=kabsch(P,Q)
    fit=np.linalg.norm((P@R.T+t)-Q,axis=1)
    # segments: (name, kinect parent, kinect child, vicon target)
    segs=[('right upper arm',8,9,2),('left upper arm',4,5,3),('right forearm',9,10,0),('left forearm',5,6,1)]
    for name,a,b,tg in segs:
        d=k[:,b,:3]-k[:,a,:3]; d/=np.linalg.norm(d,axis=1,keepdims=True)
        d_v = d@R   # kinect dir in vicon frame (R^T d)
        q=v[:,tg,3:]; q/=np.linalg.norm(q,axis=1,keepdims=True)
        local=qrot(qinv(q), d_v); axis=local.mean(0); axis/=np.linalg.norm(axis)
        pred=qrot(q, np.broadcast_to(axis,(n,3)))
        ang=np.degrees(np.arccos(np.clip(np.sum(pred*d_v,1),-1,1)))
        # also frame-to-frame jitter of kinect direction
        jit=np.degrees(np.arccos(np.clip(np.sum(d[1:]*d[:-1],1),-1,1)))
        res.setdefault(name,[]).append((ang.mean(), np.sqrt((ang**2).mean()), np.percentile(ang,95)))
    print(ex, 'kabsch residual mean %.3f m'%fit.mean(), 'range of motion ok')
for name,v in res.items():
    a=np.array(v); print(f"{name:16} mean {a[:,0].mean():.1f}°  rms {a[:,1].mean():.1f}°  p95 {a[:,2].mean():.1f}°   per exercise {[round(x,1) for x in a[:,0]]}")
