"""Tests of the hgg Python module (run by ctest with PYTHONPATH=<build>/python).

Real-data tests read MSRAction3D from $HGG_DATA (else ../shared/datasets); without it they skip,
unless HGG_REQUIRE_DATA=1 (CI), where a skip is a failure.
"""

import json
import os
import signal
import subprocess
import tempfile
import threading
import time
import unittest

import numpy as np

import hgg

# Small enough to train in about a second, large enough to learn something.
# The paper's GG with fewer epochs: most tests here look at its stages (the default
# architecture, the pyramid, has its own test below).
QUICK = {"architecture": "gg", "layer1_gg": {"epochs": 20}, "layer2_gg": {"epochs": 40},
         "labeller": {"epochs": 50}}


def _msr():
    try:
        root = hgg.data_root()
    except ValueError:
        if os.environ.get("HGG_REQUIRE_DATA") == "1":
            raise
        raise unittest.SkipTest("no data directory (set HGG_DATA)")
    return hgg.load_dataset("msr", subset="AS1", data=root)


def _predict_label(model, frames):  # at module level: a worker process must find it
    return model.predict(frames).label


class BadInput(unittest.TestCase):
    def test_unknown_parameter_is_named(self):
        topo = hgg.builtin_topology("msr")
        with self.assertRaisesRegex(ValueError, "no_such_key"):
            hgg.fit_arrays([np.zeros((5, 60))], [0], ["a"], topo,
                           params={"layer1_gg": {"no_such_key": 1}})
        with self.assertRaisesRegex(ValueError, "epochs"):
            hgg.fit_arrays([np.zeros((5, 60))], [0], ["a"], topo,
                           params={"layer1_gg": {"epochs": "many"}})

    def test_huge_coordinates_are_refused_not_fatal(self):
        # One coordinate of 1e300 once ended the interpreter (an exception inside a parallel
        # region); now it is a ValueError naming the sequence.
        topo = hgg.builtin_topology("msr")
        rng = np.random.default_rng(0)
        x = rng.random((20, 60))
        x[3, 5] = 1e300
        small = {"layer1_gg": {"epochs": 3, "max_neurons": 9},
                 "layer2_gg": {"epochs": 3, "max_neurons": 9}, "labeller": {"epochs": 2}}
        with self.assertRaisesRegex(ValueError, "training sequence 0.*too large"):
            hgg.fit_arrays([x, rng.random((20, 60))], [0, 1], ["a", "b"], topo, params=small)

    def test_deeply_nested_parameters_are_refused(self):
        # Parsed as hgg's files are, the depth first: this once overflowed the stack.
        base = hgg._core.paper_params_json("msr", "AS1", "gg")
        with self.assertRaisesRegex(ValueError, "nested more than"):
            hgg._core.apply_params_json(base, "[" * 100000)
        with self.assertRaisesRegex(ValueError, "invalid JSON"):
            hgg._core.apply_params_json(base, "{")

    def test_data_directory_is_looked_up_as_the_cli_does(self):
        with self.assertRaisesRegex(ValueError, "/nonexistent/hgg-data: no such directory"):
            hgg.data_root("/nonexistent/hgg-data")
        old = os.environ.get("HGG_DATA")
        os.environ["HGG_DATA"] = "/nonexistent/from-env"
        try:
            with self.assertRaisesRegex(ValueError, "HGG_DATA=/nonexistent/from-env"):
                hgg.data_root()
        finally:
            if old is None:
                del os.environ["HGG_DATA"]
            else:
                os.environ["HGG_DATA"] = old

    def test_unknown_dataset(self):
        with self.assertRaisesRegex(ValueError, "nope"):
            hgg.load_dataset("nope", data=tempfile.gettempdir())
        with self.assertRaisesRegex(ValueError, "no such directory"):
            hgg.load_dataset("msr", data="/no/such/dir")

    def test_broken_model_file_names_the_file(self):
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "broken.hgg")
            with open(path, "wb") as f:
                f.write(b"HGGMODEL" + b"\0" * 40)
            with self.assertRaisesRegex(hgg.DataError, "broken.hgg"):
                hgg.load_model(path)
            with self.assertRaises(ValueError):  # DataError is a ValueError
                hgg.load_model(path)

    def test_arrays_of_the_wrong_shape_or_values(self):
        topo = hgg.builtin_topology("msr")
        good = np.zeros((5, 60))
        with self.assertRaisesRegex(ValueError, r"\(T, 60\).*got \(5, 59\)"):
            hgg.fit_arrays([np.zeros((5, 59))], [0], ["a"], topo)
        with self.assertRaisesRegex(ValueError, "non-finite"):
            bad = good.copy()
            bad[2, 7] = np.nan
            hgg.fit_arrays([bad], [0], ["a"], topo)
        with self.assertRaisesRegex(ValueError, "label 3"):
            hgg.fit_arrays([good], [3], ["a"], topo)
        with self.assertRaisesRegex(ValueError, "2 sequences but 1 labels"):
            hgg.fit_arrays([good, good], [0], ["a"], topo)


