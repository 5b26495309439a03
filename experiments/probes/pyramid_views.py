"""Which maps should feed the pyramid? A probe, in Python over hgg's own growing grid and
preprocessing, that scores variants of the pyramid's layer-1 views by leave-one-subject-out
folds over MSRAction3D's cross-subject *training* subjects (1, 3, 5, 7, 9) alone: the test
subjects of the cs protocol are never loaded, so nothing here looks at a test fold. The
read-out is one-against-the-rest kernel ridge on the standardised pyramids (C chosen on grouped
folds inside each inner training set), simpler than hgg's SVM: the probe compares variants with
each other, and its numbers are not hgg's.

    PYTHONPATH=build/python /usr/bin/python3 experiments/probes/pyramid_views.py cvpr12 \
        body,body+motion

Arguments: the MSR subset (cvpr12 = 20 classes, AS1, AS2, AS3) and a comma-separated list of
variants (default: all of them). docs/MODEL.md records what it measured.
"""
import sys, time
import numpy as np
import hgg

D = hgg.load_dataset('msr', sys.argv[1] if len(sys.argv) > 1 else 'cvpr12')
TRAIN_SUBJ = [1, 3, 5, 7, 9]
seqs = [s for s in D.sequences if s.subject in TRAIN_SUBJ]
top = D.topology
pp = hgg.default_params('msr', 'cvpr12', 'pyramid')['preprocess']
GG = hgg.default_params('msr', 'cvpr12', 'pyramid')['pyramid_map']

def gg_params(gamma, epochs=40):
    g = dict(GG); g['max_neurons'] = gamma; g['epochs'] = epochs
    return g

def soft(W, X, tau):
    d = ((X[:, None, :] - W[None, :, :]) ** 2).sum(-1)
    d -= d.min(1, keepdims=True)
    a = np.exp(-d / tau)
    return a / a.sum(1, keepdims=True), None

def qerr(W, X):
    d = ((X[:, None, :] - W[None, :, :]) ** 2).sum(-1)
    return d.min(1).mean()

def pyramid(A, levels=3):
    T = len(A); out = []
    for l in range(levels):
        n = 2 ** l
        for i in range(n):
            b, e = (i * T) // n, ((i + 1) * T) // n
            if e <= b:
                k = min(T - 1, int((i + 0.5) * T / n)); b, e = k, k + 1
            out.append(A[b:e].mean(0))
    return np.concatenate(out)

def ridge_from_kernel(K, Y, c):
    ybar = Y.mean(0)
    return np.linalg.solve(K + np.eye(len(K)) / c, Y - ybar), ybar

CS = [1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1]
def readout(Xtr, ytr, gtr, Xte):
    # standardise with the training rows; C by grouped folds inside them (one kernel for all)
    mu = Xtr.mean(0); sd = Xtr.std(0); sd[sd < 1e-12] = 1
    A = (Xtr - mu) / sd; B = (Xte - mu) / sd
    classes = np.unique(ytr)
    Y = -np.ones((len(ytr), len(classes))); Y[np.arange(len(ytr)), np.searchsorted(classes, ytr)] = 1
    K = A @ A.T
    best, bc = -1, None
    for c in CS:
        ok = 0
        for g in np.unique(gtr):
            m = gtr == g
            coef, ybar = ridge_from_kernel(K[np.ix_(~m, ~m)], Y[~m], c)
            ok += (classes[(K[np.ix_(m, ~m)] @ coef + ybar).argmax(1)] == ytr[m]).sum()
        if ok > best: best, bc = ok, c
    coef, ybar = ridge_from_kernel(K, Y, bc)
    return classes[((B @ A.T) @ coef + ybar).argmax(1)], bc

def features(train_seqs, all_seqs, views, seed):
    pre = hgg.Preprocessor(top, **pp)
    pre.fit([s.frames for s in train_seqs])
    P = {id(s): pre.transform(s.frames)['features'].astype(np.float32) for s in all_seqs}
    J = top.joint_count
    parts = top.parts
    feats = {id(s): [] for s in all_seqs}
    for vi, v in enumerate(views):
        def view(X):
            Y = X
            if v.get('part'):
                idx = sum(([3 * j, 3 * j + 1, 3 * j + 2] for p in v['part'] for j in parts[p]), [])
                Y = X[:, idx]
            if v.get('motion'):
                k = v.get('lag', 1)
                Z = np.zeros_like(Y)
                if len(Y) > 1:
                    pad = np.concatenate([Y[:1].repeat(k, 0), Y, Y[-1:].repeat(k, 0)])
                    Z = (pad[2 * k:] - pad[:-2 * k]) * v.get('gain', 3.0)
                Y = Z
            if v.get('accel'):
                Z = np.zeros_like(Y)
                if len(Y) > 2:
                    pad = np.concatenate([Y[:1], Y, Y[-1:]])
                    Z = (pad[2:] - 2 * pad[1:-1] + pad[:-2]) * 4.0
                Y = Z
            return Y.astype(np.float32)
        Xtr = np.concatenate([view(P[id(s)]) for s in train_seqs])
        g = hgg.GrowingGrid(seed * 100 + vi, **gg_params(v.get('gamma', 200)))
        g.fit(Xtr)
        W = g.weights.reshape(-1, Xtr.shape[1]).astype(np.float64)
        tau = v.get('tau', 0.5)
        if v.get('relative'):
            q = qerr(W, Xtr[::3].astype(np.float64)); tau = tau * q
        for s in all_seqs:
            X = view(P[id(s)]).astype(np.float64)
            A, _ = soft(W, X, tau)
            if v.get('vlad'):
                R = A[:, :, None] * (X[:, None, :] - W[None, :, :])  # T x K x d
                f = pyramid(R.reshape(len(X), -1), v.get('levels', 3))
                if v.get('sqrt'): f = np.sign(f) * np.sqrt(np.abs(f))
                if v.get('hist', True): f = np.concatenate([f, pyramid(A, v.get('levels', 3))])
                feats[id(s)].append(f)
            else:
                f = pyramid(A, v.get('levels', 3))
                if v.get('hsqrt'): f = np.sqrt(f)
                feats[id(s)].append(f * v.get('weight', 1.0))
    return {k: np.concatenate(f) for k, f in feats.items()}

