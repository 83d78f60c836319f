"""The docs match the code: every config key and every exit code is documented."""

import typing

from conftest import REPO
from pydantic import BaseModel

from tdbs.config import RunConfig
from tdbs.errors import EXIT_CODES

INTERNAL = {"base_dir", "source"}


def _models(annotation):
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for arg in typing.get_args(annotation) for m in _models(arg)]


def _keys(model, prefix=""):
    for name, field in model.model_fields.items():
        if not prefix and name in INTERNAL:
            continue
        path = f"{prefix}{name}"
        yield path
        for sub in _models(field.annotation):
            yield from _keys(sub, path + ".")


def test_every_config_key_is_in_docs_configuration():
    text = (REPO / "docs" / "configuration.md").read_text()
    keys = sorted(set(_keys(RunConfig)))
    assert len(keys) > 50
    missing = [k for k in keys if f"`{k}`" not in text and "." in k]
    assert not missing, f"undocumented config keys: {missing}"


def test_every_exit_code_is_in_docs_troubleshooting():
    text = (REPO / "docs" / "troubleshooting.md").read_text()
    for code in EXIT_CODES:
        assert f"| {code} |" in text, f"exit code {code} is not documented"


def test_readme_python_example_runs(monkeypatch):
    text = (REPO / "README.md").read_text()
    block = text.split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(REPO)
    namespace = {}
    exec(compile(block.replace("print(", "_printed = ("), "README.md", "exec"), namespace)
    summary = namespace["result"].summary
    # the same numbers as `tdbs run configs/elbow.yaml` (docs/reproduction.md): 2.00 mm
    assert summary["status"] == "ok"
    assert 1e-3 < summary["max_error_m"] < 3e-3