class OneGrowingGrid(unittest.TestCase):
    def setUp(self):
        rng = np.random.default_rng(0)
        centres = np.array([[0.1, 0.1, 0.1], [0.9, 0.1, 0.5], [0.5, 0.9, 0.9]])
        self.x = np.concatenate([c + 0.02 * rng.standard_normal((200, 3)) for c in centres])
        self.centres = centres

    def test_grows_within_gamma_and_separates_clusters(self):
        g = hgg.GrowingGrid(max_neurons=40, epochs=20, seed=1)
        g.fit(self.x)
        rows, cols = g.shape
        self.assertLessEqual(rows * cols, 40)
        self.assertGreater(rows * cols, 4)  # it grew from 2x2
        self.assertEqual(g.weights.shape, (rows, cols, 3))
        self.assertEqual(len(g.stats), 20)
        # Three well-separated clusters have three different winners, each near its centre.
        w = g.winners(self.centres)
        self.assertEqual(len(set(w.tolist())), 3)
        flat = g.weights.reshape(-1, 3)
        self.assertLess(np.abs(flat[w] - self.centres).max(), 0.1)
        self.assertLess(g.stats[-1]["quantisation_error"], g.stats[0]["quantisation_error"])
        # Every winner is the nearest neuron (float32 distances, as the library computes them).
        x = self.x[::7].astype(np.float32)
        d = ((x[:, None, :] - flat[None, :, :]) ** 2).sum(axis=2)
        np.testing.assert_array_equal(g.winners(x), d.argmin(axis=1))

    def test_progress(self):
        g = hgg.GrowingGrid(max_neurons=20, epochs=4)
        seen = []
        g.fit(self.x, progress=lambda name, stats, total: seen.append((name, stats["epoch"], total)))
        self.assertEqual(seen, [("grid", e, 4) for e in range(1, 5)])

    def test_same_seed_same_grid(self):
        a, b, c = (hgg.GrowingGrid(max_neurons=30, epochs=5, seed=s) for s in (3, 3, 4))
        for g in (a, b, c):
            g.fit(self.x)
        np.testing.assert_array_equal(a.weights, b.weights)
        self.assertFalse(np.array_equal(a.weights, c.weights) and a.shape == c.shape)

    def test_pickles_before_and_after_a_fit(self):
        import pickle
        g = hgg.GrowingGrid(max_neurons=30, epochs=6, seed=5)
        fresh = pickle.loads(pickle.dumps(g))
        self.assertIsInstance(fresh, hgg.GrowingGrid)
        with self.assertRaisesRegex(ValueError, "fit first"):
            fresh.weights
        g.fit(self.x)
        copy = pickle.loads(pickle.dumps(g))
        self.assertEqual(copy.shape, g.shape)
        np.testing.assert_array_equal(copy.weights, g.weights)
        self.assertEqual(copy.stats, g.stats)
        self.assertEqual(copy.growth_epochs, g.growth_epochs)
        np.testing.assert_array_equal(copy.winners(self.x), g.winners(self.x))
        # The unfitted copy keeps its parameters and seed: its fit is the original's.
        fresh.fit(self.x)
        np.testing.assert_array_equal(fresh.weights, g.weights)
        with self.assertRaisesRegex(ValueError, "pickled hgg.GrowingGrid"):
            hgg.GrowingGrid.__new__(hgg.GrowingGrid).__setstate__(("{}", 0, True, (2, 2, 3, b"x"),
                                                                 [], [], 0))

    def test_bad_parameters_and_inputs(self):
        with self.assertRaisesRegex(ValueError, "no_such_key"):
            hgg.GrowingGrid(no_such_key=1)
        with self.assertRaisesRegex(ValueError, "max_neurons"):
            hgg.GrowingGrid(max_neurons=-3)
        g = hgg.GrowingGrid(epochs=2)
        with self.assertRaisesRegex(ValueError, "fit first"):
            g.weights
        with self.assertRaisesRegex(ValueError, "non-finite"):
            g.fit(np.array([[0.0, np.inf]]))
        g.fit(self.x)
        with self.assertRaisesRegex(ValueError, r"\(rows, 3\)"):
            g.winners(np.zeros((2, 4)))


