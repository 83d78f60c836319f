"""Choosing a backend from a registry, once: the rule the controller and the plant share.

A registry is a plain dict, name → backend class, filled by guarded imports (the pattern of
qpsolvers): :data:`tdbs.control.backends.LAW_BACKENDS` for the law,
:data:`tdbs.sim.rk4.RK4_BACKENDS` for the plant's RK4. A backend class says whether it is there
at all (``available()``) and why it cannot run a resolved subject (``unsupported(subject)``:
one phrase, or None); ``automatic`` ones are tried by ``auto`` before ``python``.
"""

from __future__ import annotations

import importlib
import warnings

from .errors import BackendNotice, KernelError

__all__ = ["choose", "add_guarded", "RebuiltOnCopy"]


def add_guarded(registry: dict, name: str, module: str, attribute: str) -> None:
    """``registry[name] = module.attribute`` if ``module`` imports (a guarded import: a tdbs
    without that optional package still has the others)."""
    try:
        registry[name] = getattr(importlib.import_module(module), attribute)
    except ImportError:
        pass


class RebuiltOnCopy:
    """A copy (pickle, :func:`copy.deepcopy`) of an object that runs on a backend carries its
    settings and its memory (``_memory_state()``), never the backend: the copy chooses and
    builds its own (``_attach_backend``, without a second notice) and gets the memory back
    (``_restore_memory``). Buffers that are views of one another, or C++ objects, are so
    made anew instead of copied apart. ``_REBUILT``: the attributes the backend sets."""

    _REBUILT: tuple[str, ...] = ()

    def __getstate__(self):
        state = {k: v for k, v in self.__dict__.items() if k not in self._REBUILT}
        state["_memory_of_copy"] = self._memory_state()
        return state

    def __setstate__(self, state):
        memory = state.pop("_memory_of_copy")
        self.__dict__.update(state)
        with warnings.catch_warnings():         # the original gave the notice already
            warnings.simplefilter("ignore", BackendNotice)
            self._attach_backend(self._requested_backend)
        self._restore_memory(memory)


def choose(registry: dict, requested: str, subject, what: str, stacklevel: int = 3):
    """(backend class, note) for ``subject`` (a resolved law or plant): the backend named
    ``requested``, or for ``auto`` the first automatic one that can run it, else ``python``.

    ``note`` says why Python runs ("asked for", or the reason of the backend passed over);
    a backend that is there but lacks what ``subject`` needs gives one :class:`BackendNotice`.

    Raises:
        ValueError: ``requested`` is not ``auto`` nor a registered name.
        KernelError: the backend asked for by name cannot run ``subject``.
    """
    if requested != "auto" and requested not in registry:
        raise ValueError(f"backend must be one of {('auto', *registry)}, got {requested!r}")
    if requested == "python":
        return registry["python"], "asked for"
    names = [requested] if requested != "auto" else [
        name for name, cls in registry.items() if getattr(cls, "automatic", False)]
    note = ""
    for name in names:
        cls = registry[name]
        reason = cls.unsupported(subject)
        if reason is None:
            return cls, ""
        if requested != "auto":
            raise KernelError(f"the {name} backend cannot run this {what}: {reason}",
                              hint="build it with 'tdbs kernel build', or use backend "
                                   "'python' or 'auto'")
        note = note or reason
        if cls.available():
            warnings.warn(BackendNotice(f"the {name} backend {reason}: this {what} runs in "
                                        "Python (same results, slower)"), stacklevel=stacklevel)
    return registry["python"], note
