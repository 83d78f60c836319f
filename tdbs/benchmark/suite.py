"""A benchmark suite: the YAML file that names the controllers, the scenarios and the
uncertainty they are run over (docs/benchmark.md), validated like a run configuration (one
error naming the file, the key and its line).

A suite by bare name (``paper``, ``beyond``) is one tdbs ships (the checkout's ``suites/``
folder, installed as ``tdbs/shipped/suites``), as ``tdbs run elbow`` finds a shipped config.
A scenario's ``config`` is a run configuration (a path relative to the suite's folder, or a
shipped config's name) with the scenario's ``set`` overrides; its controller section is
replaced by each entry's (``tdbs compare``'s rule).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, PositiveFloat, PositiveInt, StringConstraints

from .._yaml import Strict, read_yaml, validate
from ..config import SampledParameter
from ..errors import ConfigError

__all__ = ["Suite", "Scenario", "TuneSettings", "load_suite", "suite_path", "shipped_suites",
           "suite_label"]

#: a scenario's or an entry's name: it names the cases and folders
Name = Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_-]*$")]


class Scenario(Strict):
    """One scenario: a run config, its overrides, and the uncertainty sampled on it."""

    config: str                                  # a run config: a path or a shipped name
    set: dict[str, Any] = {}                     # key.path: value, for every entry and sample
    description: str = ""
    # sampled keys (montecarlo.parameters' form), replacing the suite's; {}: none (1 sample);
    # config: the scenario config's own montecarlo.parameters
    uncertainty: dict[str, SampledParameter] | Literal["config"] | None = None
    # an actuator model of the actuator issue that this scenario needs (docs/benchmark.md):
    # a scenario that names one is reported as waiting for it, not run
    requires: str | None = None


class TuneSettings(Strict):
    """The one tuning budget every entry gets (``tdbs tune``), on the nominal scenario."""

    trials: Annotated[int, Field(ge=0)] = 0      # 0: no tuning, each entry's own gains
    objective: Literal["late", "max"] = "late"   # tdbs tune --objective
    seed: Annotated[int, Field(ge=0)] = 0
    scenario: Name | None = None                 # the nominal scenario; None: the first
    # each trial scored over N samples of the nominal scenario's uncertainty too, its worst
    # (tdbs tune --robust), drawn apart from the samples the benchmark runs; 0: nominal only
    robust: Annotated[int, Field(ge=0)] = 0


class Suite(Strict):
    """A benchmark suite (docs/benchmark.md lists every key with its unit)."""

    name: str | None = None
    description: str = ""
    controllers: list[Name] = Field(min_length=1)   # entries, as tdbs compare --controllers
    # entry → {controller key: value}: its matched gains (docs/comparison.md) or settings
    gains: dict[Name, dict[str, Any]] = {}
    samples: PositiveInt = 20                    # samples of the uncertainty per cell
    seed: Annotated[int, Field(ge=0)] = 0        # sample i of a scenario: rng([seed, i])
    level: Annotated[float, Field(gt=0, lt=1)] = 0.05   # family-wise level of the tests
    tolerance: PositiveFloat | None = None       # [m]: a sample fails beyond it after the
    #                                              transient (None: only a run stopped early)
    uncertainty: dict[str, SampledParameter] = {}   # sampled on every scenario
    scenarios: dict[Name, Scenario] = Field(min_length=1)
    tune: TuneSettings = TuneSettings()
    source: str = ""
    base_dir: str = "."

    @property
    def nominal(self) -> str:
        """The scenario the gains are tuned on."""
        return self.tune.scenario or next(iter(self.scenarios))

    def sampled(self, scenario: str, config=None) -> dict[str, SampledParameter]:
        """The keys sampled on ``scenario`` (``config``: its loaded run config, which
        ``uncertainty: config`` reads)."""
        own = self.scenarios[scenario].uncertainty
        if own == "config":
            if config is None or config.montecarlo is None:
                raise ConfigError("uncertainty: config, and the scenario's config has no "
                                  "montecarlo section", file=self.source,
                                  key=f"scenarios.{scenario}.uncertainty",
                                  hint="give the sampled keys here, or a config with "
                                       "montecarlo.parameters")
            return dict(config.montecarlo.parameters)
        return self.uncertainty if own is None else own

    def config_path(self, scenario: str) -> Path:
        """The scenario's run config: relative to the suite's folder, else a shipped name."""
        from .._shipped import config_path

        text = self.scenarios[scenario].config
        local = Path(self.base_dir) / text
        return local if local.exists() else config_path(text)


def shipped_suites() -> dict[str, Path]:
    """The suites tdbs ships, by name."""
    from .._shipped import _PACKAGE

    for root in (_PACKAGE / "shipped" / "suites", _PACKAGE.parent / "suites"):
        if root.is_dir():
            return {p.stem: p for p in sorted(root.glob("*.yaml"))}
    return {}


def suite_path(text) -> Path:
    """``text`` as a path, or the shipped suite of that name when it is a bare name."""
    path = Path(text)
    if path.name == str(text) and not path.suffix and not path.exists():
        return shipped_suites().get(str(text), path)
    return path


def suite_label(suite: Suite) -> str:
    """How a results file names ``suite``: a shipped suite by its name (its path is only this
    install's), another by the path it was read from."""
    shipped = shipped_suites().get(suite.name)
    if shipped is not None and Path(suite.source).resolve() == shipped.resolve():
        return suite.name
    return suite.source


def load_suite(text) -> Suite:
    """Read and validate a suite (a path or a shipped suite's name).

    Raises:
        ConfigError: naming the file, the key and its line; an entry, a gain's entry or the
            nominal scenario that is not in the suite is named too.
    """
    path = suite_path(text)
    if not path.exists():
        raise ConfigError("is neither a file nor a suite tdbs ships", file=path,
                          hint="shipped suites: " + ", ".join(shipped_suites()))
    data, lines = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError("a benchmark suite is a mapping of keys", file=path,
                          hint="see docs/benchmark.md")
    for internal in ("source", "base_dir"):
        if internal in data:
            raise ConfigError("unknown key", file=path, key=internal)
    data.setdefault("name", path.stem)
    data["source"] = str(path)
    data["base_dir"] = str(path.parent.resolve())
    suite = validate(Suite, data, file=path, lines=lines)
    if len(set(suite.controllers)) != len(suite.controllers):
        raise ConfigError("a controller is named twice", file=path, key="controllers")
    for entry in suite.gains:
        if entry not in suite.controllers:
            raise ConfigError(f"'{entry}' is not among the suite's controllers", file=path,
                              key=f"gains.{entry}", hint="name an entry of 'controllers'")
    if suite.tune.scenario is not None and suite.tune.scenario not in suite.scenarios:
        raise ConfigError(f"'{suite.tune.scenario}' is not a scenario of the suite", file=path,
                          key="tune.scenario", hint="choose from " + ", ".join(suite.scenarios))
    return suite
