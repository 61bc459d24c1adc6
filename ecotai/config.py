"""Loading frozen parameter dataclasses from TOML, with validation at the edge.

A parameter dataclass declares each field's unit and allowed range in the
field's metadata::

    @dataclass(frozen=True)
    class Body:
        mass_kg: float = param(1550.0, "kg", low=0.0, low_open=True)
        \"\"\"Curb mass plus driver [kg].\"\"\"

``load_dataclass(Body, mapping, source="vehicle.toml", prefix="body")`` builds
the object, checks types, ranges and unknown keys, and raises one
``ConfigError`` naming the file, the dotted field and the allowed range.
Nested dataclasses map to TOML tables. Cross-field checks belong in a
``validate(self, source)`` method of the dataclass, called after the build.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

from ecotai.errors import ConfigError

T = TypeVar("T")


def param(
    default: Any = dataclasses.MISSING,
    unit: str = "-",
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """A dataclass field with a unit and an allowed range in its metadata."""
    meta = {
        "unit": unit,
        "low": low,
        "high": high,
        "low_open": low_open,
        "high_open": high_open,
        "choices": choices,
    }
    if isinstance(default, (list, dict)):
        raise TypeError("use a tuple for sequence defaults (frozen dataclasses)")
    return dataclasses.field(default=default, metadata=meta)


def describe_range(meta: Mapping[str, Any]) -> str | None:
    """Human-readable allowed range of a field with its unit, e.g. ``> 0 and <= 5000 kg``.

    The unit is what the user writes in the file, so an error reads in the file's terms;
    dimensionless fields (unit ``-``) show the bare numbers.
    """
    if meta.get("choices"):
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    low, high = meta.get("low"), meta.get("high")
    if low is None and high is None:
        return None
    parts = []
    if low is not None:
        parts.append(f"{'>' if meta.get('low_open') else '>='} {low:g}")
    if high is not None:
        parts.append(f"{'<' if meta.get('high_open') else '<='} {high:g}")
    unit = meta.get("unit") or "-"
    return " and ".join(parts) + ("" if unit == "-" else f" {unit}")


def check_range(value: float, meta: Mapping[str, Any]) -> bool:
    """True when a scalar value lies within the field's allowed range."""
    if isinstance(value, float) and not math.isfinite(value):
        return False
    low, high = meta.get("low"), meta.get("high")
    if low is not None and (value <= low if meta.get("low_open") else value < low):
        return False
    if high is not None and (value >= high if meta.get("high_open") else value > high):
        return False
    return True


def read_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a missing or malformed file raises ``ConfigError``."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(p), "<file>", "no such file")
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(p), "<file>", f"malformed TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(str(p), "<file>", "not a UTF-8 text file") from None


def _coerce_scalar(value: Any, typ: Any, source: str, name: str) -> Any:
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(source, name, f"expected a number, got {value!r}")
        return float(value)
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(source, name, f"expected an integer, got {value!r}")
        return value
    if typ is bool:
        if not isinstance(value, bool):
            raise ConfigError(source, name, f"expected true or false, got {value!r}")
        return value
    if typ is str:
        if not isinstance(value, str):
            raise ConfigError(source, name, f"expected a string, got {value!r}")
        return value
    raise TypeError(f"unsupported field type {typ!r} for {name}")


def _coerce(value: Any, typ: Any, meta: Mapping[str, Any], source: str, name: str) -> Any:
    origin = typing.get_origin(typ)
    args = typing.get_args(typ)
    if dataclasses.is_dataclass(typ):
        if not isinstance(value, Mapping):
            raise ConfigError(source, name, f"expected a table, got {value!r}")
        return load_dataclass(typ, value, source=source, prefix=name)
    if origin is typing.Union or origin is types.UnionType:
        non_none = [a for a in args if a is not type(None)]
        if value is None:
            return None
        return _coerce(value, non_none[0], meta, source, name)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(source, name, f"expected a list, got {value!r}")
        elem = args[0] if args else float
        if len(args) == 2 and args[1] is Ellipsis or len(args) == 1:
            out = tuple(_coerce(v, elem, meta, source, f"{name}[{i}]") for i, v in enumerate(value))
        else:
            if len(value) != len(args):
                raise ConfigError(source, name, f"expected {len(args)} values, got {len(value)}")
            out = tuple(
                _coerce(v, a, meta, source, f"{name}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True))
            )
        return out
    try:
        out = _coerce_scalar(value, typ, source, name)
    except ConfigError as exc:  # a wrong type: say what would be accepted
        if exc.allowed is not None or describe_range(meta) is None:
            raise
        raise ConfigError(source, name, exc.problem, describe_range(meta)) from None
    if meta.get("choices") and out not in meta["choices"]:
        raise ConfigError(source, name, f"{out!r} is not allowed", describe_range(meta))
    if isinstance(out, (int, float)) and not isinstance(out, bool) and not check_range(out, meta):
        raise ConfigError(source, name, f"{out!r} is out of range", describe_range(meta))
    return out


def load_dataclass(cls: type[T], mapping: Mapping[str, Any], *, source: str, prefix: str = "",
                   base: T | None = None) -> T:
    """Build dataclass ``cls`` from a TOML mapping, validating every field.

    Missing keys take the field default (a field without a default is
    required); unknown keys are an error, so a typo never passes silently.
    A nested table overrides its field's default instance, not the class's defaults
    (``base``: a ``[problem]`` table with one key keeps the other values the
    controller's ``EcoSettings.problem`` sets).
    """
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    dotted = (lambda k: f"{prefix}.{k}") if prefix else (lambda k: k)
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        raise ConfigError(source, dotted(unknown[0]), "unknown key", "one of " + ", ".join(sorted(fields)))
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        if name in mapping:
            d = f.default
            if dataclasses.is_dataclass(d) and not isinstance(d, type) and isinstance(mapping[name], Mapping):
                kwargs[name] = load_dataclass(type(d), mapping[name], source=source, prefix=dotted(name), base=d)
            else:
                kwargs[name] = _coerce(mapping[name], hints[name], f.metadata, source, dotted(name))
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(source, dotted(name), "required key is missing")
    obj = dataclasses.replace(base, **kwargs) if base is not None else cls(**kwargs)
    validate = getattr(obj, "validate", None)
    if callable(validate):
        try:
            validate(source)
        except ConfigError as exc:
            # a nested table's cross-field check names its fields bare: prefix the table
            if not prefix or exc.source != source or exc.field.startswith(prefix + "."):
                raise
            raise ConfigError(source, f"{prefix}.{exc.field}", exc.problem, exc.allowed) from None
    return obj


def changed_fields(obj: Any, reference: Any = None, prefix: str = "") -> dict[str, Any]:
    """The fields of dataclass ``obj`` that differ from ``reference`` (default: ``type(obj)()``).

    Keys are dotted paths into nested dataclasses (``planner.horizon_stages``), values
    those of ``obj``; equal fields are left out, so settings at their defaults give ``{}``.
    Used to record which settings a run overrode.
    """
    if reference is None:
        reference = type(obj)()
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        mine, ref = getattr(obj, f.name), getattr(reference, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(mine) and type(mine) is type(ref):
            out.update(changed_fields(mine, ref, key + "."))
        elif mine != ref:
            out[key] = mine
    return out


def load_toml_dataclass(cls: type[T], path: str | Path) -> T:
    """Read a TOML file and build ``cls`` from it (see ``load_dataclass``)."""
    return load_dataclass(cls, read_toml(path), source=str(path))
