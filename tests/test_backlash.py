"""The backlash margin of `tdbs check` (tdbs/backlash.py, docs/beyond.md): the dead zone's
describing function against the Fourier series of the gear's own torque, and the limit cycle
it predicts against Simulation 1's runs."""

import numpy as np
import pytest
from actuator_helpers import elbow_margins, elbow_run, knocked_run, oscillation

from tdbs.backlash import dead_zone_gain


@pytest.mark.parametrize("alpha", [0.0, 0.1, 0.43, 0.8, 0.99])
def test_the_dead_zones_describing_function_is_the_fundamental_of_its_output(alpha):
    # a sinusoid of amplitude A through the backlashed gear k dz(δ) + c δ̇ [dz ≠ 0]
    # (tdbs/model/transmission.py's spring_torque): the output's fundamental, from an FFT of
    # one period, is N(A)/k times the gear's own k δ + c δ̇, both parts by the same factor
    from tdbs.model.transmission import spring_torque

    A, w, k, c = 1.0, 2 * np.pi, 7.0, 3.0
    t = np.arange(4096) / 4096
    delta, ddelta = A * np.sin(w * t), A * w * np.cos(w * t)
    tau = spring_torque(delta, ddelta, k, c, alpha * A)
    first = 2 * np.fft.rfft(tau)[1] / len(t)           # the fundamental: Im ↔ sin, Re ↔ cos
    n = dead_zone_gain(alpha)
    assert -first.imag == pytest.approx(n * k * A, abs=2e-3 * k)
    assert first.real == pytest.approx(n * c * A * w, abs=2e-3 * c * w)


def test_the_dead_zone_gain_falls_from_one_to_zero():
    values = [dead_zone_gain(a) for a in np.linspace(0, 1, 11)]
    assert values[0] == 1.0 and values[-1] == pytest.approx(0.0, abs=1e-12)
    assert all(np.diff(values) < 0)


BACKLASH_GEAR = ["plant.actuators.all.stiffness=3e7", "plant.actuators.all.spring_damping=100"]


def _alternating(result, key="u", after=0.75):
    """Half the mean |xₖ − xₖ₋₁| after ``after`` [s] (the transient): a period-2 cycle's
    amplitude."""
    t = result.arrays["t"]
    return np.abs(np.diff(result.arrays[key][t > after], axis=0)).mean(axis=0) / 2


def _margin(changed):
    """(the gear's sets, b* [rad] of tdbs check) on Simulation 1 with the module's gear and
    ``changed``."""
    gear = [*BACKLASH_GEAR, *changed]
    found = elbow_margins(gear)["gear backlash"]
    assert "at 500 Hz" in found.text
    return gear, found.limit


#: the gears the margin is verified on: where the analysis was developed, and two checks of
#: it (the backstepping gain μ halved; a stiffer gear). b* printed, measured 2026-12-22.
GEARS = {"developed, k = 3e7": ([], 3.71e-5), "mu = 5": (["controller.mu=5"], 3.60e-5),
         "k = 1e8": (["plant.actuators.all.stiffness=1e8"], 6.80e-5)}


#: the times [s] the runs are knocked at, after the start's transient
KNOCKS = tuple(round(1.0 + 0.05 * j, 2) for j in range(8))


