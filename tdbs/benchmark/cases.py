"""The cases of a benchmark suite: each scenario's config and overrides, each entry's gains,
the samples of the uncertainty (sample i of a scenario draws from ``rng([seed, i])``, the
same for every entry), each error said as the suite's key that caused it."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import ConfigError
from . import _studies
from .suite import Suite

__all__ = ["make_cases"]


def _strings(pairs) -> list[str]:
    return [f"{k}={json.dumps(v)}" for k, v in pairs]


def _sampled(spec: dict, seed: int, samples: int) -> list[tuple]:
    """The sampled overrides of each sample of a scenario sampling ``spec`` (one empty
    sample when it samples nothing): sample i draws from ``rng([seed, i])``, the same for
    every entry."""
    from ..config import MonteCarloConfig

    if not spec:
        return [()]
    mc = MonteCarloConfig(parameters=spec)
    return [tuple(_studies.sample_values(mc, seed, i).items()) for i in range(samples)]


def _check_sampled(suite: Suite, scenario: str, path: Path, fixed) -> dict:
    """The keys sampled on ``scenario``, each checked: both bounds are valid values of the
    scenario's config."""
    from ..config import load_config

    spec = suite.sampled(scenario, load_config(path, fixed))
    where = ("uncertainty" if suite.scenarios[scenario].uncertainty is None
             else f"scenarios.{scenario}.uncertainty")
    for key, p in spec.items():
        for bound in (p.low, p.high):
            try:
                load_config(path, [*fixed, (key, bound)])
            except ConfigError as exc:
                raise ConfigError(f"{bound} is not a valid value of {path.name}: {exc.message}",
                                  file=suite.source, key=f"{where}.{key}",
                                  hint="sample a numeric key of the run configuration, "
                                       "within its valid range") from None
    return spec


def _entry_sets(suite: Suite, gains: dict) -> list[str]:
    """``ENTRY.key=value`` of every entry's gains (:func:`tdbs.compare.make_cases`' form)."""
    out = []
    for entry in suite.controllers:
        for key, value in gains.get(entry, {}).items():
            out.append(f"{entry}.{key}={json.dumps(value)}")
    return out


def _scenario_cases(suite: Suite, scenario: str, gains: dict):
    """The entries' cases of one scenario (no sample yet), and the scenario's config path."""
    path = suite.config_path(scenario)
    sets = _strings(suite.scenarios[scenario].set.items())
    try:
        cases = _studies.entry_cases(path, suite.controllers, [*sets, *_entry_sets(suite,
                                                                                   gains)])
    except ConfigError as exc:
        raise _suite_error(suite, scenario, exc) from None
    return cases, path


def _suite_error(suite: Suite, scenario: str, exc: ConfigError,
                 entry: str | None = None) -> ConfigError:
    """An error of a scenario's config, its overrides or an entry's gains, as the suite's
    key that caused it: ``scenarios.S.set.KEY``, ``gains.ENTRY.KEY``, ``controllers`` or
    ``scenarios.S.config``."""
    key, message = exc.key or "", exc.message.removeprefix("from --set: ")
    gain = key.removeprefix("controller.")
    if key == "--controllers":
        where = "controllers"
    elif key in suite.scenarios[scenario].set:
        where = f"scenarios.{scenario}.set.{key}"
    elif entry is not None and key.startswith("controller.") and gain in suite.gains.get(
            entry, {}):
        where = f"gains.{entry}.{gain}"
    elif not key:
        where = f"scenarios.{scenario}.config"
    else:                                           # a key of the scenario's config itself
        where = f"scenarios.{scenario}.config"
        message = f"{Path(exc.file or '').name}: key '{key}': {message}"
    return ConfigError(message, file=suite.source, key=where, hint=exc.hint)


def make_cases(suite: Suite, samples: int, gains: dict | None = None) -> dict:
    """Every case of the benchmark: ``{scenario: {entry: [cases by sample]}}``, and the
    scenarios waiting for a model (their ``requires`` and why). ``gains``: each entry's
    ``{controller key: value}`` (None: the suite's matched gains)."""
    gains = _matched(suite) if gains is None else gains
    from ..config import load_config

    plan, waiting = {}, {}
    for scenario, spec in suite.scenarios.items():
        try:
            cases, path = _scenario_cases(suite, scenario, gains)
        except ConfigError as exc:
            if spec.requires:                 # its keys do not exist yet: said, not run
                waiting[scenario] = f"needs {spec.requires} ({exc.message})"
                continue
            raise
        for entry, case in zip(suite.controllers, cases, strict=True):
            try:                          # each entry's section and gains, before any run
                load_config(case.config, case.overrides)
            except ConfigError as exc:
                if spec.requires:
                    waiting[scenario] = f"needs {spec.requires} ({exc.message})"
                    break
                raise _suite_error(suite, scenario, exc, entry) from None
        if scenario in waiting:
            continue
        sampled = _check_sampled(suite, scenario, path, cases[0].overrides)
        draws = _sampled(sampled, suite.seed, samples)
        plan[scenario] = {case.name: [
            _studies.Case(case.config, case.overrides + draw, f"{scenario}.{case.name}.{i:05d}")
            for i, draw in enumerate(draws)] for case in cases}
    return {"cases": plan, "waiting": waiting}


def _matched(suite: Suite) -> dict:
    """Each entry's gains before tuning: the suite's ``gains`` (its matched gains)."""
    return {entry: dict(suite.gains.get(entry, {})) for entry in suite.controllers}