class RealData(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.data = _msr()
        cls.split = hgg.make_split(cls.data, "cs", 0)
        fold = cls.split.folds[0]
        cls.model, cls.report = hgg.fit(cls.data, fold.train, params=QUICK, seed=0)
        test = set(fold.test)
        cls.test = [s for s in cls.data.sequences if s.id in test]

    def test_dataset(self):
        self.assertEqual(self.data.name, "msr")
        self.assertEqual(self.data.subset, "AS1")
        self.assertEqual(len(self.data.class_names), 20)
        labels = {s.label for s in self.data.sequences}
        self.assertEqual(len(labels), 8)  # AS1: eight actions
        s = self.data.sequences[0]
        self.assertEqual(s.frames.shape[1], 60)
        self.assertFalse(s.frames.flags.writeable)
        with self.assertRaises(ValueError):
            s.frames[0, 0] = 1.0
        # Cross-subject: odd subjects train, even ones test, and nothing is on both sides.
        fold = self.split.folds[0]
        by_id = {s.id: s for s in self.data.sequences}
        self.assertTrue(all(by_id[i].subject % 2 == 1 for i in fold.train))
        self.assertTrue(all(by_id[i].subject % 2 == 0 for i in fold.test))

    def test_unknown_subset(self):
        with self.assertRaisesRegex(ValueError, "P9"):
            hgg.load_dataset("msr", subset="P9", data=hgg.data_root())

    def test_progress_and_stopping(self):
        seen = []
        hgg.fit(self.data, self.split.folds[0].train[:20], params=QUICK,
                progress=lambda layer, stats, total: seen.append((layer, stats["epoch"], total)))
        self.assertEqual(seen, [("layer1", e, 20) for e in range(1, 21)]
                         + [("layer2", e, 40) for e in range(1, 41)])

        class Stop(Exception):
            pass

        def stop_at_three(layer, stats, total):
            if stats["epoch"] == 3:
                raise Stop()
        with self.assertRaises(Stop):
            hgg.fit(self.data, self.split.folds[0].train, params=QUICK, progress=stop_at_three)

    def test_ctrl_c_stops_a_fit(self):
        # A fit of several seconds, interrupted after half a second: KeyboardInterrupt, soon.
        previous = signal.signal(signal.SIGINT, signal.default_int_handler)
        timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
        start = time.monotonic()
        try:
            timer.start()
            with self.assertRaises(KeyboardInterrupt):
                hgg.fit(self.data, self.split.folds[0].train, arch="som",
                        params={"layer1_som": {"epochs": 400}})
        finally:
            timer.cancel()
            signal.signal(signal.SIGINT, previous)
        self.assertLess(time.monotonic() - start, 3.0)

    def test_the_models_stages(self):
        s = self.test[0]
        feats = self.model.features(s.frames)
        self.assertEqual(feats["features"].shape[1], 60)  # no attention: 20 joints x 3
        self.assertEqual(len(feats["kept_rows"]), feats["features"].shape[0])
        self.assertIsNone(feats["attended"])
        w = self.model.layer1_winners(s.frames)
        self.assertEqual(w.shape, (feats["features"].shape[0], 2))
        rows, cols, _ = self.model.layer_shape(1)
        self.assertTrue(((w[:, 0] >= 0) & (w[:, 0] < rows) & (w[:, 1] >= 0) & (w[:, 1] < cols)).all())
        p = self.model.pattern(s.frames)
        self.assertEqual(p.shape, (2 * self.model.k_max,))
        a = self.model.layer2_activity(p)
        self.assertEqual(a.shape, (self.model.layer_shape(2)[0] * self.model.layer_shape(2)[1],))
        self.assertEqual(a.max(), 1.0)
        self.assertTrue((a > 0).all())
        # Layer 1's winners are the nearest neurons to the features (float32, as the library).
        f = feats["features"].astype(np.float32)
        w1 = self.model.layer_weights(1)
        d = ((f[:, None, :] - w1[None, :, :]) ** 2).sum(axis=2)
        np.testing.assert_array_equal(w[:, 0] * cols + w[:, 1], d.argmin(axis=1))

    def test_preprocessor_is_the_models(self):
        # Fitted on the same training sequences with the same parameters, the chain on its own
        # gives the model's features bit for bit.
        fold = set(self.split.folds[0].train)
        pre = hgg.Preprocessor(self.data.topology, **self.model.params["preprocess"])
        with self.assertRaisesRegex(ValueError, "fit first"):
            pre.transform(self.test[0].frames)
        pre.fit([s.frames for s in self.data.sequences if s.id in fold])
        self.assertEqual(len(pre.stats["bone_lengths"]), 20)
        for s in self.test[:5]:
            np.testing.assert_array_equal(pre.transform(s.frames)["features"],
                                          self.model.features(s.frames)["features"])
        part = hgg.Preprocessor(self.data.topology, attention="part", dynamics_order=1)
        part.fit([s.frames for s in self.data.sequences if s.id in fold])
        out = part.transform(self.test[0].frames)
        self.assertEqual(part.feature_count, 24)  # 4 joints x 3, positions and velocities
        self.assertEqual(out["features"].shape[1], 24)
        self.assertIn(out["attended"], ("left_arm", "right_arm", "left_leg", "right_leg"))
        with self.assertRaisesRegex(ValueError, "no_such_key"):
            hgg.Preprocessor(self.data.topology, no_such_key=1)

    def test_the_heading_frame(self):
        # The baselines' frame: hips' midpoint at the origin, turned about the vertical (learned
        # without labels and snapped to the sensor's +y), one size per sequence.
        fold = set(self.split.folds[0].train)
        train = [s.frames for s in self.data.sequences if s.id in fold]
        pre = hgg.Preprocessor(self.data.topology, frame="heading", scale="body")
        pre.fit(train)
        self.assertEqual(pre.stats["vertical"], [0.0, 1.0, 0.0])
        self.assertEqual(pre.stats["bone_lengths"], [])
        f = pre.transform(self.test[0].frames)["features"].reshape(-1, 20, 3)
        topo = self.data.topology
        self.assertIsNone(topo.vertical)
        self.assertEqual(topo.joint_names[topo.neck], "neck")
        hips = f[:, topo.left_hip, :] + f[:, topo.right_hip, :]
        np.testing.assert_allclose(hips, 0, atol=1e-12)
        right = f[:, topo.right_hip, :]
        self.assertTrue((right[:, 0] > 0).all())
        np.testing.assert_allclose(right[:, 2], 0, atol=1e-12)
        with self.assertRaisesRegex(ValueError, "torso"):
            hgg.Preprocessor(topo, frame="torso")
        # The canonical side: a sequence and its mirror image come out alike, one of them
        # mirrored (with a margin of 0 every sequence that moves has a side).
        side = hgg.Preprocessor(topo, frame="heading", scale="body", canonical_side=True,
                                side_margin=0.0)
        side.fit(train)
        frames = self.test[0].frames.reshape(-1, 20, 3)
        pairs = [(topo.joint_names.index(n), topo.joint_names.index(n.replace("left", "right")))
                 for n in topo.joint_names if "left" in n]
        mirror = frames.copy()
        mirror[:, :, 0] = -mirror[:, :, 0]  # the sensor's +y is the vertical: reflect x
        for a, b in pairs:
            mirror[:, [a, b], :] = mirror[:, [b, a], :]
        one, two = side.transform(frames.reshape(len(frames), -1)), side.transform(
            mirror.reshape(len(frames), -1))
        self.assertNotEqual(one["mirrored"], two["mirrored"])
        np.testing.assert_allclose(one["features"], two["features"], atol=1e-9)
        self.assertFalse(pre.transform(self.test[0].frames)["mirrored"])
        with self.assertRaisesRegex(ValueError, "side_margin"):
            hgg.Preprocessor(topo, canonical_side=True, side_margin=1.5)
        # A model on the heading frame keeps its vertical through save and load.
        params = dict(QUICK, preprocess={"frame": "heading", "scale": "body"})
        model, _ = hgg.fit(self.data, sorted(fold), params=params, seed=0)
        self.assertEqual(model.params["preprocess"]["frame"], "heading")
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "h.hgg")
            model.save(path)
            again = hgg.load_model(path)
        for s in self.test[:5]:
            np.testing.assert_array_equal(model.predict(s.frames).scores,
                                          again.predict(s.frames).scores)

    def test_training_ids_are_checked(self):
        with self.assertRaisesRegex(ValueError, "no training sequences"):
            hgg.fit(self.data, [], params=QUICK)
        with self.assertRaisesRegex(ValueError, "a99_s99_e99"):
            hgg.fit(self.data, ["a99_s99_e99"], params=QUICK)

    def test_report_and_params(self):
        self.assertEqual(len(self.report["layer1"]["epochs"]), 20)
        self.assertEqual(len(self.report["layer2"]["epochs"]), 40)
        self.assertEqual(self.report["training_sequences"], len(self.split.folds[0].train))
        # The statistics are the library's (the same keys as hgg train --log writes).
        first = self.report["layer1"]["epochs"][0]
        for key in ("epoch", "rows", "cols", "neurons", "growing", "max_local_counter",
                    "quantisation_error", "topographic_error", "learning_rate", "radius",
                    "seconds"):
            self.assertIn(key, first)
        self.assertEqual(first["neurons"], first["rows"] * first["cols"])
        self.assertGreater(first["max_local_counter"], 0)
        self.assertTrue(self.report["layer1"]["insertions"])
        p = self.model.params
        self.assertEqual(p["layer1_gg"]["epochs"], 20)
        self.assertEqual(p["layer2_gg"]["epochs"], 40)
        # Keys not given keep the paper's values.
        paper = hgg.default_params(self.data, arch="gg")
        self.assertEqual(p["layer1_gg"]["max_neurons"], paper["layer1_gg"]["max_neurons"])

    def test_accuracy_floor_on_unseen_subjects(self):
        # Eight classes: chance is 12.5 %. Measured with these settings at seed 0: 47.2 % (50 of
        # 106); seeds 1-3 gave 43.4, 42.5 and 34.0 %. A broken pipeline falls to chance.
        correct = sum(self.model.predict(s.frames).label == s.label for s in self.test)
        self.assertGreaterEqual(correct / len(self.test), 0.30)

    def test_the_pyramid_without_subjects_chooses_on_folds_of_sequences(self):
        # Arrays without subjects: each sequence its own group (the model of subjects 0..n-1,
        # bit for bit), and the report says so; with the dataset's subjects it does not.
        fold = self.split.folds[0]
        by_id = {s.id: s for s in self.data.sequences}
        train = [by_id[i] for i in fold.train]
        seqs = [np.array(s.frames) for s in train]
        labels = [s.label for s in train]
        small = {"pyramid": {"ensemble": 1}, "pyramid_map": {"max_neurons": 40, "epochs": 10},
                 "motion_map": {"max_neurons": 30, "epochs": 10}}
        fits = {}
        for name, subjects in (("none", None), ("own", list(range(len(train)))),
                               ("dataset", [s.subject for s in train])):
            fits[name] = hgg.fit_arrays(seqs, labels, self.data.class_names, self.data.topology,
                                        params=small, seed=0, subjects=subjects)
        self.assertTrue(fits["none"][1]["folds_by_sequence"])
        self.assertFalse(fits["own"][1]["folds_by_sequence"])
        self.assertFalse(fits["dataset"][1]["folds_by_sequence"])
        for s in self.test[:5]:
            np.testing.assert_array_equal(fits["none"][0].predict(s.frames).scores,
                                          fits["own"][0].predict(s.frames).scores)
        self.assertEqual(fits["none"][0].params["pyramid"]["levels"],
                         fits["own"][0].params["pyramid"]["levels"])

    def test_the_pyramid_architecture(self):
        # The same AS1 cross-subject fold. Measured at seed 0: 79.2 % (84 of 106; 75.5 % without
        # the motion map, the paper's GG with the quick settings above 47 %); the read-out chose
        # its C on the training subjects.
        fold = self.split.folds[0]
        # The default architecture, of hgg.fit, default_params and the estimator alike.
        self.assertEqual(hgg.default_params(self.data)["architecture"], "pyramid")
        self.assertEqual(hgg.ActionClassifier().get_params()["arch"], "pyramid")
        model, report = hgg.fit(self.data, fold.train, seed=0)
        self.assertEqual(model.params["architecture"], "pyramid")
        self.assertEqual(model.architecture, "pyramid")
        correct = sum(model.predict(s.frames).label == s.label for s in self.test)
        self.assertGreaterEqual(correct / len(self.test), 0.65)
        v = model.pyramid_pattern(self.test[0].frames)
        postures, motions = model.layer_weights(1).shape[0], model.motion_weights.shape[0]
        self.assertGreater(motions, 0)  # the motion map is on by default
        self.assertGreater(model.motion_temperature, 0)
        self.assertEqual(model.motion_weights.shape[1], model.layer_weights(1).shape[1])
        # No hand map on AS1 by default: its training subjects lead with one side
        # (pyramid.hand_map_share), so no rows, no tau.
        self.assertEqual(model.hand_weights.shape[0], 0)
        self.assertEqual(model.hand_temperature, 0)
        self.assertEqual(json.loads(model.params_json)["pyramid"]["hand_map"], 0)
        self.assertEqual(hgg.default_params(self.data)["pyramid"]["hand_map"], 400)
        # Nor mirror images, behind the same gate: off in the model, on in the defaults.
        self.assertFalse(json.loads(model.params_json)["pyramid"]["mirror"])
        self.assertTrue(hgg.default_params(self.data)["pyramid"]["mirror"])
        # The read-out kept 1, 2 or 3 levels of the pyramid (1, 3 or 7 segments).
        levels = json.loads(model.params_json)["pyramid"]["levels"]
        self.assertIn(levels, (1, 2, 3))
        segments = 2 ** levels - 1
        # Max pooling is on by default, the time moments off (pyramid-select-order-seeds): each
        # segment gives its mean activities, then their maxima.
        self.assertTrue(json.loads(model.params_json)["pyramid"]["pool_max"])
        self.assertFalse(json.loads(model.params_json)["pyramid"]["pool_time"])
        self.assertEqual(v.shape, (segments * 2 * (postures + motions),))
        # Posture pyramid, then motion pyramid: each segment's means sum to 1 and no maximum is
        # below its mean.
        for part, n in ((v[:segments * 2 * postures], postures),
                        (v[segments * 2 * postures:], motions)):
            blocks = part.reshape(segments, 2, n)
            means, maxima = blocks[:, 0], blocks[:, 1]
            np.testing.assert_allclose(means.sum(axis=1), np.ones(segments), rtol=1e-9)
            self.assertTrue(np.all(maxima >= means - 1e-12))
            self.assertTrue(np.all(maxima <= 1))
        with self.assertRaisesRegex(ValueError, "no ordered vectors"):
            model.pattern(self.test[0].frames)
        with self.assertRaisesRegex(ValueError, "only a pyramid model"):
            self.model.pyramid_pattern(self.test[0].frames)
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "p.hgg")
            model.save(path)
            again = hgg.load_model(path)
        for s in self.test[:10]:
            np.testing.assert_array_equal(model.predict(s.frames).scores,
                                          again.predict(s.frames).scores)

    def test_save_load_predicts_the_same(self):
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "m.hgg")
            self.model.save(path)
            again = hgg.load_model(path)
        for s in self.test[:10]:
            a, b = self.model.predict(s.frames), again.predict(s.frames)
            self.assertEqual(a.label, b.label)
            np.testing.assert_array_equal(a.scores, b.scores)
        np.testing.assert_array_equal(self.model.layer_weights(1), again.layer_weights(1))

    def test_joint_major_frames_predict_the_same(self):
        s = self.test[0]
        a = self.model.predict(s.frames)
        b = self.model.predict(np.asarray(s.frames).reshape(-1, 20, 3))
        np.testing.assert_array_equal(a.scores, b.scores)

    def test_arrays_give_the_datasets_model(self):
        # The same sequences as arrays, with the same parameters: the same model, bit for bit.
        fold = self.split.folds[0]
        by_id = {s.id: s for s in self.data.sequences}
        seqs = [np.array(by_id[i].frames) for i in fold.train]
        labels = [by_id[i].label for i in fold.train]
        m, _ = hgg.fit_arrays(seqs, labels, self.data.class_names, self.data.topology,
                              params=QUICK, seed=0)
        np.testing.assert_array_equal(m.layer_weights(1), self.model.layer_weights(1))
        np.testing.assert_array_equal(m.layer_weights(2), self.model.layer_weights(2))

    def test_everything_pickles_and_a_model_predicts_in_another_process(self):
        import pickle
        from concurrent.futures import ProcessPoolExecutor
        data = pickle.loads(pickle.dumps(self.data))
        self.assertEqual((data.name, data.subset, data.class_names, len(data)),
                         (self.data.name, self.data.subset, self.data.class_names, len(self.data)))
        self.assertEqual(data.topology.json, self.data.topology.json)
        self.assertEqual(len(data.drops), len(self.data.drops))
        for a, b in zip(data.sequences, self.data.sequences):
            self.assertEqual((a.id, a.label, a.subject, a.repetition), (b.id, b.label, b.subject,
                                                                         b.repetition))
            np.testing.assert_array_equal(a.frames, b.frames)
        split = pickle.loads(pickle.dumps(self.split))
        self.assertEqual([f.test for f in split.folds], [f.test for f in self.split.folds])
        self.assertEqual((split.protocol, split.seed), (self.split.protocol, self.split.seed))
        model = pickle.loads(pickle.dumps(self.model))
        np.testing.assert_array_equal(model.layer_weights(2), self.model.layer_weights(2))
        frames = [np.array(s.frames) for s in self.test[:4]]
        here = [self.model.predict(f) for f in frames]
        prediction = pickle.loads(pickle.dumps(here[0]))
        self.assertEqual((prediction.label, prediction.name), (here[0].label, here[0].name))
        np.testing.assert_array_equal(prediction.scores, here[0].scores)
        # What joblib's n_jobs > 1 does: the model travels to worker processes by pickle.
        with ProcessPoolExecutor(2) as pool:
            there = list(pool.map(_predict_label, [self.model] * len(frames), frames))
        self.assertEqual(there, [p.label for p in here])

    def test_the_stream_recogniser_agrees_with_hgg_stream(self):
        # A pyramid model (the default, quick maps), and a stream of five test sequences one
        # after another, with a NaN frame in it: the Python class and `hgg stream` decide every
        # frame alike, and push() frame by frame gives what push_many() does.
        fold = self.split.folds[0]
        quick = {"pyramid_map": {"max_neurons": 40, "epochs": 8},
                 "motion_map": {"max_neurons": 30, "epochs": 8}}
        model, _ = hgg.fit(self.data, fold.train, params=quick, seed=0)
        frames = np.concatenate([s.frames for s in self.test[:5]])
        frames[17] = np.nan
        r = hgg.StreamRecogniser(model)
        self.assertEqual(len(r.windows), 3)
        many = r.push_many(frames) + r.finish()
        segments = r.take_segments()
        self.assertEqual([d.frame for d in many], list(range(len(frames))))
        self.assertTrue(many[17].dropped)
        one = []
        for f in frames:
            one += r.push(f.reshape(20, 3))
        one += r.finish()
        self.assertEqual([(d.name, d.score) for d in one], [(d.name, d.score) for d in many])
        with self.assertRaisesRegex(ValueError, "60"):
            r.push(np.zeros(57))
        with self.assertRaisesRegex(ValueError, "pyramid"):
            hgg.StreamRecogniser(self.model)  # a gg model classifies whole sequences only
        with self.assertRaisesRegex(ValueError, "none_weight"):
            hgg.StreamRecogniser(model, none_weight=-1.0)
        self.assertEqual(hgg.StreamRecogniser(model, none_weight=0.5).push_many(frames[:40])[0].frame, 0)
        cli = os.environ.get("HGG_CLI")
        if not cli:
            self.skipTest("HGG_CLI not set")
        with tempfile.TemporaryDirectory() as d:
            model.save(os.path.join(d, "m.hgg"))
            with open(os.path.join(d, "s.txt"), "w") as out:
                for f in frames:
                    out.write(" ".join(repr(float(v)) for v in f) + "\n")
            got = subprocess.run([cli, "stream", "--model", os.path.join(d, "m.hgg"),
                                  os.path.join(d, "s.txt")], check=True, capture_output=True,
                                 text=True).stdout
        lines = [json.loads(line) for line in got.splitlines()]
        decided = [j for j in lines if j["type"] == "frame"]
        closed = [j for j in lines if j["type"] == "segment"]
        self.assertEqual([(j["label"], j["score"]) for j in decided],
                         [(d.name, d.score) for d in many])
        self.assertEqual([(j["start"], j["end"], j["label"]) for j in closed],
                         [(s.start, s.end, s.name) for s in segments])

    def test_the_cli_trains_the_same_model(self):
        cli = os.environ.get("HGG_CLI")
        if not cli:
            self.skipTest("HGG_CLI not set")
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "cli.hgg")
            sets = ["--arch", QUICK["architecture"]]
            for section, keys in QUICK.items():
                if isinstance(keys, dict):
                    sets += [f"--set={section}.{k}={v}" for k, v in keys.items()]
            subprocess.run([cli, "train", "--dataset", "msr", "--subset", "AS1", "--protocol",
                            "cs", "--seed", "0", "--data", hgg.data_root(), "-q", "-o", path]
                           + sets, check=True, stdout=subprocess.DEVNULL)
            cli_model = hgg.load_model(path)
        np.testing.assert_array_equal(cli_model.layer_weights(1), self.model.layer_weights(1))
        np.testing.assert_array_equal(cli_model.layer_weights(2), self.model.layer_weights(2))
        self.assertEqual(cli_model.params, self.model.params)

    def test_the_version_is_the_clis(self):
        self.assertRegex(hgg.__version__, r"^\d+\.\d+\.\d+$")
        cli = os.environ.get("HGG_CLI")
        if not cli:
            self.skipTest("HGG_CLI not set")
        out = subprocess.run([cli, "--version"], check=True, capture_output=True, text=True)
        self.assertEqual(out.stdout.strip(), "hgg " + hgg.__version__)


