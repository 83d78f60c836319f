"""Choosing a backend from a registry, once: the rule the controller and the plant share.

A registry is a plain dict, name → backend class, filled by guarded imports (the pattern of
qpsolvers): :data:`tdbs.control.backends.LAW_BACKENDS` for the law,
:data:`tdbs.sim.rk4.RK4_BACKENDS` for the plant's RK4. A backend class says whether it is there
at all (``available()``) and why it cannot run a resolved subject (``unsupported(subject)``:
one phrase, or None); ``automatic`` ones are tried by ``auto`` before ``python``.
"""

from __future__ import annotations

import warnings

from .errors import BackendNotice, KernelError

__all__ = ["choose"]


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
