"""``ecotai scale``: the grid-resolution study through the CLI (small settings)."""

from __future__ import annotations

import csv
import json

import pytest
from click.testing import CliRunner
from ecotai.cli.main import cli

from ecotai.scaling import settings_grid


def test_one_axis_at_a_time_settings():
    s = settings_grid([1.0, 0.5], [5, 11, 21], [1.0], ["cpu", "numpy"])
    assert len(s) == 1 + 1 + 2 + 0 + 1
    assert s[0].dv_mps == 1.0 and s[0].ns == 5 and s[0].backend == "cpu"
    assert {(x.dv_mps, x.ns, x.backend) for x in s[1:]} == {(0.5, 5, "cpu"), (1.0, 11, "cpu"),
                                                          (1.0, 21, "cpu"), (1.0, 5, "numpy")}
    assert len(settings_grid([1.0, 0.5], [5, 11], [1.0, 0.5], ["cpu"], full=True)) == 8


def test_scale_cli_json_csv_plot(tmp_path):
    out_csv, out_png, out_rrd = tmp_path / "s.csv", tmp_path / "s.png", tmp_path / "s.rrd"
    res = CliRunner().invoke(cli, ["scale", "--dv", "1,0.5", "--ns", "5", "--dt", "1", "--repeats", "1",
                                   "--json", "--csv", str(out_csv), "--plot", str(out_png),
                                   "--record", str(out_rrd)])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)["rows"]  # stdout is pure JSON (Taichi's banner goes to stderr)
    assert [r["dv_mps"] for r in rows] == [1.0, 0.5]
    for r in rows:
        assert r["lt_feasible"] and r["st_feasible"]
        assert r["lt_solve_s"] > 0 and r["st_solve_s"] > 0 and r["lt_evals_per_s"] > 0
        assert 100 < r["fuel_g"] < 1000 and 300 < r["travel_time_s"] < 1500
        assert r["st_states"] == r["lt_states"] * 101  # same (v, SoC) grids x 100 s / 1 s + 1
    assert rows[1]["lt_states"] > rows[0]["lt_states"]
    with open(out_csv) as f:
        assert len(list(csv.DictReader(f))) == 2
    assert out_png.stat().st_size > 10_000
    assert out_rrd.read_bytes()[:4] == b"RRF2"


@pytest.mark.parametrize("args, message", [
    (["--dv", "0"], "--dv"),
    (["--ns", "1"], "--ns"),
    (["--backend", "tpu"], "unknown backend"),
    (["--dv", "a,b"], "--dv"),
])
def test_scale_bad_input(args, message):
    res = CliRunner().invoke(cli, ["scale", *args])
    assert res.exit_code == 2
    assert message in res.output
    assert "Traceback" not in res.output


def test_scale_help_has_example():
    res = CliRunner().invoke(cli, ["scale", "--help"])
    assert res.exit_code == 0 and "Example:" in res.output
