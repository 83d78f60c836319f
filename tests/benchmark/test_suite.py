"""Suites are validated like run configs: one error naming the file and the key
(tdbs/benchmark/suite.py)."""

import pytest
from benchmark_helpers import TINY, write_suite

from tdbs.benchmark import load_suite, make_cases, shipped_suites
from tdbs.errors import ConfigError


def test_the_shipped_suites_load_and_name_their_scenarios():
    assert {"paper", "beyond"} <= set(shipped_suites())
    paper = load_suite("paper")
    assert list(paper.scenarios) == ["circle", "singular_circle"]
    assert paper.controllers[:2] == ["law34", "law36"]
    beyond = load_suite("beyond")
    plan = make_cases(beyond, 2)
    assert set(plan["cases"]) == {"montecarlo", "payload", "payload_pickup", "limit_60V",
                                  "sensors", "pose", "inductance", "delay"}
    assert plan["waiting"] == {}       # every model they waited for is built


def test_a_shipped_suite_is_named_in_results_by_its_name_not_by_this_install_s_path(tmp_path):
    from tdbs.benchmark import suite_label

    assert suite_label(load_suite("beyond")) == "beyond"     # benchmark.json travels
    copy = tmp_path / "beyond.yaml"
    copy.write_text(shipped_suites()["beyond"].read_text())
    assert suite_label(load_suite(copy)) == str(copy)          # a user's file: its path


def test_a_misspelt_key_is_named_with_its_line(tmp_path):
    path = write_suite(tmp_path, TINY.replace("samples: 3", "sampels: 3"))
    with pytest.raises(ConfigError) as err:
        load_suite(path)
    assert err.value.key == "sampels" and "did you mean 'samples'" in str(err.value)
    assert str(path) in str(err.value)


@pytest.mark.parametrize(("change", "key"), [
    (("controllers: [law34, computed_torque]", "controllers: [law34, law34]"), "controllers"),
    (("seed: 2", "seed: 2\ngains: {law36: {mu: 3}}"), "gains.law36"),
    (("seed: 2", "seed: 2\ntune: {scenario: nowhere}"), "tune.scenario"),
    (("seed: 2", "seed: 2\nlevel: 1.5"), "level"),
])
def test_a_bad_value_names_its_key(tmp_path, change, key):
    with pytest.raises(ConfigError) as err:
        load_suite(write_suite(tmp_path, TINY.replace(*change)))
    assert err.value.key == key


@pytest.mark.parametrize(("change", "key", "fragment"), [
    (("simulation.transient: 0.1}\n  singular", "simulation.transient: 0.1, controller.rhoo: 3}"
      "\n  singular"), "scenarios.circle.set.controller.rhoo", "did you mean 'rho'"),
    (("seed: 2", "seed: 2\ngains: {computed_torque: {kpp: 3}}"), "gains.computed_torque.kpp",
     "did you mean 'kp'"),
    (("config: elbow\n", "config: elbo\n"), "scenarios.circle.config", "shipped configs"),
])
def test_a_bad_scenario_or_gain_names_the_suites_key(tmp_path, change, key, fragment):
    path = write_suite(tmp_path, TINY.replace(*change))
    with pytest.raises(ConfigError) as err:
        make_cases(load_suite(path), 3)
    assert err.value.key == key and fragment in str(err.value)
    assert err.value.file == str(path)


def test_a_sampled_key_outside_its_range_names_the_suites_key(tmp_path):
    path = write_suite(tmp_path, TINY.replace("low: 0.8, high: 1.0}\n  uncertainty.inertia",
                                              "low: -1.0, high: 1.0}\n  uncertainty.inertia"))
    with pytest.raises(ConfigError) as err:
        make_cases(load_suite(path), 3)
    assert err.value.key == "uncertainty.uncertainty.mass"
    assert err.value.file == str(path)


def test_every_entry_of_a_scenario_gets_the_same_samples(tmp_path):
    plan = make_cases(load_suite(write_suite(tmp_path)), 3)["cases"]["circle"]
    draws = {entry: [c.overrides[-2:] for c in cases] for entry, cases in plan.items()}
    assert draws["law34"] == draws["computed_torque"]
    assert len({d for d in draws["law34"]}) == 3
    assert [c.name for c in plan["law34"]] == [f"circle.law34.{i:05d}" for i in range(3)]


def test_a_scenario_waiting_for_a_key_is_said_not_run(tmp_path):
    waits = TINY + ("  gear:\n    config: elbow\n    requires: a key not built yet\n"
                    "    set: {plant.not_a_key_yet: 1.0}\n")
    plan = make_cases(load_suite(write_suite(tmp_path, waits)), 2)
    assert set(plan["cases"]) == {"circle", "singular"}
    assert plan["waiting"]["gear"].startswith("needs a key not built yet (")
