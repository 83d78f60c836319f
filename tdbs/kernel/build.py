"""``tdbs kernel build``: compile the optional backend into a cache keyed by its sources.

Nothing is compiled at install time. This builds ``tdbs/kernel/src/*.cpp`` (header-only
Pinocchio, Eigen, pybind11) as separate translation units, each parsing only the headers it
needs (Pinocchio's, or pybind11's, not both), in parallel (one per core), with
``-O2 -g0``, links them into ``_tdbs_kernel`` and moves it atomically into
``<kernel dir>/<key>/``, where ``<key>`` hashes the sources, the compile flags, the Python ABI
and the Pinocchio headers' version. :func:`tdbs.kernel.load` finds it there; no file is written
into the source tree. The kernel dir is ``$TDBS_KERNEL_DIR``, else ``kernel`` in tdbs's cache
folder (``$TDBS_CACHE_DIR``, else ``$XDG_CACHE_HOME/tdbs`` or ``~/.cache/tdbs``).

Needs a C++17 compiler (``$CXX``, else ``c++``) and the headers of ``pip install
"tdbs[kernel]"`` (pybind11, cmeel-eigen; Pinocchio's and Boost's come with ``pin``).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

from .._cache import cache_dir
from ..errors import KernelError, OutputError
from .check import check, file_sha256, probe, verdict_path, write_record

__all__ = ["build", "module_path", "kernel_dir", "build_key", "SOURCES", "FLAGS"]

SOURCE_DIR = Path(__file__).with_name("src")
#: translation units and the compiler's peak memory for each [MiB] (g++ 12, -O2, measured on
#: x86_64; the Pinocchio units cost most): the build starts the next unit, in this order, that
#: fits the memory budget beside those running, so two Pinocchio units never run at once
SOURCES = {"dynamics.cpp": 1330, "module.cpp": 570, "plant.cpp": 270, "model_terms.cpp": 1280,
           "arm.cpp": 1040, "tdc.cpp": 780, "loop.cpp": 270, "strategy.cpp": 700,
           "task_laws.cpp": 800, "baselines.cpp": 800,
           "adaptive.cpp": 800, "regressor.cpp": 1330, "sensors.cpp": 270,
           "compliant_plant.cpp": 270}
#: the default memory budget of the compilers running at once [MiB]
MEMORY_BUDGET_MB = 2000
HEADERS = ("kernel.hpp", "arm_impl.hpp")
FLAGS = ("-std=c++17", "-O2", "-g0", "-fPIC", "-fvisibility=hidden", "-w", "-DNDEBUG",
         # the definitions Pinocchio's header-only CMake target sets for its users
         "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
         "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12")


def kernel_dir() -> Path:
    """The folder of built backends: ``$TDBS_KERNEL_DIR``, else ``kernel`` in tdbs's cache
    folder (:func:`tdbs._cache.cache_dir`)."""
    root = os.environ.get("TDBS_KERNEL_DIR", "").strip()
    return Path(root).expanduser() if root else cache_dir() / "kernel"


def _pinocchio_version() -> str:
    try:
        from importlib.metadata import version

        return version("pin")
    except Exception:        # a Pinocchio not installed from the 'pin' wheel
        import pinocchio

        return pinocchio.__version__


def build_key() -> str:
    """What the built module depends on, hashed: sources, flags, Python ABI, Pinocchio."""
    digest = hashlib.sha256()
    for name in (*SOURCES, *HEADERS):
        digest.update(name.encode() + b"\0" + (SOURCE_DIR / name).read_bytes())
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ""
    digest.update("\0".join((*FLAGS, suffix, _pinocchio_version())).encode())
    return digest.hexdigest()


def module_path() -> Path:
    """Where the module built from these sources is (or would be)."""
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    return kernel_dir() / build_key()[:16] / f"_tdbs_kernel{suffix}"


def _includes() -> list[str]:
    try:
        import pybind11
    except ImportError:
        raise KernelError("pybind11 is not installed", hint='pip install "tdbs[kernel]"') \
            from None
    found = [pybind11.get_include(), sysconfig.get_paths()["include"]]
    for root in (*sys.path, sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]):
        include = Path(root or ".") / "cmeel.prefix" / "include"
        for path in (include, include / "eigen3"):
            if path.is_dir() and str(path) not in found:
                found.append(str(path))
    needed = {"Eigen": "Eigen/Dense", "Pinocchio": "pinocchio/multibody.hpp",
              "Boost": "boost/variant.hpp"}
    for what, header in needed.items():
        if not any((Path(d) / header).exists() for d in found):
            raise KernelError(f"the {what} headers ({header}) are not installed",
                              hint='pip install "tdbs[kernel]" (pin brings Pinocchio and Boost, '
                                   "cmeel-eigen brings Eigen)")
    return found


def _compiler() -> list[str]:
    cxx = (os.environ.get("CXX") or "c++").split()
    if shutil.which(cxx[0]) is None:
        raise KernelError(f"no C++ compiler '{cxx[0]}' on this machine",
                          hint="install one (Debian: apt-get install g++) or set CXX; tdbs "
                               "runs in Python without it")
    return cxx


def build(*, jobs: int | None = None, memory_mb: float = MEMORY_BUDGET_MB, force: bool = False,
          log=print) -> Path:
    """Compile and cache the backend; return the module's path (at once if already built).

    Args:
        jobs: translation units compiled at once at most (default: the machine's cores).
        memory_mb: the compilers' memory budget [MiB], by :data:`SOURCES`' estimates (one unit
            always runs, whatever its estimate); 0: no budget.
        force: rebuild even if the cache has it.
        log: where progress lines go (a callable taking a string, or None).

    A module already there is checked first (:func:`tdbs.kernel.check.check`): a damaged one
    is rebuilt. The new module is tried in a child process before it replaces the old one.

    Raises:
        KernelError: no compiler, missing headers, the compiler failed (its last lines), or
            what it wrote is not a module that loads and runs.
        OutputError: the cache folder cannot be made or written (a file, read-only).
    """
    log = log or (lambda _text: None)
    target = module_path()
    key = build_key()
    if target.exists() and not force:
        damage = check(target, key)
        if damage is None:
            log(f"already built: {target}")
            return target
        log(f"the module in {target.parent} is damaged ({damage}): rebuilding it")
    jobs = jobs or os.cpu_count() or 1
    start = time.perf_counter()
    with _build_folder(target.parent) as tmp:    # an unusable cache folder is said first
        cxx, includes = _compiler(), _includes()
        flags = [*FLAGS, f'-DTDBS_KERNEL_SOURCE="{key}"', *(f"-I{d}" for d in includes)]
        log(f"compiling {len(SOURCES)} translation units, up to {jobs} at a time within "
            f"{memory_mb or 'no'} MiB ({' '.join(cxx)} {' '.join(FLAGS[:3])})")
        _compile_all(cxx, flags, Path(tmp), jobs, memory_mb, log)
        built = Path(tmp) / target.name
        _run([*cxx, "-shared", *(str(Path(tmp) / (s + ".o")) for s in SOURCES), "-o",
              str(built)], "link")
        _wrote(built, "the module", cxx)
        reason = probe(built, key)          # before it is where runs look for it
        if reason is not None:
            raise KernelError(f"the module the compiler wrote fails its trial: {reason}",
                              hint=f"check the compiler ({' '.join(cxx)}; set CXX for "
                                   "another); tdbs runs in Python without the backend")
        try:
            sha256 = file_sha256(built)
            os.replace(built, target)         # atomic: a half-written module is never loaded
            write_record(target, key, sha256)
            _write_verdict(target, sha256)
        except OSError as exc:
            raise _unusable(target.parent, exc) from None
    log(f"built {target} ({target.stat().st_size / 1e6:.1f} MB) in "
        f"{time.perf_counter() - start:.0f} s")
    from . import _forget

    _forget()
    return target


def _write_verdict(target: Path, sha256: str) -> None:
    """The trial just passed: record it, so that the first run does not try it again."""
    import json

    verdict_path(target, sha256).write_text(json.dumps({"sha256": sha256, "ok": True,
                                                        "reason": None}), encoding="utf-8")


def _unusable(folder: Path, exc: OSError) -> OutputError:
    return OutputError(f"the compiled backend's cache folder {folder} cannot be written: "
                       f"{exc.strerror or exc}",
                       hint="set TDBS_CACHE_DIR (or TDBS_KERNEL_DIR) to a writable folder")


@contextlib.contextmanager
def _build_folder(folder: Path):
    """A temporary folder inside ``folder`` (made if needed), or an OutputError naming it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = tempfile.TemporaryDirectory(dir=folder)
    except OSError as exc:
        raise _unusable(folder, exc) from None
    with tmp as path:
        yield path


def _wrote(path: Path, what: str, cxx: list[str]) -> None:
    """A KernelError unless the compiler, exiting 0, wrote ``path``."""
    if not path.is_file() or path.stat().st_size == 0:
        raise KernelError(f"the compiler ({' '.join(cxx)}) exited 0 but wrote no {what} "
                          f"({path.name})", hint="check the compiler, or set CXX to a C++17 "
                                                 "compiler (g++, clang++)")


def _compile_all(cxx, flags, folder: Path, jobs: int, memory_mb: float, log) -> None:
    """Compile every unit into ``folder``: start, in order, each unit that fits beside those
    running (cores and memory budget); stop at the first failure."""
    waiting, running = list(SOURCES), {}
    while waiting or running:
        used = sum(SOURCES[name] for name in running)
        for name in list(waiting):
            fits = not memory_mb or not running or used + SOURCES[name] <= memory_mb
            if len(running) < jobs and fits:
                obj = folder / (name + ".o")
                command = [*cxx, *flags, "-c", str(SOURCE_DIR / name), "-o", str(obj)]
                # the compiler's messages go to a file: a pipe read only at the end would
                # block a compiler that writes more than the pipe holds (template errors do)
                output = open(folder / (name + ".log"), "w+", encoding="utf-8")
                running[name] = (subprocess.Popen(command, stdout=output,
                                                  stderr=subprocess.STDOUT, text=True),
                                 time.perf_counter(), output)
                waiting.remove(name)
                used += SOURCES[name]
        time.sleep(0.1)
        for name, (process, start, output_file) in list(running.items()):
            if process.poll() is None:
                continue
            del running[name]
            output_file.seek(0)
            output = output_file.read()
            output_file.close()
            if process.returncode != 0:
                for other, _, other_output in running.values():
                    other.kill()
                    other.wait()
                    other_output.close()
                tail = "\n".join(output.strip().splitlines()[-15:])
                raise KernelError(f"compiling {name} failed (exit {process.returncode}):\n"
                                  f"{tail}")
            _wrote(folder / (name + ".o"), f"object file for {name}", cxx)
            log(f"  {name}: {time.perf_counter() - start:.0f} s")


def _run(command: list[str], what: str) -> None:
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        tail = "\n".join((done.stderr or done.stdout).strip().splitlines()[-15:])
        raise KernelError(f"compiling {what} failed (exit {done.returncode}):\n{tail}")
