"""The actuator rows of `tdbs check` (tdbs/check_actuators.py): the backlash margin's row, the
PWM bound's, and the one line that names what the margins do not model."""

import pytest
from conftest import CONFIGS

from tdbs import build, load_config
from tdbs.check import check
from tdbs.config import parse_overrides


def _rows(sets):
    report = check(build(load_config(CONFIGS / "elbow.yaml", parse_overrides(sets))),
                   samples=10)
    return report, {f.name: f for f in report.findings}


def test_a_current_limit_is_said_to_be_outside_the_margins_and_pwm_bounded():
    report, rows = _rows(["plant.actuators.joint2.current_limit=200",
                          "plant.actuators.all.pwm_bits=6"])
    line = rows["not in the margins"]
    assert line.status == "warn" and report.ok
    assert "current_limit (joint2 200 A)" in line.text and "simulate" in line.text
    assert "joint1" not in line.text
    six = rows["PWM quantisation"]
    assert "4.69 V" in six.text and six.informative
    _, rows = _rows(["plant.actuators.all.pwm_bits=8"])
    assert "not in the margins" not in rows
    # a quantum 4 times smaller, a bound 4 times smaller (the loop is the same)
    assert six.value == pytest.approx(4 * rows["PWM quantisation"].value, rel=1e-12)
    assert six.value > 0


@pytest.mark.slow
def test_backlash_past_its_margin_fails_the_check():
    # the gear of tests/test_backlash.py, b* = 3.7e-5 rad: 1e-4 rad is past it (slow: the
    # exact sampled loop is bisected at three points of the path, about 5 s)
    report, rows = _rows(["plant.actuators.all.stiffness=3e7",
                          "plant.actuators.all.spring_damping=100",
                          "plant.actuators.all.backlash=1e-4"])
    found = rows["gear backlash"]
    assert 2e-5 < found.limit < 5e-5 and "limit-cycles at 500 Hz" in found.text
    assert found.status == "fail" and not report.ok
    assert found.margin == pytest.approx(1 - 1e-4 / found.limit)



def test_backlash_on_an_unstable_gear_is_said_to_have_no_margin():
    # 1e5 N·m/rad is below k* (1.4e7): the loop is unstable without the gap, no cycle to
    # predict; the line says so rather than print nothing
    report, rows = _rows(["plant.actuators.all.stiffness=1e5",
                          "plant.actuators.all.spring_damping=100",
                          "plant.actuators.all.backlash=1e-3"])
    assert "gear backlash" not in rows and not report.ok
    assert "backlash 0.001 rad: no margin" in rows["not in the margins"].text


def test_a_loop_unstable_without_inductance_or_delay_says_so_not_a_negative_margin():
    # a motor-side encoder on gears of 3e7 N·m/rad: the estimate's loop is unstable with no
    # inductance and no delay at all (its stiffness margin is 9e8, docs/beyond.md); the L/R
    # and delay rows say that, not "survives 0 ms" or "-1 periods"
    report, rows = _rows(["plant.actuators.all.stiffness=3e7",
                          "plant.actuators.all.spring_damping=100",
                          "sensors.encoder.counts_per_rev=4096",
                          "sensors.encoder.side=motor"])
    assert rows["gear stiffness"].status == "fail" and not report.ok
    for name in ("armature L/R", "command delay"):
        row = rows[name]
        assert row.status == "fail" and "unstable already without" in row.text, row.text
        assert "another margin fails first" in row.text and "-1" not in row.text
