"""ecotai compare / simulate with the eco controller: tables, CSV, JSON, a real SUMO trip."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from ecotai.cli.main import cli

from ecotai import compare as C

MINI = Path(__file__).parent / "data" / "scenario_mini.toml"


def _row(c, p, d, fuel, tt, soc_end=0.55, **kw):
    r = {"controller": c, "predictor": p, "departure": d, "fuel_g": fuel, "travel_time_s": tt,
         "soc_start": 0.55, "soc_end": soc_end, "fuel_soc_corrected_g": fuel, "min_gap_m": 6.0,
         "collisions": 0, "red_light_violations": 0, "stop_sign_violations": 0, "fallbacks": 0,
         "status": "arrived"}
    r.update(kw)
    return r


def test_averages_and_savings():
    rows = [_row("baseline", None, 0, 200.0, 500.0), _row("baseline", None, 1, 300.0, 600.0),
            _row("eco", "gru", 0, 180.0, 510.0, fallbacks=2, min_gap_m=5.2),
            _row("eco", "gru", 1, 240.0, 590.0, red_light_violations=1)]
    C._add_relative(rows)
    assert rows[2]["fuel_saving_pct"] == pytest.approx(10.0)
    assert rows[3]["time_change_pct"] == pytest.approx(-100 / 60)
    avg = {C.label(a["controller"], a["predictor"]): a for a in C.averages(rows)}
    eco = avg["eco+gru"]
    assert eco["fuel_g"] == pytest.approx(210.0) and eco["travel_time_s"] == pytest.approx(550.0)
    assert eco["fuel_saving_pct"] == pytest.approx(16.0)  # of the averages: (250 - 210) / 250
    assert eco["fallbacks"] == 2 and eco["red_light_violations"] == 1 and eco["min_gap_m"] == 5.2
    text = C.table_text(list(avg.values()))
    assert "eco+gru" in text and "16.0" in text
    assert C.parse_runs("baseline, eco+cv") == [("baseline", None), ("eco", "cv")]


def test_compare_cli_bad_input():
    r = CliRunner().invoke(cli, ["compare", "--controllers", "warp-drive", "--departures", "0"])
    assert r.exit_code == 2 and "warp-drive" in r.output
    r = CliRunner().invoke(cli, ["compare", "--departures", "9"])
    assert r.exit_code == 2 and "departure" in r.output
    r = CliRunner().invoke(cli, ["compare", "--help"])
    assert r.exit_code == 0 and "Example:" in r.output


@pytest.mark.sumo
def test_compare_cli_runs_table_csv_json_and_figures(tmp_path):
    csv = tmp_path / "c.csv"
    r = CliRunner().invoke(cli, ["compare", "--scenario", str(MINI), "--departures", "0",
                                 "--controllers", "baseline,glosa", "--jobs", "1", "--csv", str(csv),
                                 "--plots", str(tmp_path / "png"), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert [x["controller"] for x in d["runs"]] == ["baseline", "glosa"]
    assert {a["controller"] for a in d["averages"]} == {"baseline", "glosa"}
    base = next(a for a in d["averages"] if a["controller"] == "baseline")
    assert base["fuel_saving_pct"] == 0.0 and base["predictor"] is None
    assert csv.read_text().splitlines()[0].startswith("controller,predictor,departure,fuel_g")
    assert len(d["figures"]) == 2 and all(Path(p).stat().st_size > 10_000 for p in d["figures"])
    # the issue-14 targets of the non-baseline run against the human of the same departure
    glosa = d["runs"][1]
    assert isinstance(glosa["targets_missed"], list) and "targets_missed" not in d["runs"][0]
    t = d["targets"]["glosa"]
    assert t["trips"] == 1 and t["met"] == (glosa["targets_missed"] == [])


@pytest.mark.sumo
def test_eco_trip_in_sumo_is_safe():
    """A real closed-loop SUMO trip of the eco controller (small grids to keep it fast)."""
    from test_eco_controller import FAST

    from ecotai.controllers.eco import EcoController
    from ecotai.scenario import load_scenario

    sc = load_scenario(MINI)
    s = C.run_controller(sc, EcoController(predictor="cv", settings=FAST), 0)
    assert s["status"] == "arrived"
    assert s["collisions"] == 0 and s["red_light_violations"] == 0 and s["stop_sign_violations"] == 0
    # the whole trip, insertion included (SUMO waits for a gap above the hard minimum)
    assert s["min_gap_m"] is not None and s["min_gap_m"] >= FAST.gap.d0_m
    assert s["mpc_solves"] >= 0.8 * s["travel_time_s"]  # re-solved every control period
    assert s["control_period_s"] == 1.0 and s["mpc_solve_ms_median"] is not None
    assert 0 <= s["fallbacks"] <= s["mpc_solves"]
    assert isinstance(s["mpc_aligned_plans"], int) and 0 <= s["mpc_aligned_plans"] <= s["mpc_solves"]


@pytest.mark.sumo
def test_log_dp_records_the_cost_to_go_slice(tmp_path):
    """A real eco trip logged with log_dp: the MPC's J slice (boundary x velocity) is in the file."""
    import numpy as np
    from rerun.chunk import RrdReader
    from test_eco_controller import FAST

    from ecotai.controllers.eco import EcoController
    from ecotai.record import SimLogger
    from ecotai.scenario import load_scenario

    ctrl = EcoController(predictor="cv", settings=FAST)
    sc = load_scenario(MINI)
    seen = []
    orig = ctrl.command

    def spy(obs):
        cmd = orig(obs)
        if cmd.plan is not None and "cost_to_go" in cmd.plan:
            seen.append(np.asarray(cmd.plan["cost_to_go"]))
        return cmd

    ctrl.command = spy
    path = tmp_path / "dp.rrd"
    s = C.run_controller(sc, ctrl, 0, recorder=SimLogger(path, log_dp=True))
    assert s["status"] == "arrived"
    assert seen, "the eco plan carries no cost-to-go"
    j = seen[len(seen) // 2]
    assert j.ndim == 2 and j.shape[0] == FAST.planner.horizon_stages + 1
    assert np.isfinite(j).any() and np.nanmin(j) >= 0.0
    reader = RrdReader(path)
    store = reader.recordings()[0]
    entities = {c.entity_path.lstrip("/") for c in reader.stream(store=store).to_chunks()}
    assert "dp/cost_to_go" in entities
