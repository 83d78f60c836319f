"""Safe YAML reading and schema validation with errors that name file, key path and line."""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from .errors import ConfigError, TdbsError


class Strict(BaseModel):
    """Base of every schema: unknown keys are errors, values are frozen after validation."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def read_yaml(path: Path, error: type[TdbsError] = ConfigError) -> tuple[Any, dict]:
    """Load a YAML file with the safe loader.

    Returns:
        The data and a map from key path (tuple) to 1-based line number, used to point
        errors at the line of the offending key.
    """
    path = Path(path)
    if not path.is_file():
        raise error("file not found", file=path, hint="check the path; relative paths are "
                    "resolved from the folder of the file that names them")
    text = path.read_text(encoding="utf-8")
    try:
        data = yaml.safe_load(text)
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark, context = exc.problem_mark, exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        if context is not None and exc.context:
            where += f"{exc.context} at line {context.line + 1}: "
        raise error(f"YAML syntax error: {where}{exc.problem}", file=path,
                    hint="fix the YAML syntax at that place") from None
    except yaml.YAMLError as exc:
        raise error(f"YAML error: {exc}", file=path) from None
    lines: dict = {}
    if node is not None:
        _index_lines(node, (), lines)
    return ({} if data is None else data), lines


def _index_lines(node, prefix, lines) -> None:
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            path = prefix + (key_node.value,)
            lines[path] = key_node.start_mark.line + 1
            _index_lines(value_node, path, lines)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            lines[prefix + (i,)] = item.start_mark.line + 1
            _index_lines(item, prefix + (i,), lines)


def validate(schema: type[BaseModel], data: Any, *, file=None, lines=None,
             error: type[TdbsError] = ConfigError, prefix: str = "", overridden=()):
    """Validate ``data`` against ``schema``; on failure raise one ``error`` for the first problem.

    The message names the key path, the line (when the data came from a file; "from --set"
    when the key was given in ``overridden``), the bad value, and for an unknown key the
    closest valid key.
    """
    try:
        return schema.model_validate(data)
    except ValidationError as exc:
        raise _translate(schema, exc, file=file, lines=lines or {}, error=error,
                         prefix=prefix, overridden=overridden) from None


def _clean_loc(schema, loc) -> tuple:
    """Drop the tags pydantic puts in the path of a discriminated union (``circle`` in
    ``trajectory.circle.radius``), so the path is the one a user writes."""
    out, model = [], schema
    for part in loc:
        if isinstance(part, str) and (part.startswith("function-") or "[" in part):
            continue
        members = _models_in(model)
        if len(members) > 1 and isinstance(part, str):
            tagged = [m for m in members if part not in m.model_fields and
                      _tag_of(m) == part]
            if tagged:
                model = tagged[0]
                continue
        if len(members) >= 1 and isinstance(part, str):
            owner = next((m for m in members if part in m.model_fields), None)
            out.append(part)
            model = owner.model_fields[part].annotation if owner else None
        else:
            out.append(part)
            model = _item_type(model)
    return tuple(out)


def _models_in(annotation) -> list:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    found = []
    for arg in getattr(annotation, "__args__", ()) or ():
        found += _models_in(arg)
    return found


def _tag_of(model) -> str | None:
    field = model.model_fields.get("type")
    args = getattr(field.annotation, "__args__", ()) if field else ()
    return args[0] if len(args) == 1 and isinstance(args[0], str) else None


def _item_type(annotation):
    args = getattr(annotation, "__args__", ()) or ()
    return args[-1] if args else None


def _translate(schema, exc: ValidationError, *, file, lines, error, prefix, overridden=()):
    errors = exc.errors()
    # an unknown key is most often a misspelt one: report it before the key it misses
    err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    loc = _clean_loc(schema, err["loc"])
    key = ".".join(str(p) for p in loc)
    if prefix:
        key = f"{prefix}.{key}" if key else prefix
    from_set = any(loc[:len(k)] == k for k in overridden)
    line = None if from_set else (lines.get(loc) or _nearest_line(loc, lines))
    where = "from --set: " if from_set else (f"line {line}: " if line and file else "")
    kind = err["type"]
    if kind == "extra_forbidden":
        valid = _fields_at(schema, loc[:-1])
        close = difflib.get_close_matches(str(loc[-1]), valid, n=1, cutoff=0.5)
        hint = (f"did you mean '{close[0]}'?" if close else
                f"valid keys here: {', '.join(sorted(valid))}" if valid else None)
        return error(f"{where}unknown key", file=file, key=key, hint=hint)
    if kind == "missing":
        return error(f"{where}required key is missing", file=file, key=key,
                     hint="add it; docs/configuration.md lists every key")
    value = err.get("input")
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    got = "" if isinstance(value, dict) else f" (got {value!r})"
    return error(f"{where}{msg}{got}", file=file, key=key or None)


def _nearest_line(loc, lines):
    for n in range(len(loc) - 1, 0, -1):
        if loc[:n] in lines:
            return lines[loc[:n]]
    return None


def _fields_at(schema, loc) -> list[str]:
    """Names of the fields valid at key path ``loc`` inside ``schema`` (best effort)."""
    annotation = schema
    for part in loc:
        members = _models_in(annotation)
        owner = next((m for m in members if part in m.model_fields), None)
        if owner is not None:
            annotation = owner.model_fields[part].annotation
        elif any(_tag_of(m) == part for m in members):
            annotation = next(m for m in members if _tag_of(m) == part)
        else:  # a dict key or a list index: go to the value type
            annotation = _container_value(annotation)
    return sorted({f for m in _models_in(annotation) for f in m.model_fields})


def _container_value(annotation):
    """The value type of dict[K, V] / list[V] inside ``annotation`` (unions looked through)."""
    import typing

    origin = typing.get_origin(annotation)
    if origin in (dict, list, tuple):
        return typing.get_args(annotation)[-1]
    for arg in typing.get_args(annotation):
        found = _container_value(arg)
        if found is not None:
            return found
    return None
