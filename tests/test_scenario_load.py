"""Scenario loading and validation (no SUMO needed)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from ecotai.cli.main import cli

from ecotai.errors import ConfigError
from ecotai.scenario import MPH, load_scenario

MINI = Path(__file__).parent / "data" / "scenario_mini.toml"


def test_route19_layout():
    s = load_scenario("route19")
    assert 6500 <= s.length_m <= 7500
    pos = [g.position_m for g in s.signals]
    assert len(pos) == 5 and pos == sorted(pos)
    assert pos[0] == pytest.approx(1300, abs=100)
    assert pos[3] == pytest.approx(3600, abs=100)
    assert pos[4] == pytest.approx(3800, abs=100)
    assert pos[0] < pos[1] < pos[2] < pos[3]
    stops = [t.position_m for t in s.stop_signs]
    assert len(stops) == 2 and stops[0] < 300 and stops[1] > s.length_m - 300
    limits = {round(g.speed_limit_mps / MPH) for g in s.segments}
    assert limits <= {35, 40, 45} and len(limits) >= 2
    assert all(abs(g.grade) <= 0.03 for g in s.segments)
    assert len(s.departures_s) == 5 and len(set(s.departures_s)) == 5
    assert s.v2i_range_m == pytest.approx(300) and s.radar_range_m == pytest.approx(250)
    assert s.control_period_s == pytest.approx(1.0)
    for g in s.signals:
        assert g.green_s + g.yellow_s + g.red_s == pytest.approx(g.cycle_s)


def test_lookups():
    s = load_scenario(MINI)
    assert s.speed_limit_at(10.0) == pytest.approx(35 * MPH)
    assert s.speed_limit_at(1200.0) == pytest.approx(40 * MPH)
    assert s.grade_at(100.0) == pytest.approx(0.01)
    assert s.elevation_at(1500.0) == pytest.approx(700 * 0.01 - 800 * 0.005)
    assert s.departure_s(1) == pytest.approx(25.0)
    with pytest.raises(ConfigError, match="departure"):
        s.departure_s(2)
    assert s.content_hash() == load_scenario(MINI).content_hash()


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = MINI.read_text()
    assert old in text
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize(("old", "new", "field", "words"), [
    ('position_m = 500.0', 'position_m = 1600.0', "signals", "beyond the route's end"),
    ('position_m = 1000.0', 'position_m = 510.0', "position_m", "overlaps"),
    ('cycle_s = 60.0', 'cycle_s = -60.0', "cycle_s", "out of range"),
    ('green_s = 25.0', 'green_s = 55.0', "green_s", "cross street"),
    ('end_m = 700.0', 'end_m = 650.0', "segments[1].start_m", "gap"),
    ('length_m = 1500.0', 'lenght_m = 1500.0', "lenght_m", "unknown key"),
])
def test_bad_scenarios_name_file_and_field(tmp_path, old, new, field, words):
    p = _variant(tmp_path, old, new)
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert str(p) in msg and field in msg and words in msg


def test_malformed_toml(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("name = 'x'\n[[signals]\nposition_m = 3\n")
    with pytest.raises(ConfigError, match="malformed TOML"):
        load_scenario(p)


def test_unknown_scenario_name():
    with pytest.raises(ConfigError, match="route19"):
        load_scenario("no_such_scenario")


def test_cli_show_json():
    r = CliRunner().invoke(cli, ["scenario", "show", "route19", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["length_m"] == pytest.approx(7000)
    assert [g["position_m"] for g in d["signals"]][0] == pytest.approx(1300)
    assert all("cycle_s" in g for g in d["signals"])
    assert len(d["stop_signs"]) == 2 and "position_m" in d["stop_signs"][0]


def test_cli_show_text_and_bad_file(tmp_path):
    r = CliRunner().invoke(cli, ["scenario", "show", "route19"])
    assert r.exit_code == 0 and "sig1" in r.output
    bad = _variant(tmp_path, 'cycle_s = 60.0', 'cycle_s = -1.0')
    r = CliRunner().invoke(cli, ["scenario", "show", str(bad)])
    assert r.exit_code == 2
    assert "cycle_s" in r.output and "Traceback" not in r.output
