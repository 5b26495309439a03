#!/usr/bin/env bash
# Installs every build and test dependency of hgg from Debian packages. Idempotent: prints
# nothing and changes nothing when all are present. With --fuzz, also what the libFuzzer targets
# need (scripts/fuzz.sh): clang 14 with its libFuzzer and sanitizer runtimes, and LLVM's OpenMP.
set -euo pipefail

packages=(
  cmake ninja-build g++ pkg-config
  libeigen3-dev libfmt-dev nlohmann-json3-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  pybind11-dev python3-dev python3-numpy  # the Python module and its tests
  python3-venv python3-pip python3-setuptools  # pip install . (pyproject.toml), offline
  python3-sklearn  # hgg.ActionClassifier's tests (scikit-learn's conventions)
  chromium  # the report test renders report.html headless
  libopenmpi-dev openmpi-bin  # hgg experiment under mpirun (HGG_MPI; tests/mpi_experiment.py)
)
if [ "${1:-}" = --fuzz ]; then
  packages+=(clang-14 libclang-rt-14-dev libomp-14-dev)
elif [ $# -gt 0 ]; then
  echo "install-deps: unknown option $1 (only --fuzz)" >&2
  exit 2
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "install-deps: installing ${missing[*]}" >&2
sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "install-deps: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  sudo_cmd=(sudo)
fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
