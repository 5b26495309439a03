"""hgg: hierarchical growing grid networks for skeleton-based action recognition.

The C++ library's datasets, splits and hierarchical model (Gharaee 2020), with numpy arrays:

    import hgg
    data = hgg.load_dataset("msr", subset="P1")          # $HGG_DATA or ../shared/datasets
    split = hgg.make_split(data, "cs")                    # cross-subject: 1,3,5,7,9 train
    model, report = hgg.fit(data, split.folds[0].train, params={"layer1_gg": {"epochs": 50}})
    test = [s for s in data.sequences if s.id in set(split.folds[0].test)]
    accuracy = sum(model.predict(s.frames).label == s.label for s in test) / len(test)
    model.save("p1.hgg")                                  # hgg eval / hgg predict read it too

Parameters are dicts with the sections of `hgg train --dry-run`; `default_params` gives the
paper's for a dataset, and any dict given to `fit` changes only the keys it names. Bad input
(an unknown key, a wrong shape, a broken file) raises ValueError (hgg.DataError for files)
with the file, the key or the shape in its message. Training releases the GIL.
"""

import json as _json
import os as _os
import warnings as _warnings

from . import _core
from ._core import __version__  # noqa: F401  (the CMake project's version, as `hgg --version`)
from ._core import (  # noqa: F401  (re-exported)
    DataError,
    Dataset,
    Fold,
    Model,
    Prediction,
    Sequence,
    Split,
    StreamDecision,
    StreamRecogniser,
    StreamSegment,
    Topology,
    builtin_topology,
    dataset_names,
    load_model,
    make_split,
    protocol_names,
    read_split,
    read_topology,
)

__all__ = [
    "__version__", "ActionClassifier", "DataError", "Dataset", "Fold", "GrowingGrid", "Model", "Preprocessor", "Prediction", "Sequence", "Split", "StreamDecision", "StreamRecogniser",
    "StreamSegment", "Topology",
    "builtin_topology", "data_root", "dataset_names", "default_params", "fit", "fit_arrays",
    "load_dataset", "load_model", "make_split", "protocol_names", "read_split", "read_topology",
]


def data_root(data=None):
    """The data directory: `data`, else $HGG_DATA, else ../shared/datasets from the working
    directory, then beside hgg's source tree: the lookup of the CLI's --data, the same code.
    Raises ValueError naming the directory that does not exist, or every place it looked."""
    return _core.find_data_root(str(data) if data else "")


def load_dataset(name, subset="all", data=None, labels=""):
    """A dataset by name (see dataset_names()), cut to `subset` (MSR: P1, P2, AS1-AS3, cvpr12,
    all, or action ids such as "1,3,5-7"). `labels` is UTKinect's label file."""
    return _core.load_dataset(name, data_root(data), subset, labels)


def default_params(dataset, subset="all", arch="pyramid"):
    """The default parameters for a dataset name (or a Dataset) and architecture ("pyramid",
    the default; "gg" or "som", the paper's), as a dict of sections: what `hgg train` starts
    from."""
    if isinstance(dataset, Dataset):
        dataset, subset = dataset.name, dataset.subset
    return _json.loads(_core.paper_params_json(dataset, subset, arch))


