"""``--settings FILE.toml``: eco-controller overrides loaded, validated and reported (issue 14, bad input).

The loader and CLI error tests need no SUMO; one ``sumo`` test runs a short eco trip with a
settings file and checks that the overrides reach the controller (``--json`` and the recording).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pytest
from click.testing import CliRunner
from ecotai.cli.main import cli

from ecotai.config import changed_fields, param
from ecotai.controllers.eco import EcoSettings, load_eco_settings, settings_overrides
from ecotai.errors import ConfigError

MINI = Path(__file__).parent / "data" / "scenario_mini.toml"

GOOD = """\
th_s = 6
[planner]
horizon_stages = 32
free_min_speed_mps = 3.0
[tracker]
rate_up_factor = 0.9
[gap]
d0_m = 5.0  # the default: applied, but no override
"""


def _file(tmp_path: Path, text: str, name: str = "eco.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_good_file_applies_and_only_changes_are_reported(tmp_path):
    s = load_eco_settings(_file(tmp_path, GOOD))
    assert s.th_s == pytest.approx(6.0) and isinstance(s.th_s, float)
    assert s.planner.horizon_stages == 32 and s.planner.free_min_speed_mps == pytest.approx(3.0)
    assert s.tracker.rate_up_factor == pytest.approx(0.9)
    d = EcoSettings()
    assert s.problem == d.problem and s.safety == d.safety and s.gap == d.gap  # untouched groups keep defaults
    assert s.planner.dt_grid_s == d.planner.dt_grid_s  # untouched fields of a changed group too
    assert settings_overrides(s) == {"th_s": 6.0, "planner.horizon_stages": 32, "planner.free_min_speed_mps": 3.0,
                                     "tracker.rate_up_factor": 0.9}


def test_empty_file_is_the_defaults(tmp_path):
    s = load_eco_settings(_file(tmp_path, "# nothing overridden\n"))
    assert s == EcoSettings() and settings_overrides(s) == {}


@pytest.mark.parametrize(("text", "field", "fragments"), [
    ("[planner]\nhorizon_stages = 1\n", "planner.horizon_stages", ["1 is out of range", "allowed: >= 2 and <= 500)"]),
    ("[planner]\ndt_grid_s = 0.01\n", "planner.dt_grid_s", ["0.01 is out of range", "allowed: >= 0.05 and <= 5 s)"]),
    ("tp_s = 100\n", "tp_s", ["100.0 is out of range", "allowed: >= 0.1 and <= 60 s)"]),
    ("[gap]\nd0_m = inf\n", "gap.d0_m", ["inf is out of range", "allowed: >= 0.5 and <= 50 m)"]),
    ("[problem]\naccel_max_mps2 = 9.0\n", "problem.accel_max_mps2", ["9.0", "<= 5 m/s^2)"]),
    ("[tracker]\nrate_up_factor = 'fast'\n", "tracker.rate_up_factor",
     ["expected a number, got 'fast'", "allowed: >= 0.1 and <= 5)"]),
    ("[planner]\nhorizon_stages = 30.5\n", "planner.horizon_stages", ["expected an integer, got 30.5", ">= 2"]),
    ("[planner]\nbackend = 'tpu'\n", "planner.backend", ["'tpu' is not allowed", "one of 'auto', 'cpu'"]),
    ("[tracker]\ncommand_bsg = 1\n", "tracker.command_bsg", ["expected true or false, got 1"]),
    ("[problem]\nmin_stage_m = 20.0\n", "problem.min_stage_m", ["must be below dd_m = 10 m", "allowed: < 10 m)"]),
    ("planner = 3\n", "planner", ["expected a table, got 3"]),
    ("[plannr]\nhorizon_stages = 30\n", "plannr", ["unknown key", "gap, planner, problem, release, safety, supervisor, th_s"]),
    ("[planner]\nhorizon_stage = 30\n", "planner.horizon_stage", ["unknown key", "horizon_stages, horizon_time_s"]),
    ("[planner\n", "<file>", ["malformed TOML"]),
])
def test_bad_entry_names_file_field_value_and_range(tmp_path, text, field, fragments):
    path = _file(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_eco_settings(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: {field}: "), msg
    for frag in fragments:
        assert frag in msg, msg


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_eco_settings(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match="is a directory"):
        load_eco_settings(tmp_path)


@dataclass(frozen=True)
class _Inner:
    a_m: float = param(1.0, "m")


@dataclass(frozen=True)
class _Outer:
    inner: _Inner = _Inner()
    b: int = param(2)
    c: tuple[float, ...] = param((1.0, 2.0))


def test_changed_fields_lists_nested_differences_only():
    assert changed_fields(_Outer()) == {}
    assert changed_fields(_Outer(inner=_Inner(3.0), c=(1.0, 5.0))) == {"inner.a_m": 3.0, "c": (1.0, 5.0)}


def _one_error_line(result, *words: str) -> str:
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error:"), result.output
    assert "Traceback" not in result.output
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("args", [
    ["simulate", "--no-record"],
    ["compare", "--departures", "0", "--controllers", "baseline,eco+cv"],
    ["compare", "--suite"],
])
def test_cli_bad_settings_is_one_error_line_exit_2(tmp_path, args):
    bad = _file(tmp_path, "[planner]\nhorizon_stages = 1\n", "bad.toml")
    r = CliRunner().invoke(cli, [*args, "--settings", str(bad)])
    _one_error_line(r, str(bad), "planner.horizon_stages", "1 is out of range", ">= 2 and <= 500")
    unknown = _file(tmp_path, "[trackr]\nlookahead_s = 1.0\n", "unknown.toml")
    r = CliRunner().invoke(cli, [*args, "--settings", str(unknown)])
    _one_error_line(r, str(unknown), "trackr", "unknown key", "tracker")
    r = CliRunner().invoke(cli, [*args, "--settings", str(tmp_path / "nope.toml")])
    _one_error_line(r, "nope.toml", "no such file")


def test_cli_settings_without_an_eco_run_names_the_controller(tmp_path):
    good = _file(tmp_path, GOOD)
    r = CliRunner().invoke(cli, ["simulate", "--controller", "baseline", "--settings", str(good), "--no-record"])
    _one_error_line(r, "--settings", "controller baseline takes no settings", "--controller eco")
    r = CliRunner().invoke(cli, ["compare", "--departures", "0", "--controllers", "baseline,glosa",
                                 "--settings", str(good)])
    _one_error_line(r, "controllers baseline, glosa take no settings")


@pytest.mark.parametrize("command", ["simulate", "compare"])
def test_help_shows_a_settings_example(command):
    r = CliRunner().invoke(cli, [command, "--help"])
    assert r.exit_code == 0
    assert "--settings FILE.toml" in r.output
    examples = r.output.split("Example:")[1]
    assert f"ecotai {command} " in examples and "--settings" in examples


def test_compare_and_suite_hand_the_settings_to_the_eco_runs_only(tmp_path, monkeypatch):
    """The plumbing of ``compare --settings`` and ``compare --suite --settings`` (no SUMO: trips stubbed)."""
    from ecotai import compare as C
    from ecotai import suite as S
    from ecotai.scenario import load_scenario

    seen = {}

    def fake_run_controller(scenario, ctrl, departure, **kw):
        seen[(scenario.name, ctrl.name)] = getattr(ctrl, "settings", None)
        return {"controller": ctrl.name, "predictor": getattr(ctrl, "predictor", None), "departure": departure,
                "fuel_g": 1.0, "travel_time_s": 1.0, "settings_overrides": C._overrides(ctrl)}

    monkeypatch.setattr(C, "run_controller", fake_run_controller)
    s = load_eco_settings(_file(tmp_path, GOOD))
    sc = load_scenario(MINI)
    rows = C.compare(sc, [0], [("baseline", None), ("eco", "cv")], jobs=1, settings=s)
    assert seen[("mini", "eco")] is s and seen[("mini", "baseline")] is None
    assert [r["settings_overrides"] for r in rows] == [{}, settings_overrides(s)]
    seen.clear()
    S.run_suite([sc], [0], [("baseline", None), ("eco", "gru")], jobs=1, settings=s)
    assert seen[("mini", "eco")] is s and seen[("mini", "baseline")] is None


FAST_TOML = """\
[problem]
dv_mps = 1.0
ns = 5
nu = 3
soc_halfspan = 0.05
[planner]
horizon_stages = 12
dt_grid_s = 1.0
horizon_time_s = 60.0
[tracker]
rate_up_factor = 0.9
"""


@pytest.mark.sumo
def test_simulate_reports_the_overrides_the_controller_ran_with(tmp_path):
    """A short eco trip (the small grids of tests/test_eco_controller.py FAST, from a file)."""
    from ecotai.record import read_recording

    rrd = tmp_path / "eco.rrd"
    r = CliRunner().invoke(cli, ["simulate", "--scenario", str(MINI), "--controller", "eco", "--predictor", "cv",
                                 "--settings", str(_file(tmp_path, FAST_TOML)), "--record", str(rrd), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    want = {"problem.dv_mps": 1.0, "problem.ns": 5, "problem.nu": 3, "problem.soc_halfspan": 0.05,
            "planner.horizon_stages": 12, "planner.horizon_time_s": 60.0,  # dt_grid_s = 1.0 is the default
            "tracker.rate_up_factor": 0.9}
    assert d["status"] == "arrived" and d["settings_overrides"] == pytest.approx(want)
    data = read_recording(rrd)
    assert data.settings["settings_overrides"] == pytest.approx(want)
    assert data.summary["settings_overrides"] == pytest.approx(want)


def test_a_group_table_overrides_the_controllers_defaults_not_the_class_defaults(tmp_path):
    """The eco controller plans with the sail decision at γ 0.6 (``EcoSettings.problem``, not
    ``ProblemSettings()``): a ``[problem]`` table with one key keeps both."""
    from ecotai.problem import ProblemSettings

    d = EcoSettings().problem
    assert d.sail and d.gamma == pytest.approx(0.6) and d != ProblemSettings()
    s = load_eco_settings(_file(tmp_path, "[problem]\nns = 13\n"))
    assert s.problem.ns == 13 and s.problem.sail and s.problem.gamma == pytest.approx(0.6)
    assert settings_overrides(s) == {"problem.ns": 13}
    off = load_eco_settings(_file(tmp_path, "[problem]\nsail = false\ngamma = 0.8\n", "off.toml"))
    assert settings_overrides(off) == {"problem.sail": False, "problem.gamma": 0.8}