@pytest.mark.slow
@pytest.mark.parametrize("gear", GEARS)
def test_the_backlash_margin_holds_once_every_gear_is_in_its_cycle(gear):
    # b* is where the loop with every gear in its cycle leaves the tolerance (docs/beyond.md,
    # "A backlash margin"). Runs of 3.2 s, each knocked once (every rotor's speed changed by
    # 20 b / λ) at one of 8 times from 1 to 1.35 s: at 0.9 b* none leaves the 14.1 mm
    # tolerance, at 1.1 b* some do, those with both joints in the 500 Hz cycle. Measured
    # (the controller and plant compiled): 0.9 b*, 0 of 8 off track on each gear (at most
    # 7.9, 8.4, 6.2 mm after the 1-s transient); 1.1 b*, 8, 4 and 5 of 8 off track (21-78
    # mm); the others' cycle died out (0.2 mm) or, with k = 1e8, held just inside the
    # tolerance (13.0, 13.5 mm). Which a knock gives turns on rounding: the loop is
    # multistable (a 1-ulp change of the knock flips a run with k = 1e8 at 1.1 b*)
    changed, printed = GEARS[gear]
    sets, b_star = _margin(changed)
    assert b_star == pytest.approx(printed, rel=0.05)
    sets = [*sets, "simulation.duration=3.2"]
    below = [knocked_run(sets, 0.9 * b_star, at=at) for at in KNOCKS]
    assert all(r.summary["status"] == "ok" for r in below), [r.summary for r in below]
    above = [knocked_run(sets, 1.1 * b_star, at=at) for at in KNOCKS]
    off = [r for r in above if r.summary["status"] == "off_track"]
    assert off, [r.summary for r in above]
    for run in off:
        cycle = _alternating(run, after=1.6)
        assert np.all(cycle > 20.0), cycle
    assert all(r.summary["status"] in ("ok", "off_track") for r in above)


@pytest.mark.slow
def test_a_backlash_cycle_scales_with_its_width_at_the_exact_loops_voltage():
    # below the voltage limit the cycle is the exact loop's: a period-2 one (500 Hz), its
    # voltage in proportion to b. Measured (1.5 s runs): joint 1 alternates by 33.4 V at
    # b = 1e-5 and 66.8 V at 2e-5; the exact loop at t = 10 s of the path, with the gears'
    # steady torque, 3.33 V per µrad (the describing function said 4.44)
    from tdbs.gap_loop import GapLoop

    sets = [*BACKLASH_GEAR, "simulation.duration=1.5"]
    runs = {b: elbow_run([*sets, f"plant.actuators.all.backlash={b}"]) for b in (1e-5, 2e-5)}
    small, double = (_alternating(runs[b])[0] for b in (1e-5, 2e-5))
    assert double == pytest.approx(2 * small, rel=0.05)      # the cycle scales with b
    _, f = oscillation(runs[1e-5], (0.75, 1.5))
    assert f == pytest.approx(500.0, rel=0.02)
    loop, J, at, voltage, torque = _path_point(BACKLASH_GEAR, 10.0)
    gap = GapLoop(loop, J, None, 1e-5, voltage, torque, np.inf)
    state = gap.run(gap.kicked(), 200)[0]
    commands = gap.run(state, 100)[1]
    predicted = np.abs(np.diff(commands, axis=0)).mean(axis=0)[0] / 2
    assert small == pytest.approx(predicted, rel=0.1)


def _path_point(sets, at):
    """(ArmLoop, J, time, the path's voltage [V], the gears' steady torque [N·m]) of tdbs
    check's point nearest ``at`` [s] on Simulation 1 with ``sets``."""
    from conftest import CONFIGS

    from tdbs import build, load_config
    from tdbs.check import _tdc_parts, check
    from tdbs.check_actuators import _backlash_inputs
    from tdbs.config import parse_overrides
    from tdbs.margins import path_margins

    experiment = build(load_config(CONFIGS / "elbow.yaml", parse_overrides(sets)))
    path = check(experiment, samples=100).samples
    D_hat_of, K_hat, _, _ = _tdc_parts(experiment.controller, experiment.q0)
    loops = path_margins(experiment, D_hat_of, K_hat, path["q"], path["t"])["loops"]
    _, _, voltages, torques, _ = _backlash_inputs(
        experiment, loops, path["t"], {"u": path["u_need"], "dq": path["dq"],
                                       "ddq": path["ddq"]})
    k = int(np.argmin([abs(time - at) for _, _, time in loops]))
    loop, J, time = loops[k]
    return loop, J, time, voltages[k], torques[k]
