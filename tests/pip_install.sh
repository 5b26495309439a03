#!/usr/bin/env bash
# pip install . as PYTHON.md says, offline: a virtual environment over Debian's packages
# (numpy, setuptools), pip with no build isolation and no index, reusing this build tree
# (HGG_BUILD_DIR) rather than compiling the library again. Then the installed package is imported
# from outside the source tree and must be the one pip put into the environment, at the version
# CMakeLists.txt declares.
set -euo pipefail
source_dir=$1 build_dir=$2
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
if ! /usr/bin/python3 -m venv --system-site-packages "$scratch/env" >/dev/null 2>&1; then
  echo "python3 -m venv is unavailable (Debian: python3-venv)"
  [ "${HGG_REQUIRE_DATA:-}" = 1 ] && exit 1  # CI installs it
  exit 77
fi
HGG_BUILD_DIR=$build_dir "$scratch/env/bin/pip" install --no-build-isolation --no-index \
  --no-deps --quiet "$source_dir"
expected=$(sed -n 's/^project(hgg VERSION \([0-9.]*\).*/\1/p' "$source_dir/CMakeLists.txt")
cd "$scratch"
"$scratch/env/bin/python" - "$scratch" "$expected" <<'PY'
import sys, hgg
scratch, expected = sys.argv[1], sys.argv[2]
assert hgg.__file__.startswith(scratch + "/env/"), hgg.__file__
assert hgg.__version__ == expected, (hgg.__version__, expected)
from importlib.metadata import version
assert version("hgg") == expected, version("hgg")
g = hgg.GrowingGrid(max_neurons=9, epochs=2)
import numpy as np
g.fit(np.random.default_rng(0).random((50, 3)))
assert g.weights.shape[2] == 3
print("pip-installed hgg", hgg.__version__, "from", hgg.__file__)
PY
