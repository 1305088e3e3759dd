"""Typed configuration: one dataclass per component is the single source of each default.

Each field is declared with :func:`param`, which records a one-line doc and its valid range. The same
dataclass is filled from a node's ``~params``, from ``config/*.yaml`` or from keyword arguments, and
every route validates the values and names the offending parameter and its source.
"""
from __future__ import annotations

import dataclasses
import math
import os
from typing import Any, Mapping, Type, TypeVar

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value is missing, unknown, mistyped or out of range."""


def param(default: Any, doc: str, *, lo: float | None = None, hi: float | None = None,
          lo_open: bool = False, choices: tuple | None = None) -> Any:
    """A dataclass field with a doc string and bounds (inclusive unless ``lo_open``)."""
    meta = {"doc": doc, "lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices}
    if isinstance(default, (list, dict)):
        return dataclasses.field(default_factory=lambda d=default: type(d)(d), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def field_docs(cls: type) -> dict[str, str]:
    return {f.name: f.metadata.get("doc", "") for f in dataclasses.fields(cls)}


def _coerce(cls_name: str, f: dataclasses.Field, value: Any, source: str) -> Any:
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    where = f"{source}: parameter '{f.name}'"
    kind = type(default)
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} = {value!r}: expected true or false")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{where} = {value!r}: expected an integer")
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} = {value!r}: expected a number")
        value = float(value)
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} = {value!r}: expected a string")
        return value
    if kind is list:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} = {value!r}: expected a list")
        return list(value)
    return value


def _check_range(f: dataclasses.Field, value: Any, source: str) -> None:
    where = f"{source}: parameter '{f.name}' = {value!r}"
    m = f.metadata
    if m.get("choices") is not None and value not in m["choices"]:
        raise ConfigError(f"{where}: must be one of {list(m['choices'])}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        lo, hi = m.get("lo"), m.get("hi")
        if lo is not None and (value <= lo if m.get("lo_open") else value < lo):
            raise ConfigError(f"{where}: must be {'>' if m.get('lo_open') else '>='} {lo}")
        if hi is not None and value > hi:
            raise ConfigError(f"{where}: must be <= {hi}")
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{where}: must be finite")


def validate(obj: Any, source: str = "") -> None:
    """Checks every field of a config dataclass instance against its declared range."""
    source = source or type(obj).__name__
    for f in dataclasses.fields(obj):
        _check_range(f, getattr(obj, f.name), source)


def from_mapping(cls: Type[T], mapping: Mapping[str, Any] | None, source: str,
                 ignore: tuple[str, ...] = ()) -> T:
    """Builds ``cls`` from a mapping; unknown keys, wrong types and bad ranges raise ConfigError."""
    mapping = dict(mapping or {})
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(k for k in mapping if k not in fields and k not in ignore)
    if unknown:
        raise ConfigError(f"{source}: unknown parameter(s) {unknown}; known: {sorted(fields)}")
    kwargs = {k: _coerce(cls.__name__, fields[k], v, source) for k, v in mapping.items() if k in fields}
    obj = cls(**kwargs)
    validate(obj, source)
    return obj


def load_yaml(cls: Type[T], path: str | os.PathLike) -> T:
    """Reads a commented ``config/*.yaml`` file into ``cls``."""
    path = os.fspath(path)
    try:
        with open(path, "r", encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of parameter names to values")
    return from_mapping(cls, data, path)


def to_dict(obj: Any) -> dict[str, Any]:
    return dataclasses.asdict(obj)


def commented_yaml(cls: type, title: str) -> str:
    """The defaults of ``cls`` as YAML with each field's doc as a comment (config/*.yaml files)."""
    lines = [f"# {title}", f"# Defaults of {cls.__module__}.{cls.__name__}; "
             "a test checks that this file and the dataclass agree.", ""]
    defaults = cls()
    for f in dataclasses.fields(cls):
        m = f.metadata
        bounds = []
        if m.get("choices") is not None:
            bounds.append("one of " + ", ".join(map(str, m["choices"])))
        if m.get("lo") is not None:
            bounds.append(f"{'>' if m.get('lo_open') else '>='} {m['lo']}")
        if m.get("hi") is not None:
            bounds.append(f"<= {m['hi']}")
        suffix = f" [{'; '.join(bounds)}]" if bounds else ""
        lines.append(f"# {m.get('doc', '')}{suffix}")
        lines.append(yaml.safe_dump({f.name: getattr(defaults, f.name)}, default_flow_style=True,
                                    width=1000).strip().strip("{}"))
    return "\n".join(lines) + "\n"