def inner_cv(views, seed=0):
    ok = n = 0
    t = time.time()
    for test_subj in TRAIN_SUBJ:
        tr = [s for s in seqs if s.subject != test_subj]
        te = [s for s in seqs if s.subject == test_subj]
        F = features(tr, tr + te, views, seed)
        Xtr = np.stack([F[id(s)] for s in tr]); ytr = np.array([s.label for s in tr]); gtr = np.array([s.subject for s in tr])
        Xte = np.stack([F[id(s)] for s in te]); yte = np.array([s.label for s in te])
        pred, c = readout(Xtr, ytr, gtr, Xte)
        ok += (pred == yte).sum(); n += len(te)
    return ok / n, time.time() - t

PARTS = ['torso', 'left_arm', 'right_arm', 'left_leg', 'right_leg']
VARIANTS = {
  'body': [dict()],
  'body-rel': [dict(relative=True, tau=1.0)],
  'body+motion': [dict(), dict(motion=True, relative=True, tau=1.0)],
  'parts': [dict(part=[p], gamma=100, relative=True, tau=1.0) for p in PARTS],
  'parts+motion': [dict(part=[p], gamma=100, relative=True, tau=1.0) for p in PARTS] + [dict(part=[p], gamma=100, motion=True, relative=True, tau=1.0) for p in PARTS],
  'body+parts+motion': [dict()] + [dict(part=[p], gamma=100, relative=True, tau=1.0) for p in PARTS] + [dict(motion=True, relative=True, tau=1.0)],
  'body+motion-lag2': [dict(), dict(motion=True, lag=2, relative=True, tau=1.0)],
  'body+motion-lag3': [dict(), dict(motion=True, lag=3, relative=True, tau=1.0)],
  'body+motion-lag1+3': [dict(), dict(motion=True, lag=1, relative=True, tau=1.0), dict(motion=True, lag=3, relative=True, tau=1.0)],
  'body+motion-tau2': [dict(), dict(motion=True, relative=True, tau=2.0)],
  'body+motion-tau0.5': [dict(), dict(motion=True, relative=True, tau=0.5)],
  'body+motion-g400': [dict(), dict(motion=True, gamma=400, relative=True, tau=1.0)],
  'body2+motion2': [dict(), dict(motion=True, relative=True, tau=1.0), dict(), dict(motion=True, relative=True, tau=1.0)],
  'body-rel1+motion': [dict(relative=True, tau=1.0), dict(motion=True, relative=True, tau=1.0)],
  'body+motion+arms-motion': [dict(), dict(motion=True, relative=True, tau=1.0), dict(part=['left_arm','right_arm'], motion=True, relative=True, tau=1.0)],
  'body+motion-L4': [dict(levels=4), dict(motion=True, relative=True, tau=1.0, levels=4)],
  'body+motion-L1': [dict(levels=1), dict(motion=True, relative=True, tau=1.0, levels=1)],
  'body+motion-L2': [dict(levels=2), dict(motion=True, relative=True, tau=1.0, levels=2)],
  'body+motion+accel': [dict(), dict(motion=True, relative=True, tau=1.0), dict(accel=True, relative=True, tau=1.0)],
  'bodyrel.5+motion': [dict(relative=True, tau=0.5), dict(motion=True, relative=True, tau=1.0)],
  'bodyrel.25+motion': [dict(relative=True, tau=0.25), dict(motion=True, relative=True, tau=1.0)],
  'vlad32': [dict(vlad=True, gamma=32), dict(motion=True, relative=True, tau=1.0, vlad=True, gamma=32)],
  'vlad64': [dict(vlad=True, gamma=64), dict(motion=True, relative=True, tau=1.0, vlad=True, gamma=64)],
  'vlad32s': [dict(vlad=True, gamma=32, sqrt=True), dict(motion=True, relative=True, tau=1.0, vlad=True, gamma=32, sqrt=True)],
  'hist+vlad16': [dict(), dict(motion=True, relative=True, tau=1.0), dict(vlad=True, gamma=16, hist=False), dict(motion=True, relative=True, tau=1.0, vlad=True, gamma=16, hist=False)],
  'sqrt-body+motion': [dict(hsqrt=True), dict(motion=True, relative=True, tau=1.0, hsqrt=True)],
  'sqrt-body+motion-tau.25': [dict(hsqrt=True, tau=0.25), dict(motion=True, relative=True, tau=0.5, hsqrt=True)],
}
for name in (sys.argv[2].split(',') if len(sys.argv) > 2 else VARIANTS):
    acc, sec = inner_cv(VARIANTS[name])
    print(f'{D.subset} {name:22s} inner {100*acc:.2f}  ({sec:.0f} s)', flush=True)
