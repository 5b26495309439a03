"""Builds hgg's Python module (hgg._core) with the project's CMake build, for pip install . (see
pyproject.toml). The version is the one CMakeLists.txt declares, so that hgg.__version__, the
package's metadata and `hgg --version` agree."""
import os
import re
import shutil
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = os.path.dirname(os.path.abspath(__file__))


def version():
    with open(os.path.join(ROOT, "CMakeLists.txt"), encoding="utf-8") as f:
        match = re.search(r"project\(hgg VERSION ([0-9.]+)", f.read())
    if not match:
        sys.exit("setup.py: no 'project(hgg VERSION ...)' in CMakeLists.txt")
    return match.group(1)


class CMakeBuild(build_ext):
    """Configures (unless HGG_BUILD_DIR names an existing build tree) and builds the hgg_python
    target, then puts the module where setuptools packages it."""

    def build_extension(self, ext):
        build = os.environ.get("HGG_BUILD_DIR")
        if build:
            build = os.path.abspath(build)
            if not os.path.isfile(os.path.join(build, "CMakeCache.txt")):
                sys.exit(f"setup.py: HGG_BUILD_DIR={build} is not a CMake build tree")
        else:
            build = os.path.abspath(os.path.join(self.build_temp, "cmake"))
            subprocess.check_call([
                "cmake", "-S", ROOT, "-B", build, "-DCMAKE_BUILD_TYPE=Release",
                "-DHGG_BUILD_TESTS=OFF", "-DHGG_BUILD_BENCHMARKS=OFF", "-DHGG_MPI=OFF",
                f"-DPython_EXECUTABLE={sys.executable}", f"-DPYTHON_EXECUTABLE={sys.executable}"])
        subprocess.check_call(["cmake", "--build", build, "--target", "hgg_python", "--parallel",
                               str(os.cpu_count() or 1)])
        built = [f for f in os.listdir(os.path.join(build, "python", "hgg"))
                 if f.startswith("_core") and f.endswith(".so")]
        if len(built) != 1:
            sys.exit(f"setup.py: expected one _core*.so in {build}/python/hgg, found {built}")
        target = self.get_ext_fullpath(ext.name)
        os.makedirs(os.path.dirname(target), exist_ok=True)
        shutil.copyfile(os.path.join(build, "python", "hgg", built[0]), target)


setup(version=version(), ext_modules=[Extension("hgg._core", sources=[])],
      cmdclass={"build_ext": CMakeBuild})
