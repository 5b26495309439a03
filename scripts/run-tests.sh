#!/usr/bin/env bash
# Installs dependencies, builds, and runs the whole test suite. Exit status is ctest's.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/build.sh
# In CI the real-data tests must run, not skip.
[ "${CI:-}" = true ] && export HGG_REQUIRE_DATA=1
ctest --test-dir build --output-on-failure --parallel "$(nproc)"
