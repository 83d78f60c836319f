"""The strategy registry (tdbs/control/jacobian.py STRATEGIES): a toy strategy added from
outside the package is accepted by a run config and runs in closed loop."""

import warnings

import numpy as np
import pytest
from conftest import CONFIGS

from tdbs import build, load_config
from tdbs.control.jacobian import STRATEGIES, JacobianStrategy
from tdbs.errors import ConfigError


class LeastSquares(JacobianStrategy):
    """𝒥 ν by numpy's least squares (SVD): Ĵ⁻¹ ν for a square, regular Ĵ."""

    name = "lstsq"

    def __call__(self, J, nu, t=0.0):
        return np.linalg.lstsq(J, nu, rcond=None)[0]


@pytest.fixture
def lstsq():
    STRATEGIES["lstsq"] = LeastSquares        # the one registry line a strategy needs
    yield
    del STRATEGIES["lstsq"]


def test_a_toy_strategy_registered_from_outside_runs_a_config(lstsq):
    sets = [("simulation.duration", 0.3)]
    config = load_config(CONFIGS / "elbow.yaml", [("controller.jacobian", "lstsq"), *sets])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")       # the compiled backend lacks it: Python runs
        experiment = build(config)
        result = experiment.simulate()
    assert isinstance(experiment.controller.strategy, LeastSquares)
    assert result.summary["status"] == "ok"
    # numpy's SVD least squares against LAPACK's LU solve of the inverse law: the same run
    inverse = build(load_config(CONFIGS / "elbow.yaml", sets), backend="python").simulate()
    assert np.allclose(result.arrays["q"], inverse.arrays["q"], rtol=0, atol=1e-8)


def test_a_strategy_not_registered_is_refused_with_the_registered_names():
    with pytest.raises(ConfigError, match="'inverse', 'transpose', 'pinv', 'dls'"):
        load_config(CONFIGS / "elbow.yaml", [("controller.jacobian", "lstsq")])


def test_computed_torque_refuses_the_transpose_and_names_the_others():
    from pydantic import ValidationError

    from tdbs.config import ComputedTorqueConfig

    with pytest.raises(ValidationError, match="'inverse', 'pinv', 'dls'"):
        ComputedTorqueConfig(type="computed_torque", jacobian="transpose")
