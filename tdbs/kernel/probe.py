"""The trial of a built module, run in a child process by :func:`tdbs.kernel.check.probe`.

    python -m tdbs.kernel.probe MODULE [KEY]

Loads MODULE (a crash ends only this process), checks that it was built from the sources
hashed as KEY, and runs one RK4 step and one controller step of a two-link planar arm (1 kg
links of 1 m, both joints about z): exit 0 when both give finite numbers, else a one-line
reason on stderr and exit 1.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys

import numpy as np


def _arm() -> dict:
    """A two-link planar arm: joints about z, links of 1 m and 1 kg along x."""
    def placement(x):
        M = np.eye(4)
        M[0, 3] = x
        return M

    inertia = np.diag([1e-3, 0.08, 0.08])
    joints = [("JointModelRZ", np.array([0.0, 0.0, 1.0]), p, placement(x), 1.0,
               np.array([0.5, 0.0, 0.0]), inertia) for p, x in ((0, 0.0), (1, 1.0))]
    return {"joints": joints, "armature": np.zeros(2), "gravity": np.array([0, -9.81, 0.0]),
            "frame_parent": 2, "frame_placement": placement(1.0), "rows": [0, 1],
            "pose": False}


def _trial(module) -> None:
    n, arm = 2, _arm()
    ones, zeros = np.ones(n), np.zeros(n)
    plant = module.Plant(arm, {"K": ones, "damping": zeros, "Fs": zeros,
                               "static_friction": "tanh", "static_friction_velocity": 0.01,
                               "Td_constant": zeros, "Td_amplitude": zeros,
                               "Td_omega": zeros, "Td_phase": zeros})
    y = np.array([0.0, 0.0, 0.3, 1.2])                          # (q̇, q)
    plant.step(y, ones, 0.0, 1e-3, 1)
    law = module.TDC(arm, {
        "mu": 10.0, "sigma": 0.1, "rho": 5.0, "period": 1e-3, "strategy": "transpose",
        "rcond": 0.0, "damping": 0.0, "w0": None, "measured": False, "diagonal": False,
        "inertia_diagonal": None, "posture": False, "K": ones, "u_max": 10 * ones,
        "kp": zeros, "kd": zeros, "q_rest": zeros, "filter_input": 0,
        "filter_b": np.zeros(0), "filter_a": np.zeros(0)})
    q, dq = y[2:].copy(), y[:2].copy()
    law.reset(q, dq, zeros)
    x = np.array([1.5, 1.0])
    u = law.step(1e-3, q, dq, x, x + 1e-3, zeros, zeros, None, None)
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(u)) and u.shape == (n,)):
        raise RuntimeError(f"its trial step gave {u} (state {y})")


def main(argv: list[str]) -> int:
    path, key = argv[0], (argv[1] if len(argv) > 1 else "")
    try:
        loader = importlib.machinery.ExtensionFileLoader("_tdbs_kernel", path)
        spec = importlib.util.spec_from_file_location("_tdbs_kernel", path, loader=loader)
        module = importlib.util.module_from_spec(spec)
        loader.exec_module(module)
        source = getattr(module, "SOURCE_SHA256", None)
        if key and source != key:
            raise RuntimeError("it was built from other sources")
        _trial(module)
    except Exception as exc:      # the reason, in one line, is the verdict
        print(f"{type(exc).__name__}: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
