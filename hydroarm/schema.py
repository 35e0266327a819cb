"""Typed, validated configuration from TOML: dataclass fields with bounds, errors naming the field.

A config section is a frozen dataclass whose fields carry ``metadata`` made by :func:`field`
(unit, bounds, allowed values, description). :func:`build` turns a plain dict (from TOML) into
the dataclass, rejecting unknown keys and bad values with a :class:`ScenarioError` whose message
names the dotted path and the bad value; :func:`apply_overrides` sets dotted keys in the dict
first (``--set controller.gains.lambda=[60,60,50]``). :func:`validate` checks and normalises the
fields of an instance built in Python (a frozen dataclass calls it from ``__post_init__``), so a
record is valid however it was made.

Field options beyond bounds: ``key`` (the dict key when the attribute name cannot be it, e.g.
``lambda``), ``per_joint`` (three values, one per joint; one number stands for all three; errors
name the joint; ``unit`` may then be a tuple of three units), ``inf_ok`` (+inf is accepted, e.g.
"no filter").
"""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
import typing
from collections.abc import Mapping
from typing import Any

from hydroarm.errors import ScenarioError

__all__ = ["apply_overrides", "build", "resolve_shipped", "field", "parse_value", "to_dict", "validate"]


def field(default=dataclasses.MISSING, *, unit: str | tuple[str, ...] = "", ge=None, gt=None, le=None, lt=None,
          choices=None, length=None, doc: str = "", default_factory=dataclasses.MISSING, key: str | None = None,
          per_joint: bool = False, inf_ok: bool = False):
    """A dataclass field with validation metadata (options: module docstring)."""
    meta = dict(unit=unit, ge=ge, gt=gt, le=le, lt=lt, choices=choices, length=3 if per_joint else length, doc=doc,
                key=key, per_joint=per_joint, inf_ok=inf_ok)
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


_BOUNDS = (("ge", operator.ge, ">="), ("gt", operator.gt, ">"), ("le", operator.le, "<="), ("lt", operator.lt, "<"))


def _check_number(path: str, x: Any, meta: Mapping) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ScenarioError(f"{path}: expected a number, got {x!r}")
    x = float(x)
    if x == math.inf and meta.get("inf_ok"):
        return x
    if not math.isfinite(x):
        raise ScenarioError(f"{path}: must be finite, got {x!r}")
    unit = f" [{meta['unit']}]" if meta.get("unit") else ""
    for key, ok, word in _BOUNDS:
        bound = meta.get(key)
        if bound is not None and not ok(x, bound):
            raise ScenarioError(f"{path}: must be {word} {bound:g}{unit}, got {x:g}")
    return x


def _convert(path: str, value: Any, tp, meta: Mapping):
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is typing.Union or (origin is not None and str(origin) == "<class 'types.UnionType'>"):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _convert(path, value, inner[0], meta)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{path}: expected a table, got {value!r}")
        return build(tp, value, path)
    if tp is float:
        return _check_number(path, value, meta)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{path}: expected an integer, got {value!r}")
        _check_number(path, value, meta)
        return int(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{path}: expected true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{path}: expected a string, got {value!r}")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ScenarioError(f"{path}: {value!r} is not one of {', '.join(map(repr, choices))}")
        return value
    if origin is tuple and meta.get("per_joint"):
        return _per_joint(path, value, args[0], meta)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ScenarioError(f"{path}: expected a list, got {value!r}")
        n = meta.get("length")
        if n is not None and len(value) != n:
            raise ScenarioError(f"{path}: expected {n} values, got {len(value)} ({list(value)!r})")
        item = args[0]
        return tuple(_convert(f"{path}[{i}]", v, item, meta) for i, v in enumerate(value))
    if origin is dict or tp is dict:
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{path}: expected a table, got {value!r}")
        return dict(value)
    raise TypeError(f"unsupported config type {tp!r} at {path}")  # programming error


def _per_joint(path: str, value: Any, item, meta: Mapping) -> tuple:
    """Three values (joints 1, 2, 3), one number broadcast to all three."""
    if hasattr(value, "tolist"):  # a numpy array or scalar
        value = value.tolist()
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value,) * 3
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ScenarioError(f"{path}: expected 3 numbers (joints 1, 2, 3) or one number, got {value!r}")
    units = meta.get("unit")
    out = []
    for i, v in enumerate(value):
        m = dict(meta, unit=units[i]) if isinstance(units, tuple) else meta
        out.append(_convert(f"{path}[{i}] (joint {i + 1})", v, item, {**m, "per_joint": False}))
    return tuple(out)


