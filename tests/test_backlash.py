"""The backlash margin of `tdbs check` (tdbs/backlash.py, docs/beyond.md): the dead zone's
describing function against the Fourier series of the gear's own torque, and the limit cycle
it predicts against Simulation 1's runs."""

import numpy as np
import pytest
from actuator_helpers import elbow_margins, elbow_run, oscillation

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


def _alternating(result, key="u"):
    """Half the mean |xₖ − xₖ₋₁| after the transient (0.75 s): a period-2 cycle's amplitude."""
    t = result.arrays["t"]
    return np.abs(np.diff(result.arrays[key][t > 0.75], axis=0)).mean(axis=0) / 2


@pytest.mark.slow
@pytest.mark.parametrize("stiffness, low, high", [(3e7, 3.3e-5, 4.2e-5),
                                                  (1e8, 6.0e-5, 7.8e-5)])
def test_the_backlash_margin_is_sharp(stiffness, low, high):
    # Simulation 1 with gears of 3e7 N·m/rad (where the analysis was developed) and of 1e8
    # (the check of it), 100 N·m·s/rad: the check prints b* from the exact sampled loop
    # (tdbs/gap_loop.py), 3.71e-5 and 6.80e-5 rad, measured on the loaded machine; the run
    # at 0.9 b* tracks, at 1.1 b* it goes off track. The runs last 3.2 s so that the error
    # judged after the 1 s transient spans a whole lap of the circle (2.09 s) and with it the
    # point of the path that sets b* (t = 10 s of the check's path: a 1.5-s run judges only
    # the quarter of the circle after t = 1 s, whose own boundary is 4.45e-5 rad)
    gear = [f"plant.actuators.all.stiffness={stiffness}", "plant.actuators.all.spring_damping=100"]
    found = elbow_margins(gear)["gear backlash"]
    b_star = found.limit
    assert low < b_star < high and "at 500 Hz" in found.text
    sets = [*gear, "simulation.duration=3.2"]
    below = elbow_run([*sets, f"plant.actuators.all.backlash={0.9 * b_star}"]).summary
    above = elbow_run([*sets, f"plant.actuators.all.backlash={1.1 * b_star}"]).summary
    assert below["status"] == "ok", below["max_error_after_transient_m"]
    assert above["status"] == "off_track", above["max_error_after_transient_m"]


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
