"""Typed, validated configuration from TOML: dataclass fields with bounds, errors naming the field.

A config section is a frozen dataclass whose fields carry ``metadata`` made by :func:`field`
(unit, bounds, allowed values, description). :func:`build` turns a plain dict (from TOML) into
the dataclass, rejecting unknown keys and bad values with a :class:`ScenarioError` whose message
names the dotted path and the bad value; :func:`apply_overrides` sets dotted keys in the dict
first (``--set controller.gains.lambda=[60,60,50]``).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from typing import Any

from hydroarm.errors import ScenarioError

__all__ = ["apply_overrides", "build", "field", "parse_value", "to_dict"]


def field(default=dataclasses.MISSING, *, unit: str = "", ge=None, gt=None, le=None, lt=None, choices=None,
          length=None, doc: str = "", default_factory=dataclasses.MISSING):
    """A dataclass field with validation metadata."""
    meta = dict(unit=unit, ge=ge, gt=gt, le=le, lt=lt, choices=choices, length=length, doc=doc)
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _check_number(path: str, x: Any, meta: Mapping) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ScenarioError(f"{path}: expected a number, got {x!r}")
    x = float(x)
    if not math.isfinite(x):
        raise ScenarioError(f"{path}: must be finite, got {x!r}")
    unit = f" [{meta['unit']}]" if meta.get("unit") else ""
    for key, ok, word in (("ge", lambda a, b: a >= b, ">="), ("gt", lambda a, b: a > b, ">"),
                          ("le", lambda a, b: a <= b, "<="), ("lt", lambda a, b: a < b, "<")):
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


def build(cls, data: Mapping[str, Any], path: str = ""):
    """Build dataclass ``cls`` from ``data``; unknown keys and bad values raise ScenarioError."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    prefix = f"{path}." if path else ""
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ScenarioError(f"unknown field {prefix}{unknown[0]}; valid fields: {', '.join(fields)}")
    kwargs = {}
    for name, f in fields.items():
        if name in data:
            kwargs[name] = _convert(prefix + name, data[name], hints[name], f.metadata)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ScenarioError(f"missing field {prefix}{name}")
    try:
        return cls(**kwargs)
    except ScenarioError:
        raise
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"{path or cls.__name__}: {exc}") from None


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
        out[f.name] = v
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
