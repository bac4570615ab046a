"""Builds the `gigapose` wheel from the repository (docs/PYTHON.md, "Installing").

The extension is built by the project's CMake (target _gigapose) in $GIGAPOSE_BUILD_DIR (default <repo>/build, the
folder scripts/build.sh uses, so after `bash scripts/demo.sh` only the module is compiled); the wheel holds
python/gigapose/*.py, the extension and the shipped model (gigapose/models/gigapose-lite.gpw, Model()'s default).
The extension links the Debian shared libraries (LibTorch, OpenCV, ...) of scripts/setup.sh.
"""

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
MODEL = REPO / "models" / "gigapose-lite.gpw"


def build_dir():
    path = Path(os.environ.get("GIGAPOSE_BUILD_DIR", "build"))
    return path if path.is_absolute() else REPO / path


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        folder = build_dir()
        if not (folder / "build.ninja").exists():
            subprocess.check_call(["cmake", "-S", str(REPO), "-B", str(folder), "-G", "Ninja",
                                   "-DCMAKE_BUILD_TYPE=Release", f"-DPython3_EXECUTABLE={sys.executable}"])
        jobs = os.environ.get("GIGAPOSE_JOBS", str(os.cpu_count() or 1))
        subprocess.check_call(["cmake", "--build", str(folder), "--target", "_gigapose", "-j", jobs])
        built = folder / "python" / "gigapose" / ("_gigapose" + sysconfig.get_config_var("EXT_SUFFIX"))
        if not built.exists():
            raise RuntimeError(f"{built} was not built: {folder} is configured for another Python or without "
                               "pybind11 (apt-get install pybind11-dev python3-dev; or set GIGAPOSE_BUILD_DIR to a "
                               "new folder)")
        target = Path(self.get_ext_fullpath(ext.name))
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(built, target)


class BuildPyWithModel(build_py):
    def run(self):
        super().run()
        if not MODEL.exists():
            raise RuntimeError(f"the default model {MODEL} is missing")
        models = Path(self.build_lib) / "gigapose" / "models"
        models.mkdir(parents=True, exist_ok=True)
        shutil.copy2(MODEL, models / MODEL.name)


setup(
    packages=["gigapose"],
    package_dir={"gigapose": "gigapose"},
    ext_modules=[Extension("gigapose._gigapose", sources=[])],
    cmdclass={"build_ext": CMakeBuild, "build_py": BuildPyWithModel},
    zip_safe=False,
)