@functools.cache
def _hints(cls) -> dict:
    """The evaluated field types of ``cls`` (evaluating them is most of the cost of a build)."""
    return typing.get_type_hints(cls)


def _key(f: dataclasses.Field) -> str:
    return f.metadata.get("key") or f.name


def build(cls, data: Mapping[str, Any], path: str = ""):
    """Build dataclass ``cls`` from ``data``; unknown keys and bad values raise ScenarioError."""
    hints = _hints(cls)
    fields = {_key(f): f for f in dataclasses.fields(cls)}
    prefix = f"{path}." if path else ""
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ScenarioError(f"unknown field {prefix}{unknown[0]}; valid fields: {', '.join(fields)}")
    kwargs = {}
    for key, f in fields.items():
        if key in data:
            kwargs[f.name] = _convert(prefix + key, data[key], hints[f.name], f.metadata)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ScenarioError(f"missing field {prefix}{key}")
    try:
        return cls(**kwargs)
    except ScenarioError:
        raise
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"{path or cls.__name__}: {exc}") from None


def validate(obj, path: str = "") -> None:
    """Check every field of dataclass instance ``obj`` against its metadata and store the normalised
    value (lists to tuples, ints to floats, one number to three for ``per_joint``), as :func:`build`
    would; a bad value raises ScenarioError. Fields holding a dataclass instance are left as they are
    (that instance checked itself)."""
    hints = _hints(type(obj))
    prefix = f"{path}." if path else ""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            continue
        object.__setattr__(obj, f.name, _convert(prefix + _key(f), value, hints[f.name], f.metadata))


def to_dict(obj) -> dict:
    """A dataclass as a TOML-ready dict (tuples to lists, None fields dropped)."""
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if v is None:
            continue
        if dataclasses.is_dataclass(v):
            v = to_dict(v)
        elif isinstance(v, tuple):
            v = list(v)
        out[_key(f)] = v
    return out


def parse_value(text: str):
    """A ``--set`` value: TOML syntax (``3``, ``1e-3``, ``[60, 60, 50]``, ``true``, ``"x"``), else a string."""
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(data: dict, overrides: Mapping[str, Any] | None) -> dict:
    """Copy of ``data`` with dotted keys set, e.g. ``{"controller.gains.lambda": [60, 60, 50]}``."""
    import copy

    out = copy.deepcopy(data)
    for key, value in (overrides or {}).items():
        parts = key.split(".")
        if not all(parts):
            raise ScenarioError(f"bad override key {key!r}: expected dotted names like controller.name")
        node = out
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ScenarioError(f"bad override key {key!r}: {part!r} is a value, not a table")
            node = child
        node[parts[-1]] = value
    return out


def resolve_shipped(name_or_path, folder, what: str):
    """A configuration file: a path (anything ending in ``.toml`` or existing), else the shipped
    ``folder/<name>.toml``; ScenarioError listing the shipped names otherwise. ``what`` names the
    kind in the message (``"study"``, ``"tune"``)."""
    from pathlib import Path

    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    shipped = Path(folder) / f"{name_or_path}.toml"
    if shipped.is_file():
        return shipped
    names = ", ".join(sorted(q.stem for q in Path(folder).glob("*.toml")))
    raise ScenarioError(f"unknown {what} {str(name_or_path)!r}: not a file; shipped {what} files: {names}")
