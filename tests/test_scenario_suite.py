"""The shipped scenario suite (``suite/NAME``) and the loader's bad-input messages."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from ecotai.cli.main import cli

from ecotai.errors import ConfigError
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
    spacing = [min(b.position_m - a.position_m for a, b in zip(s.signals, s.signals[1:], strict=False))
               for s in scens.values() if len(s.signals) > 2]
    assert min(spacing) == pytest.approx(200.0)  # dense signals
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
