"""Bad logs for tdbs identify: one clear line naming the file and what is wrong, exit code 21
(IdentificationError), nothing written."""

import numpy as np
import pytest

import tdbs
from tdbs.cli import main
from tdbs.errors import EXIT_CODES, IdentificationError
from tdbs.identify.logs import filtered, read_log

JOINTS = ("joint1", "joint2")
U_MAX = np.array([150.0, 150.0])


def _csv(path, t, q, u, names=JOINTS, units=("rad", "V")):
    header = ["t [s]", *(f"q.{j} [{units[0]}]" for j in names),
              *(f"u.{j} [{units[1]}]" for j in names)]
    rows = np.column_stack([t, q, u])
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(repr(float(v)) for v in r)
                                                        for r in rows) + "\n")
    return path


def _signals(duration=4.0, dt=1e-3):
    t = np.arange(0.0, duration, dt)
    q = np.column_stack([np.sin(t), 0.5 * np.cos(2 * t)])
    u = np.column_stack([20 * np.sin(3 * t), 10 * np.cos(t)])
    return t, q, u


def test_a_good_csv_is_read_and_filtered(tmp_path):
    t, q, u = _signals()
    log = read_log(_csv(tmp_path / "ok.csv", t, q, u), JOINTS, U_MAX)
    s = filtered(log, cutoff=20.0)
    # q̈ of sin t and 0.5 cos 2t, 0.5 s away from the ends: the zero-phase filter does not lag
    mid = (s.t > s.t[0] + 0.5) & (s.t < s.t[-1] - 0.5)
    assert np.allclose(s.ddq[mid, 0], -np.sin(s.t[mid]), atol=5e-3)
    assert np.allclose(s.ddq[mid, 1], -2 * np.cos(2 * s.t[mid]), atol=5e-3)


@pytest.mark.parametrize("case, expected", [
    ("short", "too short"), ("nan", "not a number"), ("time", "time does not increase"),
    ("missing", "has no column 'u.joint2"), ("names", "do not match"),
    ("millivolts", "not volts"), ("unit", "is in [mV]")])
def test_bad_logs_are_named_with_what_is_wrong(tmp_path, case, expected):
    t, q, u = _signals()
    names, units = JOINTS, ("rad", "V")
    if case == "short":
        t, q, u = t[:300], q[:300], u[:300]
    elif case == "nan":
        q[1000, 1] = np.nan
    elif case == "time":
        t[2000] = t[1999]
    elif case == "names":
        names = ("shoulder", "elbow")
    elif case == "millivolts":
        u = u * 1000.0
    elif case == "unit":
        units = ("rad", "mV")
    path = _csv(tmp_path / f"{case}.csv", t, q, u, names, units)
    if case == "missing":
        text = path.read_text().splitlines()
        path.write_text("\n".join(",".join(line.split(",")[:4]) for line in text) + "\n")
    with pytest.raises(IdentificationError) as info:
        filtered(read_log(path, JOINTS, U_MAX), cutoff=20.0)
    assert expected in str(info.value)
    assert str(path) in str(info.value)
    if case == "names":
        assert "shoulder" in str(info.value) and "joint1" in str(info.value)


def test_the_command_says_one_line_exits_21_and_writes_nothing(tmp_path, capsys):
    t, q, u = _signals()
    q[5, 0] = np.nan
    path = _csv(tmp_path / "nan.csv", t, q, u)
    code = main(["identify", str(path), "--robot", "elbow", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == IdentificationError.exit_code == 21 and 21 in EXIT_CODES
    assert "nan.csv" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_an_excitation_that_leaves_a_joint_still_names_its_parameters(tmp_path):
    # joint 2 held still: its inertia, viscous and static friction are not seen
    t = np.arange(0.0, 6.0, 1e-3)
    q = np.column_stack([1.2 + 0.8 * np.sin(1.3 * t) * np.sin(0.4 * t), np.zeros_like(t)])
    robot = tdbs.load_robot("elbow")
    u = np.array([robot.forward_dynamics(np.zeros(2), np.zeros(2), np.zeros(2)) * 0 + 1.0
                  for _ in range(1)]) * 0 + np.column_stack([30 * np.sin(2 * t), 5 + 0 * t])
    path = _csv(tmp_path / "still.csv", t, q, u)
    with pytest.raises(IdentificationError, match="unseen") as info:
        tdbs.identify.identify([path], "elbow")
    assert "joint2.Bv" in str(info.value) or "joint2.Fs" in str(info.value)
