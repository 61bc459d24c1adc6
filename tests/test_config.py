"""The TOML-to-dataclass loader: types, ranges, unknown keys, nesting."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from ecotai.config import load_dataclass, param
from ecotai.errors import ConfigError


@dataclass(frozen=True)
class Inner:
    capacity_ah: float = param(8.0, "A h", low=0.0, low_open=True)
    """Capacity [A h]."""


@dataclass(frozen=True)
class Outer:
    mass_kg: float = param(1500.0, "kg", low=0.0, low_open=True)
    """Mass [kg]."""
    gears: tuple[float, ...] = param((4.0, 2.0), "-")
    """Gear ratios [-]."""
    mode: str = param("a", choices=("a", "b"))
    """Mode."""
    inner: Inner = Inner()
    """Nested table."""


def test_defaults_and_override():
    obj = load_dataclass(Outer, {"mass_kg": 1200, "inner": {"capacity_ah": 10}}, source="v.toml")
    assert obj.mass_kg == pytest.approx(1200.0)
    assert obj.inner.capacity_ah == pytest.approx(10.0)
    assert obj.gears == (4.0, 2.0)


@pytest.mark.parametrize(
    "mapping, field, fragment",
    [
        ({"mass_kg": -5}, "mass_kg", "> 0"),
        ({"mass_kg": "heavy"}, "mass_kg", "expected a number"),
        ({"masss_kg": 1}, "masss_kg", "unknown key"),
        ({"inner": {"capacity_ah": 0}}, "inner.capacity_ah", "> 0"),
        ({"mode": "c"}, "mode", "one of"),
        ({"gears": [1, "x"]}, "gears[1]", "expected a number"),
    ],
)
def test_errors_name_file_field_and_range(mapping, field, fragment):
    with pytest.raises(ConfigError) as err:
        load_dataclass(Outer, mapping, source="v.toml")
    msg = str(err.value)
    assert msg.startswith("v.toml: ")
    assert field in msg
    assert fragment in msg
