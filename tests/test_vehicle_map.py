"""The derived 1.8 L fuel map against the EPA ALPHA 1.6 L test points it comes from."""

from __future__ import annotations

import csv
import importlib.util

import numpy as np
import pytest

from ecotai.paths import REPO_ROOT
from ecotai.vehicle import load_vehicle
from ecotai.vehicle.engine import bsfc_gpkwh, friction_torque_nm, fuel_rate_gps

SCALE = 1.8 / 1.6


def _source_points(shared_data):
    with (shared_data / "engine" / "epa_alpha_2013_ford_1.6l_ecoboost.csv").open(newline="") as fh:
        rows = list(csv.reader(fh))
    return np.array([[float(x) for x in r[:3]] for r in rows[1:] if r])


def test_map_reproduces_scaled_test_points(shared_data):
    emap = load_vehicle().fuel_map
    pts = _source_points(shared_data)
    rpm, t16, f16 = pts.T
    t18 = t16 * SCALE
    inside = t18 <= np.interp(rpm, emap.speed_rpm, emap.full_load_nm)
    pred = fuel_rate_gps(emap, rpm[inside], t18[inside])
    rel = np.abs(pred / (f16[inside] * SCALE) - 1)
    # Grid interpolation of a smooth map: median well below 1 %, worst point a few %.
    assert np.median(rel) < 0.01
    assert np.max(rel[t16[inside] > 15]) < 0.05


def test_map_shape_is_physical():
    emap = load_vehicle().fuel_map
    n = np.array([1500.0, 2500.0, 4000.0])
    # Fuel rises with torque, and is cut at minus the friction torque.
    t = np.linspace(0, 200, 21)
    f = fuel_rate_gps(emap, n[:, None], t[None, :])
    assert np.all(np.diff(f, axis=1) > 0)
    assert np.all(fuel_rate_gps(emap, n, -friction_torque_nm(emap, n) - 1.0) == 0)
    # Best BSFC of a modern turbo GDI engine: 235-250 g/kWh, near mid speed and high load.
    b = bsfc_gpkwh(emap, 2500.0, 200.0)
    assert 235 <= b <= 255
    assert bsfc_gpkwh(emap, 2500.0, 20.0) > 1.5 * b
    assert np.all((emap.friction_nm > 15) & (emap.friction_nm < 60))


def test_derive_script_regenerates_the_shipped_table(tmp_path, shared_data):
    spec = importlib.util.spec_from_file_location("derive_engine_map", REPO_ROOT / "scripts" / "derive_engine_map.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "map.csv"
    mod.write_map(mod.derive(mod.read_points(shared_data / mod.SOURCE_NAME)), out)
    shipped = (REPO_ROOT / "ecotai" / "data" / "engine_map_1p8t.csv").read_text()
    assert out.read_text() == shipped
    assert "epa_alpha_2013_ford_1.6l_ecoboost" in shipped.splitlines()[2]
    pytest.importorskip("numpy")
