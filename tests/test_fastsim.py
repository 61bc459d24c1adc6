"""Cross-check against FASTSim: tractive energy within 2 %, conventional fuel within 15 %."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

pytest.importorskip("fastsim")

from ecotai.cli.main import cli  # noqa: E402


def test_validate_fastsim_json(shared_data):
    res = CliRunner().invoke(cli, ["validate", "fastsim", "--json"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    rows = {r["cycle"]: r for r in out["rows"]}
    assert set(rows) == {"udds", "hwfet"}
    assert out["matched"]["mass_kg"] == pytest.approx(1416.0)  # the shared 2020 VW Golf 1.5 TSI file
    assert 1.1 < out["matched"]["air_density_kgpm3"] < 1.25
    for r in rows.values():
        assert abs(r["tractive_energy_rel_err"]) <= 0.02
        assert abs(r["fuel_rel_err"]) <= 0.15
        assert r["distance_km"] == pytest.approx(r["fastsim_distance_km"], rel=0.005)
        assert r["tractive_energy_mj"] > 3.0  # not a trivially empty comparison
    assert out["passed"] is True


def test_validate_rejects_bad_input(tmp_path):
    res = CliRunner().invoke(cli, ["validate", "fastsim", "--cycles", "udds,nyc"])
    assert res.exit_code == 2 and "nyc" in res.output and len(res.output.strip().splitlines()) == 1
    bad = tmp_path / "veh.yaml"
    bad.write_text("not: a vehicle\n")
    res = CliRunner().invoke(cli, ["validate", "fastsim", "--fastsim-vehicle", str(bad)])
    assert res.exit_code == 2 and "not a FASTSim vehicle" in res.output
