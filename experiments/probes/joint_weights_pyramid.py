# The pyramid's maps on joint-weighted features (preprocess.joint_weight_power, PREPROCESSING.md
# §3b), by folds inside the training subjects only: a cs split's five training subjects one a
# fold (MSRAction3D), or fold 0's nine training subjects of Florence3D / UTKinect (subject 1
# never loaded into a fold) dealt to five folds. Each fold's weights come from its own training
# part. The features are the heading frame with body size, weighed here and handed to the
# pyramid as camera-frame, unscaled arrays (hgg.fit_arrays), so that both sides differ in the
# weights alone (neither builds a hand map: it needs the heading frame). Power 0 is the pyramid
# at its defaults otherwise (MSR AS2, seed 0: 81.36, the inner screenings' number). Nothing here
# chooses a default; docs/MODEL.md, "Joint weights", quotes its output.
#
#   PYTHONPATH=build/python python3 experiments/probes/joint_weights_pyramid.py \
#       msr-AS1,msr-AS2,msr-AS3,msr-all,florence,utkinect 0,0.5,1 3,4,5
#
# (conditions, powers, fit_arrays seeds). Python 3 with numpy (Debian's python3-numpy).
import sys, json, numpy as np, hgg
def partners(names):
    idx = {n: i for i, n in enumerate(names)}
    out = list(range(len(names)))
    for n, i in idx.items():
        for a, b in (('left', 'right'), ('right', 'left')):
            if n.startswith(a) and n.replace(a, b, 1) in idx: out[i] = idx[n.replace(a, b, 1)]
    return out
def joint_weights(X, names, p):
    J = len(names); f = np.vstack(X).reshape(-1, J, 3)
    var = ((f - f.mean(0)) ** 2).sum(-1).mean(0)
    pr = partners(names); var = 0.5 * (var + var[pr])
    w = np.sqrt(var) ** p
    w *= np.sqrt(var.sum() / (w ** 2 * var).sum())
    return w
def condition(name):
    if name.startswith('msr'):
        ds = hgg.load_dataset('msr', subset=name.split('-')[1])
        return ds, [s for s in ds.sequences if s.subject % 2 == 1]
    ds = hgg.load_dataset(name)
    return ds, [s for s in ds.sequences if s.subject != 1]
conds = sys.argv[1].split(','); powers = [float(v) for v in sys.argv[2].split(',')]
seeds = [int(s) for s in sys.argv[3].split(',')] if len(sys.argv) > 3 else [0]
params = hgg.default_params('pyramid'); params['preprocess']['frame'] = 'camera'; params['preprocess']['scale'] = 'none'
for c in conds:
    ds, train = condition(c)
    subj = sorted(set(s.subject for s in train))
    folds = [subj[i::5] for i in range(5)] if len(subj) > 5 else [[s] for s in subj]
    res = {}
    for p in powers:
        accs = []
        for seed in seeds:
            right = total = 0
            for held in folds:
                tr = [s for s in train if s.subject not in held]; te = [s for s in train if s.subject in held]
                pre = hgg.Preprocessor(ds.topology, frame='heading', scale='body')
                pre.fit([s.frames for s in tr])
                ftr = [np.asarray(pre.transform(s.frames)['features']) for s in tr]
                w = np.repeat(joint_weights(ftr, ds.topology.joint_names, p), 3) if p > 0 else np.ones(ftr[0].shape[1])
                m, _ = hgg.fit_arrays([f * w for f in ftr], [s.label for s in tr], ds.class_names, ds.topology,
                                   params=params, arch='pyramid', seed=seed, subjects=[s.subject for s in tr])
                for s in te:
                    f = np.asarray(pre.transform(s.frames)['features']) * w
                    right += m.predict(f).label == s.label; total += 1
            accs.append(100.0 * right / total)
        res[p] = accs
        print(c, 'p', p, ' '.join(f'{a:.2f}' for a in accs), f'mean {np.mean(accs):.2f}', flush=True)
