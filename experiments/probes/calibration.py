"""How well do a pyramid model's probabilities estimate its chances of being right? A measurement
of the calibration the read-out fits on its training subjects' grouped folds (docs/MODEL.md,
"Probabilities"), on the held-out subjects of honest splits: the mean log-loss of the true class
under the model's probabilities against under the plain softmax of its scores, and the mean top
probability beside the accuracy (equal when the probabilities are calibrated). It chooses
nothing: the calibration's form was fixed before this was run on the folds below, and the
probabilities never change a predicted label.

    PYTHONPATH=build/python /usr/bin/python3 experiments/probes/calibration.py

Conditions: Florence3D and UTKinect leave-one-subject-out (10 folds each), MSRAction3D AS1 and
the 20 classes (cvpr12) cross-subject, the pyramid's defaults at seed 0.
"""
import math
import sys

import numpy as np

import hgg

CONDITIONS = [("florence", "all", "loso"), ("utkinect", "all", "loso"),
              ("msr", "AS1", "cs"), ("msr", "cvpr12", "cs")]


def softmax(scores):
    s = np.asarray(scores, dtype=float)
    finite = np.isfinite(s)
    e = np.zeros_like(s)
    e[finite] = np.exp(s[finite] - s[finite].max())
    return e / e.sum()


def measure(name, subset, protocol):
    data = hgg.load_dataset(name, subset=subset)
    split = hgg.make_split(data, protocol, 0)
    by_id = {s.id: s for s in data.sequences}
    calibrated, plain, top, right, n = 0.0, 0.0, 0.0, 0, 0
    for fold in split.folds:
        model, _ = hgg.fit(data, fold.train, seed=0)
        classes = list(model.class_labels)
        for i in fold.test:
            s = by_id[i]
            p = model.predict(s.frames)
            c = classes.index(s.label)
            calibrated -= math.log(max(p.probabilities[c], 1e-300))
            plain -= math.log(max(softmax(p.scores)[c], 1e-300))
            top += max(p.probabilities)
            right += p.label == s.label
            n += 1
    print(f"| {name} {subset} {protocol} | {len(split.folds)} | {calibrated / n:.3f} | "
          f"{plain / n:.3f} | {top / n:.3f} | {right / n:.3f} |", flush=True)


def main():
    print("| condition | folds | log-loss, calibrated | log-loss, plain softmax | "
          "mean top probability | accuracy |")
    print("|---|---|---|---|---|---|")
    for condition in CONDITIONS:
        measure(*condition)
    return 0


if __name__ == "__main__":
    sys.exit(main())