class CliExperiment(unittest.TestCase):
    """The CLI's experiment harness as a user meets it: Ctrl-C, the report of what was left,
    --resume (issue 16, item 6)."""

    def test_ctrl_c_says_what_finished_and_resume_completes(self):
        cli = os.environ.get("HGG_CLI")
        if not cli:
            self.skipTest("HGG_CLI not set")
        data = hgg.data_root()
        spec = {"name": "interrupt", "description": "Ctrl-C during a run",
                "methods": ["gg", "dtw-1nn"],
                "set": {"gg": ["layer1_gg.epochs=40", "layer2_gg.epochs=40",
                               "labeller.epochs=30"]},
                "conditions": [{"label": "f", "dataset": "florence", "protocol": "loso",
                                "folds": 3}]}
        with tempfile.TemporaryDirectory() as d:
            path, out = os.path.join(d, "interrupt.json"), os.path.join(d, "results")
            with open(path, "w") as f:
                json.dump(spec, f)
            run = [cli, "experiment", path, "-o", out, "--jobs", "1", "--data", data]
            p = subprocess.Popen(run, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            first = p.stderr.readline()  # the first GG job's line: the second is running
            self.assertTrue(first.startswith("[1/6] f gg"), first)
            self.assertIn("elapsed", first)
            p.send_signal(signal.SIGINT)
            _, rest = p.communicate(timeout=120)
            self.assertEqual(p.returncode, 128 + signal.SIGINT, rest)
            self.assertIn("interrupted after 1 finished jobs", rest)
            self.assertIn(f"hgg experiment {path} -o {out} --resume --jobs 1", rest)
            # The report of the finished run alone says so, on stderr and in the page.
            r = subprocess.run([cli, "report", out], capture_output=True, text=True)
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertIn("unfinished experiment", r.stderr)
            with open(os.path.join(out, "report.html")) as f:
                self.assertIn("Unfinished experiment", f.read())
            r = subprocess.run(run + ["--resume"], capture_output=True, text=True)
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertIn("6 jobs (1 already done)", r.stdout)
            r = subprocess.run([cli, "report", out], capture_output=True, text=True)
            self.assertNotIn("unfinished", r.stderr)
            with open(os.path.join(out, "report.html")) as f:
                self.assertNotIn("Unfinished experiment", f.read())


class WithoutScikitLearn(unittest.TestCase):
    """scikit-learn is optional: without it hgg imports and trains, and only the estimator
    refuses, saying what it needs (it once failed at import: a class derived from object
    twice)."""

    def test_hgg_imports_and_the_estimator_names_what_it_needs(self):
        import sys
        script = "\n".join([
            "import sys",
            "sys.modules['sklearn'] = None  # import sklearn now raises ImportError",
            "import hgg",
            "assert 'florence' in hgg.dataset_names(), hgg.dataset_names()",
            "assert hgg.default_params('florence')['architecture'] == 'pyramid'",
            "try:",
            "    hgg.ActionClassifier()",
            "except ImportError as e:",
            "    print(e)",
            "else:",
            "    raise SystemExit('ActionClassifier was made without scikit-learn')",
        ])
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
        r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)
        self.assertEqual(r.returncode, 0, r.stderr + r.stdout)
        self.assertIn("python3-sklearn", r.stdout)


