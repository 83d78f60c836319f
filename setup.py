"""Builds the optional compiled kernel ``tdbs._kernel`` (tdbs/_kernel.cpp); everything else is
configured in pyproject.toml.

The kernel is header-only C++ on Pinocchio, Eigen and pybind11, whose headers the build
environment gets from PyPI (pyproject.toml [build-system]): Pinocchio's and Boost's from the
``pin`` wheel's cmeel prefix, Eigen's from ``cmeel-eigen``. It links no Pinocchio library, so
it does not depend on the runtime Pinocchio's version. Without a C++17 compiler the build
skips it (``optional=True``) and tdbs runs its pure-Python loop, with the same results
(docs/performance.md).
"""

import hashlib
import os
import shutil
import site
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.join("tdbs", "_kernel.cpp")


def _cmeel_includes() -> list[str]:
    roots = [*sys.path, *site.getsitepackages(), site.getusersitepackages()]
    found = []
    for root in roots:
        include = os.path.join(root, "cmeel.prefix", "include")
        for path in (include, os.path.join(include, "eigen3")):
            if os.path.isdir(path) and path not in found:
                found.append(path)
    return found


class BuildExt(build_ext):
    """Builds the kernel, and also puts it beside its source: the test suite, run from the
    source folder (``python -m pytest``), imports tdbs from there, as ``pip install -e`` does.
    tdbs/kernel.py refuses a kernel built from another version of the source."""

    def run(self):
        super().run()
        if self.inplace:
            return
        for ext in self.extensions:
            built = self.get_ext_fullpath(ext.name)
            target = os.path.join(HERE, *ext.name.split(".")[:-1], os.path.basename(built))
            if os.path.exists(built) and os.path.isdir(os.path.dirname(target)):
                shutil.copyfile(built, target)


def _extensions() -> list[Extension]:
    if os.environ.get("TDBS_NO_KERNEL"):
        return []
    try:
        import pybind11
    except ImportError:
        return []
    with open(os.path.join(HERE, SOURCE), "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()
    return [Extension(
        "tdbs._kernel", [SOURCE],
        include_dirs=[pybind11.get_include(), *_cmeel_includes()],
        # the definitions Pinocchio's header-only CMake target sets for its users
        define_macros=[("BOOST_MPL_LIMIT_LIST_SIZE", "30"), ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
                       ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
                       ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"), ("NDEBUG", None),
                       ("TDBS_KERNEL_SOURCE", f'"{digest}"')],
        extra_compile_args=["-std=c++17", "-O2", "-fvisibility=hidden", "-w"],
        language="c++", optional=True)]


setup(ext_modules=_extensions(), cmdclass={"build_ext": BuildExt})
