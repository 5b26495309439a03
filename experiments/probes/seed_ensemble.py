"""Does averaging the scores of pyramid models trained with different seeds help? A probe over
hgg's own pyramid architecture (its defaults), scored by leave-one-subject-out folds over
MSRAction3D's cross-subject *training* subjects (1, 3, 5, 7, 9) alone: the test subjects of the cs
protocol are never loaded, so nothing here looks at a test fold. For each inner fold, models with
seeds 0 .. K-1 are fitted on the four other subjects; an ensemble of k averages the first k
models' read-out scores (one-against-the-rest ridge outputs, on one scale for every seed).

    PYTHONPATH=build/python /usr/bin/python3 experiments/probes/seed_ensemble.py AS1,AS2,AS3,cvpr12 5

Prints, per subset, the single models' mean inner accuracy (and its range over seeds) and each
ensemble size's. docs/MODEL.md records what it measured.
"""
import sys, time
import numpy as np
import hgg

subsets = (sys.argv[1] if len(sys.argv) > 1 else "AS1,AS2,AS3,cvpr12").split(",")
K = int(sys.argv[2]) if len(sys.argv) > 2 else 5
TRAIN_SUBJ = [1, 3, 5, 7, 9]
for subset in subsets:
    t0 = time.time()
    D = hgg.load_dataset("msr", subset)
    seqs = [s for s in D.sequences if s.subject in TRAIN_SUBJ]
    single = np.zeros(K)
    ensemble = np.zeros(K)
    n = 0
    for held in TRAIN_SUBJ:
        train = [s.id for s in seqs if s.subject != held]
        val = [s for s in seqs if s.subject == held]
        scores = []
        for seed in range(K):
            model, _ = hgg.fit(D, train, arch="pyramid", seed=seed)
            labels = np.array(model.class_labels)
            scores.append(np.array([model.predict(s.frames).scores for s in val]))
        truth = np.array([s.label for s in val])
        for k in range(K):
            single[k] += (labels[scores[k].argmax(1)] == truth).sum()
            ensemble[k] += (labels[np.mean(scores[: k + 1], axis=0).argmax(1)] == truth).sum()
        n += len(val)
    single, ensemble = 100 * single / n, 100 * ensemble / n
    print(f"{subset}: {n} inner test sequences, {time.time() - t0:.0f} s")
    print(f"  single models: mean {single.mean():.2f} (seeds {', '.join(f'{a:.1f}' for a in single)})")
    print("  ensembles:     " + ", ".join(f"k={k + 1} {a:.2f}" for k, a in enumerate(ensemble)))
    sys.stdout.flush()