class Estimator(unittest.TestCase):
    """hgg.ActionClassifier: scikit-learn's conventions, on real data (issue 16, item 4)."""

    @classmethod
    def setUpClass(cls):
        try:
            import sklearn  # noqa: F401
        except ImportError:
            if os.environ.get("HGG_REQUIRE_DATA") == "1":
                raise
            raise unittest.SkipTest("scikit-learn is not installed (python3-sklearn)")
        _msr()  # skips without data

    def test_the_estimator_example_in_python_md_runs(self):
        here = os.path.dirname(os.path.abspath(__file__))
        with open(os.path.join(here, "..", "..", "docs", "PYTHON.md")) as f:
            doc = f.read()
        block = doc.split("<!-- estimator example -->\n```python\n", 1)[1].split("```", 1)[0]
        scope = {}
        exec(compile(block, "docs/PYTHON.md", "exec"), scope)
        self.assertGreater(scope["scores"].mean(), 0.5)  # chance is 1 in 9
        self.assertIn(scope["search"].best_params_["pyramid_map__max_neurons"], (30, 60))

    def test_conventions(self):
        import pickle
        from sklearn.base import clone
        from sklearn.utils import estimator_checks as ec
        clf = hgg.ActionClassifier(topology="florence", arch="pyramid", params=QUICK)
        for check in (ec.check_parameters_default_constructible,
                      ec.check_no_attributes_set_in_init, ec.check_get_params_invariance,
                      ec.check_set_params):
            check("ActionClassifier", clf)
        self.assertEqual(clone(clf).get_params(), clf.get_params())
        clf.set_params(layer1_gg__epochs=7, seed=3)
        self.assertEqual(clf.params["layer1_gg"], {"epochs": 7})
        self.assertEqual(clf.params["layer2_gg"], QUICK["layer2_gg"])
        self.assertEqual(clf.seed, 3)
        data = hgg.load_dataset("florence")
        X = [np.array(s.frames) for s in data.sequences if s.subject <= 4]
        y = [data.class_names[s.label] for s in data.sequences if s.subject <= 4]
        clf = hgg.ActionClassifier(topology="florence", arch="gg", params=QUICK).fit(X, y)
        self.assertEqual(list(clf.classes_), sorted(set(y)))
        p = clf.predict_proba(X[:5])
        self.assertEqual(p.shape, (5, len(clf.classes_)))
        np.testing.assert_allclose(p.sum(axis=1), 1.0)
        self.assertTrue((p >= 0).all())
        self.assertEqual(list(clf.predict(X[:5])), list(clf.classes_[p.argmax(axis=1)]))
        self.assertGreater(clf.score(X, y), 0.3)  # its own training sequences
        again = pickle.loads(pickle.dumps(clf))
        np.testing.assert_array_equal(again.predict_proba(X[:5]), p)
        with self.assertRaises(ValueError):
            hgg.ActionClassifier().predict(X[:1])  # not fitted


if __name__ == "__main__":
    unittest.main()
