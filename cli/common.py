"""Helpers shared by the CLI commands: JSON printing and option types."""

from __future__ import annotations

import json
from typing import Any

import click

from ecotai.record.jsonable import to_jsonable


def echo_json(obj: Any) -> None:
    """Print ``obj`` as indented JSON (NumPy values converted, NaN/inf as null)."""
    click.echo(json.dumps(to_jsonable(obj), indent=2))


def parse_int_range(text: str, name: str) -> list[int]:
    """Parse ``"0-4"``, ``"0,2,3"`` or ``"1"`` into a list of ints."""
    out: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                a, b = part.split("-", 1)
                lo, hi = int(a), int(b)
                if hi < lo:
                    raise ValueError
                out.extend(range(lo, hi + 1))
            elif part:
                out.append(int(part))
    except ValueError:
        raise click.BadParameter(f"{text!r} is not a list like 0-4 or 0,2,3", param_hint=name) from None
    if not out:
        raise click.BadParameter("empty list", param_hint=name)
    return out


def parse_float_list(text: str, name: str) -> list[float]:
    """Parse ``"50,100,200"`` into a list of floats."""
    try:
        vals = [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise click.BadParameter(f"{text!r} is not a comma-separated list of numbers", param_hint=name) from None
    if not vals:
        raise click.BadParameter("empty list", param_hint=name)
    return vals
