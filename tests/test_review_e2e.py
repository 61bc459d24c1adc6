"""End to end: a real co-simulation writes a recording; `ecotai review --json` returns its summary."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from ecotai.cli.common import _jsonable
from ecotai.cli.main import cli

pytestmark = pytest.mark.sumo


def test_review_of_a_real_run_equals_its_summary(tmp_path):
    from ecotai.controllers import make_controller
    from ecotai.record import read_recording
    from ecotai.scenario import load_scenario
    from ecotai.sim import run_simulation

    path = tmp_path / "baseline.rrd"
    res = run_simulation(load_scenario("route19"), make_controller("baseline"), 0, recorder=path)
    out = CliRunner().invoke(cli, ["review", str(path), "--json"])
    assert out.exit_code == 0, out.output
    assert json.loads(out.stdout) == json.loads(json.dumps(_jsonable(res.summary)))
    data = read_recording(path)
    assert data.complete and not data.truncated
    speed = data.get("ego/speed_mps")
    assert len(speed) == res.summary["control_steps"]
    assert data.get("ego/fuel_g").values[-1] <= res.summary["fuel_g"] + 1e-9
    assert any(e.startswith("signals/") and e.endswith("/red_m") for e in data.series)  # red bars logged
    png = tmp_path / "run.png"
    out = CliRunner().invoke(cli, ["review", str(path), "--plot", str(png)])
    assert out.exit_code == 0 and png.stat().st_size > 20_000
