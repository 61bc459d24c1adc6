"""End to end: a real co-simulation writes a recording; `ecotai review --json` returns its summary."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from ecotai.cli.main import cli

pytestmark = pytest.mark.sumo


def test_review_of_a_real_run_equals_what_simulate_printed(tmp_path):
    from ecotai.record import read_recording

    path = tmp_path / "baseline.rrd"
    sim = CliRunner().invoke(cli, ["simulate", "--controller", "baseline", "--departure", "0",
                                   "--record", str(path), "--json"])
    assert sim.exit_code == 0, sim.output
    printed = json.loads(sim.stdout)
    out = CliRunner().invoke(cli, ["review", str(path), "--json"])
    assert out.exit_code == 0, out.output
    reviewed = json.loads(out.stdout)
    assert list(reviewed) == list(printed) and reviewed == printed  # same keys, equal numbers
    data = read_recording(path)
    assert data.complete and not data.truncated
    assert len(data.get("ego/speed_mps")) >= printed["control_steps"]
    assert data.get("ego/fuel_g").values[-1] <= printed["fuel_g"] + 1e-9
    assert any(e.startswith("signals/") and e.endswith("/red_m") for e in data.series)  # red bars logged
    png = tmp_path / "run.png"
    out = CliRunner().invoke(cli, ["review", str(path), "--plot", str(png)])
    assert out.exit_code == 0 and png.stat().st_size > 20_000
