"""Example: train on Florence3D's odd subjects, predict its even ones, print the accuracy.

    PYTHONPATH=build/python python3 python/examples/train_and_predict.py [DATA_DIR]

Also run by ctest as a smoke test, with fewer epochs than the paper's (HGG_EXAMPLE_QUICK=1).
"""

import os
import sys

import hgg


def main():
    try:
        root = hgg.data_root(sys.argv[1] if len(sys.argv) > 1 else None)
    except ValueError as e:
        print(f"train_and_predict: {e}", file=sys.stderr)
        # 77: "skipped" to ctest, unless the data must be there (CI).
        sys.exit(1 if os.environ.get("HGG_REQUIRE_DATA") == "1" else 77)
    data = hgg.load_dataset("florence", data=root)
    split = hgg.make_split(data, "cs")  # subjects 1,3,5,7,9 train; 2,4,6,8,10 test
    fold = split.folds[0]
    params = {"preprocess": {"attention": "part"}}
    if os.environ.get("HGG_EXAMPLE_QUICK") == "1":
        params.update({"layer1_gg": {"epochs": 20}, "layer2_gg": {"epochs": 40}})
    model, report = hgg.fit(data, fold.train, params=params)
    print(model)
    print(f"training accuracy {report['training_correct'] / report['training_sequences']:.1%}")
    test = set(fold.test)
    hits = [model.predict(s.frames).label == s.label for s in data.sequences if s.id in test]
    print(f"test accuracy on unseen subjects {sum(hits) / len(hits):.1%} ({sum(hits)} of {len(hits)})")


if __name__ == "__main__":
    main()