def _quick(full_json):
    """HGG_QUICK=N, as the CLI reads it: every epoch count divided by N (rounded up, at least 1),
    for quick checks that the docs' examples run (tests/doc_commands.py); the numbers then mean
    nothing, and a warning says so."""
    value = _os.environ.get("HGG_QUICK", "")
    if not value:
        return full_json
    if not value.isdigit() or int(value) < 1:
        raise ValueError(f"HGG_QUICK={value!r}: expected a positive integer, the number every "
                         "epoch count is divided by")
    n = int(value)
    full = _json.loads(full_json)
    for section in full.values():
        if isinstance(section, dict) and isinstance(section.get("epochs"), int):
            section["epochs"] = max(1, -(-section["epochs"] // n))
    _warnings.warn(f"HGG_QUICK={n}: every epoch count divided by {n}: a quick check, not a result")
    return _json.dumps(full)


def _resolve(params, dataset, subset, arch):
    params = dict(params or {})
    arch = arch or params.get("architecture", "pyramid")
    base = _core.paper_params_json(dataset, subset, arch)
    return _quick(_core.apply_params_json(base, _json.dumps(params)))


def fit(dataset, train_ids=None, params=None, arch=None, seed=None, progress=None):
    """Fits the hierarchical model on the sequences of `dataset` whose ids are `train_ids` (all
    of them if None). `params` changes the dataset's default parameters key by key; `arch` and
    `seed` are shorthands for its "architecture" and "seed". Returns (model, report): the report
    holds per-epoch statistics of both layers and the training accuracy.

    `progress(layer, stats, total_epochs)`, if given, is called after every epoch of each layer
    ("layer1", "layer2") with that epoch's statistics as a dict; whatever it raises stops the
    fit, and so does Ctrl-C."""
    params = dict(params or {})
    if seed is not None:
        params["seed"] = int(seed)
    if arch is not None:
        params["architecture"] = arch
    full = _resolve(params, dataset.name, dataset.subset, arch)
    ids = None if train_ids is None else [str(i) for i in train_ids]
    return _core.fit_sequences(full, dataset, ids, progress)


def fit_arrays(sequences, labels, class_names, topology, params=None, arch=None, seed=None,
               progress=None, subjects=None):
    """Fits the model on your own arrays: `sequences` a list of (T, 3J) or (T, J, 3) float
    arrays in metres, `labels` their class indices into `class_names`, `topology` a Topology
    (builtin_topology or read_topology). Defaults are the paper's for a non-MSR dataset;
    `progress` is as for fit. `subjects` (one int per sequence) lets the pyramid's read-out
    choose its penalty, its cut and its paths' weight on subject-grouped folds, as it does on a
    dataset; without them it chooses on folds of single sequences (the report's
    "folds_by_sequence"), which see each held-out sequence's subject in training."""
    params = dict(params or {})
    if seed is not None:
        params["seed"] = int(seed)
    if arch is not None:
        params["architecture"] = arch
    full = _resolve(params, "generic", "all", arch)
    return _core.fit_arrays(full, topology, list(sequences), [int(x) for x in labels],
                            list(class_names), progress,
                            [] if subjects is None else [int(x) for x in subjects])


class Preprocessor(_core.Preprocessor):
    """The label-free preprocessing chain with the keys of the preprocess section (ego,
    ego_epsilon, scale, attention, dynamics_order, velocity_gain, acceleration_gain,
    standardise, canonical_side, side_margin, joint_weight_power):

        pre = hgg.Preprocessor(data.topology, attention="part", dynamics_order=1)
        pre.fit([s.frames for s in training])     # bone lengths from training sequences only
        out = pre.transform(frames)               # dict: features, kept_rows, attended, mirrored
    """

    def __init__(self, topology, **params):
        super().__init__(topology, _json.dumps(params))


class GrowingGrid(_core.GrowingGrid):
    """One growing grid over the rows of a matrix, with the keys of the layer1_gg section
    (max_neurons, epochs, learning_rate, ...; hgg train --dry-run lists them) and a seed for the
    initial weights and the order of presentation:

        g = hgg.GrowingGrid(max_neurons=100, epochs=30, seed=0)
        g.fit(x)                  # x: (rows, features); fit(x, progress=f) calls
                                  # f("grid", stats, epochs) after every epoch
        g.weights, g.shape, g.stats, g.winners(x)
    """

    def __init__(self, seed=0, **params):
        super().__init__(_json.dumps(params), int(seed))


def _params(model):
    return _json.loads(model.params_json)


Model.params = property(_params, doc="The model's parameters, as a dict of sections.")


try:  # scikit-learn is optional: hgg works without it, the estimator needs it
    from sklearn.base import BaseEstimator as _BaseEstimator
    from sklearn.base import ClassifierMixin as _ClassifierMixin
    _ESTIMATOR_BASES = (_ClassifierMixin, _BaseEstimator)
except ImportError:
    # Without scikit-learn the module still imports (a class cannot derive from object twice,
    # which is what this once tried); the estimator refuses to be made, saying what it needs.
    class _NeedsScikitLearn:
        def __new__(cls, *args, **kwargs):  # before ActionClassifier's own __init__
            raise ImportError("hgg.ActionClassifier needs scikit-learn (Debian: python3-sklearn); "
                              "the rest of hgg works without it")

    _ESTIMATOR_BASES = (_NeedsScikitLearn,)


class ActionClassifier(*_ESTIMATOR_BASES):
    """A scikit-learn classifier of skeleton sequences (docs/PYTHON.md):

        clf = hgg.ActionClassifier(topology="msr", arch="pyramid")
        clf.fit(X, y, subjects=s)      # X: list of (T, J, 3) or (T, 3J) arrays, metres;
        clf.predict(X), clf.predict_proba(X), clf.score(X, y), clf.classes_

    `y` may hold any labels (strings too); `classes_` is their sorted set, and predictions are
    labels from it. `topology` is a built-in name ("msr", "utkinect", "florence") or a
    Topology. `params` is a dict of sections as `hgg train --dry-run` prints them; set_params
    also takes one key as section__key (GridSearchCV: {"pyramid__temperature": [0.25, 0.5]}).
    `arch` is "pyramid" (the default) or "gg" / "som", the paper's architectures.
    predict_proba is the model's probabilities: for the pyramid calibrated by temperature
    scaling on the read-out's folds (grouped by `subjects` when fit has them, else folds of
    single sequences), for gg and som the plain softmax.
    Models are trained on one thread per fit when n_jobs parallelises the fits."""

    def __init__(self, topology="msr", arch="pyramid", params=None, seed=0):
        self.topology = topology
        self.arch = arch
        self.params = params
        self.seed = seed

    def set_params(self, **changes):
        nested = {k: v for k, v in changes.items() if "__" in k}
        plain = {k: v for k, v in changes.items() if "__" not in k}
        if plain:
            super().set_params(**plain)
        if nested:
            # Sections are dicts; a top-level value ("architecture", "seed") is kept as it is.
            params = {s: dict(keys) if isinstance(keys, dict) else keys
                      for s, keys in (self.params or {}).items()}
            for key, value in nested.items():
                section, name = key.split("__", 1)
                params.setdefault(section, {})[name] = value
            self.params = params
        return self

    def _topology(self):
        if isinstance(self.topology, str):
            return builtin_topology(self.topology)
        return self.topology

    def fit(self, X, y, subjects=None):
        import numpy as np
        y = np.asarray(y)
        if len(X) != len(y):
            raise ValueError(f"fit: {len(X)} sequences but {len(y)} labels")
        self.classes_ = np.unique(y)
        index = {c: i for i, c in enumerate(self.classes_.tolist())}
        labels = [index[c] for c in y.tolist()]
        self.model_, self.report_ = fit_arrays(
            [np.asarray(x, dtype=float) for x in X], labels,
            [str(c) for c in self.classes_], self._topology(), params=self.params,
            arch=self.arch, seed=self.seed, subjects=subjects)
        self.n_features_in_ = self._topology().joint_count * 3
        return self

    def _check_fitted(self):
        if not hasattr(self, "model_"):
            try:
                from sklearn.exceptions import NotFittedError as error  # a ValueError too
            except ImportError:  # pragma: no cover
                error = ValueError
            raise error("ActionClassifier: call fit first")

    def _scores(self, X, what="scores"):
        import numpy as np
        self._check_fitted()
        out = np.full((len(X), len(self.classes_)), -np.inf if what == "scores" else 0.0)
        for row, x in enumerate(X):
            p = self.model_.predict(np.asarray(x, dtype=float))
            out[row, list(self.model_.class_labels)] = getattr(p, what)
        return out

    def decision_function(self, X):
        """The model's scores per class (columns in classes_ order)."""
        return self._scores(X)

    def predict_proba(self, X):
        """The model's probabilities per class (columns in classes_ order): for the pyramid,
        softmax(scores / T) with T calibrated on the training subjects' held-out folds (pass
        `subjects` to fit, else T = 1); for gg and som the plain softmax, not calibrated."""
        return self._scores(X, "probabilities")

    def predict(self, X):
        scores = self._scores(X)
        return self.classes_[scores.argmax(axis=1)]

    def __sklearn_tags__(self):  # scikit-learn >= 1.6; older versions read _more_tags
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False
        return tags

    def _more_tags(self):
        return {"X_types": ["list"], "requires_y": True}
