"""Strict loading of YAML into frozen dataclasses.

A config section is a frozen dataclass; :func:`build` turns a mapping into it, checking that every
key is known, every value has the annotated type, and every number lies in the range given in the
field's metadata (``field(metadata={"min": 0.0})``; keys ``min``, ``max``, ``gt``, ``lt``). Errors
name the dotted key and the file, e.g. ``configs/x.yaml: vehicle.mass_kg: must be > 0, got -1``.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

import yaml

from pipeline.errors import ConfigError

T = TypeVar("T")


#: libyaml's loader where PyYAML has it (6 × faster on configs/default.yaml, the same data)
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def parse_yaml(text: str) -> Any:
    """``yaml.safe_load`` with libyaml when available (raises ``yaml.YAMLError``)."""
    return yaml.load(text, Loader=_YAML_LOADER)  # noqa: S506 - a safe loader


@functools.cache
def type_hints(cls: type) -> dict[str, Any]:
    """``typing.get_type_hints(cls)``, once per class (every config load asks for each section's;
    resolving them was a third of a load)."""
    return get_type_hints(cls)


def load_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path`` (a copy: the caller may change it).

    Text parsed before is not parsed again (:func:`_parse_mapping`): every stage and test loads
    ``configs/default.yaml``.

    Raises ConfigError on a missing file, invalid YAML or a top level that is not a mapping.
    """
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: config file not found") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot read config file: {e.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text (UTF-8) YAML file") from None
    try:
        data = _parse_mapping(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ConfigError(f"{path}: invalid YAML{where}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping, got {type(data).__name__}")
    return copy.deepcopy(data)


@functools.lru_cache(maxsize=32)
def _parse_mapping(text: str) -> Any:
    """The YAML document ``text`` ({} if empty), remembered by its text (the same text, the
    same data; a default.yaml parse is 2.5 ms, its copy 0.2)."""
    data = parse_yaml(text)
    return {} if data is None else data


def deep_merge(base: Mapping[str, Any], overlay: Mapping[str, Any]) -> dict[str, Any]:
    """Recursively overlay ``overlay`` on ``base`` (mappings merge, everything else replaces)."""
    out = dict(base)
    for key, value in overlay.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _convert(value: Any, tp: Any, key: str, where: str) -> Any:
    origin = get_origin(tp)
    if tp is Any:
        return value
    if origin in (Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, key, where)
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError(
            errors[0] if len(errors) == 1 else f"{where}: {key}: invalid value {value!r}"
        )
    if origin is Literal:
        allowed = get_args(tp)
        if value not in allowed:
            raise ConfigError(f"{where}: {key}: must be one of {list(allowed)}, got {value!r}")
        return value
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: {key}: must be a mapping, got {type(value).__name__}")
        return build(tp, value, where, prefix=key)  # type: ignore[arg-type]
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: {key}: must be a list, got {type(value).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{key}[{i}]", where) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{where}: {key}: must have {len(args)} elements, got {len(value)}")
        return tuple(
            _convert(v, a, f"{key}[{i}]", where) for i, (v, a) in enumerate(zip(value, args))
        )
    if origin in (dict, Mapping, typing.Mapping):
        ktype, vtype = get_args(tp)
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: {key}: must be a mapping, got {type(value).__name__}")
        return {
            _convert(k, ktype, f"{key}", where): _convert(v, vtype, f"{key}.{k}", where)
            for k, v in value.items()
        }
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: {key}: must be true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: {key}: must be an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: {key}: must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: {key}: must be finite, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: {key}: must be a string, got {value!r}")
        return value
    raise TypeError(f"unsupported config type {_type_name(tp)} for {key}")


def _check_range(value: Any, meta: Mapping[str, Any], key: str, where: str) -> None:
    if value is None or not meta:
        return
    items = value if isinstance(value, tuple) else (value,)
    for v in items:
        if not isinstance(v, (int, float)):
            continue
        if "min" in meta and v < meta["min"]:
            raise ConfigError(f"{where}: {key}: must be >= {meta['min']}, got {v}")
        if "max" in meta and v > meta["max"]:
            raise ConfigError(f"{where}: {key}: must be <= {meta['max']}, got {v}")
        if "gt" in meta and not v > meta["gt"]:
            raise ConfigError(f"{where}: {key}: must be > {meta['gt']}, got {v}")
        if "lt" in meta and not v < meta["lt"]:
            raise ConfigError(f"{where}: {key}: must be < {meta['lt']}, got {v}")


def build(cls: type[T], data: Mapping[str, Any], where: str, prefix: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, validating keys, types and ranges.

    Parameters
    ----------
    cls : type
        A dataclass type; nested dataclass fields are built recursively.
    data : Mapping
        Values by field name; missing fields take their defaults.
    where : str
        Name of the source (a file path) used in error messages.
    prefix : str
        Dotted key of ``data`` inside the whole config, for error messages.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: {prefix or 'config'}: must be a mapping")
    hints = type_hints(cls)  # type: ignore[arg-type]
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    dotted = (prefix + ".") if prefix else ""
    unknown = [k for k in data if k not in fields]
    if unknown:
        raise ConfigError(
            f"{where}: {dotted}{unknown[0]}: unknown key (known: {', '.join(fields)})"
        )
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        key = dotted + name
        if name in data:
            value = _convert(data[name], hints[name], key, where)
        elif f.default is not dataclasses.MISSING:
            value = f.default
        elif f.default_factory is not dataclasses.MISSING:
            value = f.default_factory()
        else:
            raise ConfigError(f"{where}: {key}: required key is missing")
        _check_range(value, f.metadata, key, where)
        kwargs[name] = value
    obj = cls(**kwargs)
    check = getattr(obj, "validate", None)
    if callable(check):
        try:
            check()
        except ValueError as e:
            raise ConfigError(f"{where}: {prefix + ': ' if prefix else ''}{e}") from None
    return obj


def to_plain(obj: Any) -> Any:
    """Dataclasses/tuples → plain dicts/lists suitable for ``yaml.safe_dump``."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_plain(v) for k, v in obj.items()}
    return obj
