"""The registry of the law's backends: name → a class implementing
:class:`~tdbs.control.law.LawBackend`.

A plain dict filled by guarded imports (the qpsolvers pattern): ``python`` (the reference,
:mod:`tdbs.control.tdc_python`) is always there; ``compiled`` (:mod:`tdbs.kernel.backends`)
when its package imports, whether or not its module is built (it says so itself). Another
backend is added from outside with :func:`register`; ``TDCBackstepping(..., backend=name)``
then runs on it.
"""

from __future__ import annotations

from .._backends import add_guarded
from .law import LawBackend
from .tdc_python import PythonLaw

__all__ = ["LAW_BACKENDS", "register"]

#: name → backend class, in the order ``auto`` tries the automatic ones (then ``python``)
LAW_BACKENDS: dict[str, type] = {"python": PythonLaw}

add_guarded(LAW_BACKENDS, "compiled", "tdbs.kernel.backends", "CompiledLaw")


def register(backend: type, name: str | None = None) -> None:
    """Add a backend class under ``name`` (default: its ``name`` attribute). It follows
    :class:`~tdbs.control.law.LawBackend` (deriving from it is optional)."""
    name = name or backend.name
    if name in ("auto", "python") or not isinstance(name, str) or not name:
        raise ValueError(f"a backend cannot be registered as {name!r}")
    for method in ("unsupported", "available"):
        if not callable(getattr(backend, method, None)):
            raise TypeError(f"backend {name!r} has no class method {method}() (see "
                            f"{LawBackend.__module__}.LawBackend)")
    LAW_BACKENDS[name] = backend
