"""The shipped scenario suite (``suite/NAME``) and the loader's bad-input messages."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from ecotai.cli.main import cli

from ecotai.config import read_toml
from ecotai.errors import ConfigError
from ecotai.paths import SUMO_PREFIX, sumo_homes
from ecotai.scenario import MPH, load_scenario, scenario_path, suite_scenarios

MINI = Path(__file__).parent / "data" / "scenario_mini.toml"


def test_suite_covers_the_issue_cases():
    names = suite_scenarios()
    assert len(names) >= 12 and all(n.startswith("suite/") for n in names)
    scens = {n: load_scenario(n) for n in names}
    for n, s in scens.items():
        assert 1500 <= s.length_m <= 4000, n
        assert Path(s.source).read_text().startswith("# Suite:"), n  # header says what it tests
    sigs = [g for s in scens.values() for g in s.signals]
    assert any(g.cycle_s == 90 and 15 <= g.green_s <= 25 for g in sigs)  # short greens
    assert any(150 <= g.cycle_s <= 180 for g in sigs) and max(g.cycle_s for g in sigs) == 180
    drawn = {n: s for n, s in scens.items() if s.network.net_file is None}
    spacing = [min(b.position_m - a.position_m for a, b in zip(s.signals, s.signals[1:], strict=False))
               for s in drawn.values() if len(s.signals) > 2]
    assert min(spacing) == pytest.approx(200.0)  # dense signals
    # real-network corridors: SUMO's own OSM-derived networks, named inside the installed SUMO
    real = [s for s in scens.values() if s.network.net_file is not None]
    assert len(real) >= 2 and all(len(s.signals) >= 5 for s in real)
    homes = [h.resolve() for h in sumo_homes()]
    assert all(any(Path(s.network.net_file).resolve().is_relative_to(h) for h in homes) for s in real)
    assert all(read_toml(Path(s.source))["network"]["net_file"].startswith(SUMO_PREFIX) for s in real)
    grades = [g.grade for s in scens.values() for g in s.segments]
    assert max(grades) == pytest.approx(0.06) and min(grades) == pytest.approx(-0.06)
    assert any(round(g.speed_limit_mps / MPH) == 55 for s in scens.values() for g in s.segments)
    assert any(s.stop_signs and not s.signals for s in scens.values())  # stop signs only
    assert any(not s.lead.enabled for s in scens.values())  # no lead
    noisy = scens["suite/noisy_lead"]
    aggressive = scens["suite/aggressive_lead"]
    assert noisy.lead.driver.speed_noise_std >= 0.1
    assert aggressive.lead.driver.accel_mps2 >= 2.5 and aggressive.lead.driver.tau_s < 1.0
    # the baseline ego stays the normal human driver behind unusual leads
    normal = load_scenario("route19").lead.driver
    for s in (noisy, aggressive, scens["suite/slow_lead"]):
        assert s.human_driver_model() == normal and s.human_driver_model() != s.lead.driver
    assert load_scenario("route19").human_driver_model() == normal  # default: the lead's model


@pytest.mark.sumo
@pytest.mark.parametrize("name", suite_scenarios())
def test_suite_scenario_builds(name):
    """Each suite network builds and puts every stop line where the TOML does (``scenario build``)."""
    from ecotai.sim import build_network
    from ecotai.sim.check import check_network

    s = load_scenario(name)
    report = check_network(s, build_network(s))
    assert len(report["stop_lines"]) == len(s.signals) + len(s.stop_signs)


def test_speed_limit_mph_error_names_the_field_in_mph(tmp_path):
    p = tmp_path / "zero.toml"
    p.write_text(MINI.read_text().replace("speed_limit_mph = 35", "speed_limit_mph = 0", 1))
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert "segments[0].speed_limit_mph" in msg and "_mps" not in msg and "mph" in msg.split("allowed")[1]
    r = CliRunner().invoke(cli, ["scenario", "show", str(p)])
    assert r.exit_code == 2 and r.output.count("Error:") == 1 and "speed_limit_mph" in r.output
    assert "Traceback" not in r.output
    p.write_text(MINI.read_text().replace("speed_limit_mph = 35", "speed_limit_mph = 95", 1))
    with pytest.raises(ConfigError, match=r"speed_limit_mph: 95 mph is out of range .*89\.5 mph"):
        load_scenario(p)
    p.write_text(MINI.read_text().replace("speed_limit_mph = 35", "speed_limit_mph = 25", 1))
    assert load_scenario(p).segments[0].speed_limit_mps == pytest.approx(25 * MPH)


def test_directory_as_scenario_says_so(tmp_path):
    r = CliRunner().invoke(cli, ["scenario", "show", str(tmp_path)])
    assert r.exit_code == 2 and "is a directory" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(cli, ["simulate", "--scenario", str(tmp_path), "--no-record"])
    assert r.exit_code == 2 and "is a directory" in r.output


def test_unknown_suite_name_lists_the_suite():
    r = CliRunner().invoke(cli, ["scenario", "show", "suite/no_such_thing"])
    assert r.exit_code == 2 and "suite/no_such_thing" in r.output
    assert "suite/short_greens" in r.output and "suite/no_lead" in r.output
    with pytest.raises(ConfigError, match="suite/dense_signals"):
        scenario_path("nowhere")  # plain unknown names list the suite too
    assert scenario_path("suite/short_greens").is_file()


def test_show_suite_scenario_json():
    r = CliRunner().invoke(cli, ["scenario", "show", "suite/aggressive_lead", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["name"] == "aggressive_lead" and d["human_driver"]["accel_mps2"] == pytest.approx(1.6)


def _row(scen, c, p, d, fuel, tt, **kw):
    r = {"scenario": scen, "controller": c, "predictor": p, "departure": d, "fuel_g": fuel, "travel_time_s": tt,
         "fuel_soc_corrected_g": fuel, "collisions": 0, "red_light_violations": 0, "stop_sign_violations": 0,
         "fallbacks": 0, "min_gap_m": 7.0, "max_decel_mps2": 1.5, "max_accel_mps2": 1.2, "comfort_exceed_s": 0.0,
         "creep_time_s": 0.0, "overrides": {}, "status": "arrived"}
    r.update(kw)
    return r


def test_suite_rows_compare_each_scenario_with_its_own_baseline():
    from ecotai import suite as S

    rows = [_row("a", "baseline", None, 0, 100.0, 200.0), _row("a", "baseline", None, 1, 120.0, 220.0),
            _row("a", "eco", "gru", 0, 90.0, 210.0, creep_time_s=1.5, overrides={"stop_approach": 2},
                 max_decel_mps2=2.6),
            _row("a", "eco", "gru", 1, 96.0, 220.0, creep_time_s=0.5, overrides={"stop_approach": 1, "safe_gap": 1},
                 comfort_exceed_s=0.7, min_gap_m=6.4),
            _row("b", "baseline", None, 0, 50.0, 100.0),
            {"scenario": "b", "controller": "eco", "predictor": "gru", "departure": 0,
             "status": "error: /x/suite/b.toml: signals[0] is closed for 127 s per cycle"}]
    tab = {(a["scenario"], a["controller"]): a for a in S.suite_rows(rows)}
    eco = tab[("a", "eco")]
    assert eco["fuel_g"] == pytest.approx(93.0) and eco["fuel_saving_pct"] == pytest.approx(100 * 17 / 110)
    assert eco["time_change_pct"] == pytest.approx(100 * 5 / 210)
    assert eco["creep_time_s"] == pytest.approx(2.0) and eco["comfort_exceed_s"] == pytest.approx(0.7)
    assert eco["overrides"] == {"stop_approach": 3, "safe_gap": 1}
    assert eco["max_decel_mps2"] == pytest.approx(2.6) and eco["min_gap_m"] == pytest.approx(6.4)
    assert eco["status"] == "ok" and tab[("a", "baseline")]["fuel_saving_pct"] == 0.0
    refused = tab[("b", "eco")]
    assert refused["runs"] == 0 and refused["fuel_saving_pct"] is None and refused["status"].startswith("error")
    text = S.suite_table_text(list(tab.values()))
    assert "safe_gap:1,stop_approach:3" in text and "error: signals[0] is closed" in text and "/x/" not in text


def test_suite_filter_globs_and_names():
    from ecotai import suite as S
    from ecotai.errors import EcotaiError

    assert S.select_suite("long_cycle_*") == ["suite/long_cycle_150", "suite/long_cycle_180"]
    assert S.select_suite("no_lead, suite/short_greens") == ["suite/no_lead", "suite/short_greens"]
    assert S.select_suite(None) == suite_scenarios()
    with pytest.raises(EcotaiError, match="suite/no_lead"):
        S.select_suite("warp*")
    r = CliRunner().invoke(cli, ["compare", "--suite-filter", "no_lead"])
    assert r.exit_code == 2 and "--suite" in r.output


@pytest.mark.sumo
def test_compare_suite_cli_json_and_csv(tmp_path):
    csv = tmp_path / "s.csv"
    r = CliRunner().invoke(cli, ["compare", "--suite", "--suite-filter", "stop_signs_only,no_lead",
                                 "--controllers", "baseline", "--jobs", "1", "--csv", str(csv), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert [a["scenario"] for a in d["averages"]] == ["stop_signs_only", "no_lead"]  # in the order asked
    for a in d["averages"]:
        assert a["status"] == "ok" and a["fuel_g"] > 0 and a["fuel_saving_pct"] == 0.0
        assert a["max_decel_mps2"] > 0 and a["creep_time_s"] is not None and a["overrides"] == {}
    assert csv.read_text().splitlines()[0].startswith("scenario,controller,predictor,runs,fuel_g")
    assert d["targets"] == {} and all(a["targets_met"] is None for a in d["averages"])  # baselines only
