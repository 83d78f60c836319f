"""Shared by the tests of issue 31's actuator models: the elbow of Simulation 1 with other
drive keys, its check and runs, and a one-link arm (no gravity) for the closed forms."""

import shutil
from pathlib import Path

import numpy as np
import yaml
from conftest import CONFIGS, ELBOW

from tdbs import build, load_config
from tdbs.check import check
from tdbs.config import parse_overrides

ONE_LINK_URDF = """<?xml version="1.0"?>
<robot name="one_link">
  <link name="base"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-100" upper="100" effort="1000" velocity="100"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0"/><mass value="1e-6"/>
      <inertia ixx="{Izz}" ixy="0" ixz="0" iyy="{Izz}" iyz="0" izz="{Izz}"/>
    </inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link1"/><child link="tip"/><origin xyz="1 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
"""

#: Table 1's drive (K = 1 N·m/V, Jm/r² = 1 kg·m²), without friction
TABLE1 = {"r": 0.01, "Jm": 1e-4, "R": 1.0, "Km": 0.01, "Kb": 0.01, "Bm": 0.01,
          "u_max": 150.0}


def elbow_with(tmp: Path, joints=None, **defaults) -> Path:
    """configs/elbow.yaml on a copy of robots/elbow whose actuator file's ``defaults`` take
    ``defaults`` (and ``joints``: {joint: {key: value}}); the config's path."""
    folder = tmp / "robots" / "elbow"
    shutil.copytree(ELBOW, folder, dirs_exist_ok=True)
    text = (CONFIGS / "elbow.yaml").read_text().replace("../robots/elbow", "robots/elbow")
    (tmp / "elbow.yaml").write_text(text)
    actuators = yaml.safe_load((folder / "actuators.yaml").read_text())
    actuators["defaults"].update(defaults)
    for name, keys in (joints or {}).items():
        actuators["joints"][name] = {**(actuators["joints"][name] or {}), **keys}
    (folder / "actuators.yaml").write_text(yaml.safe_dump(actuators))
    return tmp / "elbow.yaml"


def one_link(tmp: Path, Izz: float = 1.0, **drive):
    """A one-joint arm about z, its link's inertia ``Izz`` [kg·m²] about the joint, no gravity,
    no friction, Table 1's drive with ``drive`` changed."""
    from tdbs.model import load_arm

    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "one.urdf").write_text(ONE_LINK_URDF.format(Izz=Izz))
    (tmp / "actuators.yaml").write_text(yaml.safe_dump(
        {"defaults": {**TABLE1, **drive}, "joints": {"joint1": None}}))
    return load_arm(tmp / "one.urdf", tmp / "actuators.yaml", frame="tip", axes=("x", "y"),
                    gravity=(0.0, 0.0, 0.0))


def elbow_margins(sets):
    """tdbs check's findings by name on Simulation 1 with ``sets`` (100 path points)."""
    report = check(build(load_config(CONFIGS / "elbow.yaml", parse_overrides(sets))),
                   samples=100)
    return {f.name: f for f in report.findings}


def elbow_run(sets):
    """Simulation 1 with ``sets``, simulated."""
    return build(load_config(CONFIGS / "elbow.yaml", parse_overrides(sets))).simulate()


def oscillation(result, window):
    """(rms [V], frequency [Hz]) of joint 1's voltage in ``window`` [s], its slow part (a
    cubic) removed."""
    t = result.arrays["t"]
    sel = (t >= window[0]) & (t < window[1])
    u = result.arrays["u"][sel, 0]
    u = u - np.polyval(np.polyfit(t[sel], u, 3), t[sel])
    f = np.fft.rfftfreq(len(u), t[1] - t[0])
    power = np.abs(np.fft.rfft(u * np.hanning(len(u))))
    high = f > 5.0
    return float(u.std()), float(f[high][np.argmax(power[high])])


def knocked_run(sets, backlash, at=1.0, knock=20.0):
    """Simulation 1 with ``sets`` and ``backlash`` b [rad] in every gear, knocked at ``at``
    [s]: run to ``at``, then each rotor's speed changed by ``knock`` · b / λ away from the
    side of the gap its gear is on (a free rotor at that speed crosses ``knock`` gaps in one
    period, as after a collision), and continued from that checkpoint to the config's
    duration (docs/beyond.md, "A backlash margin", says why 20)."""
    sets = [*sets, f"plant.actuators.all.backlash={backlash}"]
    config = load_config(CONFIGS / "elbow.yaml", parse_overrides(sets))
    first = build(load_config(CONFIGS / "elbow.yaml",
                              parse_overrides([*sets, f"simulation.duration={at}"]))).simulate()
    start = first.checkpoint
    n = len(start["state"]) // 2
    q = np.asarray(start["state"], float)[n:]
    rotor = start["plant"]
    deflection = np.asarray(rotor["rotor_q"], float) - q
    speed = knock * backlash / config.controller.period
    rotor["rotor_dq"] = list(np.asarray(rotor["rotor_dq"], float) - np.sign(deflection) * speed)
    return build(config).simulate(start=start)
