"""``ecotai cycle``: EPA-cycle fuel economy, plausibility, bad input, recording."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from ecotai.cli.main import cli

from ecotai.vehicle import default_vehicle_path

KEYS = {"cycle", "distance_km", "fuel_g", "fuel_l_per_100km", "fuel_soc_corrected_l_per_100km", "mpg",
        "soc_start", "soc_end", "trace_rmse_mps"}


def _run(args):
    return CliRunner().invoke(cli, args, catch_exceptions=False)


@pytest.fixture(scope="module")
def udds_both():
    out = {}
    for mode, extra in (("bsg", []), ("conv", ["--no-bsg"])):
        res = _run(["cycle", "udds", "--json", *extra])
        assert res.exit_code == 0, res.output
        out[mode] = json.loads(res.stdout)
    return out


def test_udds_mild_hybrid_is_plausible_and_beats_conventional(udds_both):
    h, c = udds_both["bsg"], udds_both["conv"]
    assert KEYS <= set(h) and KEYS <= set(c)
    assert h["distance_km"] == pytest.approx(11.99, abs=0.02)  # UDDS: 7.45 mi
    assert 5.0 <= h["fuel_l_per_100km"] <= 8.0
    assert 5.0 <= h["fuel_soc_corrected_l_per_100km"] <= 8.0
    assert h["fuel_soc_corrected_l_per_100km"] < c["fuel_l_per_100km"]
    assert h["fuel_l_per_100km"] < c["fuel_l_per_100km"]
    assert h["mpg"] == pytest.approx(235.2146 / h["fuel_l_per_100km"], rel=1e-4)
    assert h["trace_rmse_mps"] < 0.3 and c["trace_rmse_mps"] < 0.3
    assert abs(h["soc_end"] - h["soc_start"]) < 0.1  # charge sustaining
    assert c["soc_end"] == c["soc_start"]


def test_text_output_and_help():
    res = _run(["cycle", "--help"])
    assert res.exit_code == 0 and "Example:" in res.output and "--no-bsg" in res.output
    res = _run(["validate", "fastsim", "--help"])
    assert res.exit_code == 0 and "Example:" in res.output


def test_record_writes_a_readable_recording(tmp_path):
    from ecotai.record import read_recording

    path = tmp_path / "us06.rrd"
    res = _run(["cycle", "us06", "--json", "--record", str(path)])
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    data = read_recording(path)
    assert data.summary["fuel_g"] == pytest.approx(s["fuel_g"])
    assert data.settings["cycle"] == "us06"
    speed = data.series["ego/speed_mps"]
    assert len(speed.values) > 5000 and max(speed.values) > 35  # US06 peaks at 80.3 mph
    assert data.series["powertrain/fuel_rate_gps"].unit == "g/s"


def _bad_toml(tmp_path, text):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("[body]\nmass_kg = -1500.0\n", ["body.mass_kg", "> 0"]),
        ('[body]\nmass_kg = "1500"\n', ["body.mass_kg", "expected a number"]),
        ("[battery]\nsoc_min = 0.8\nsoc_max = 0.3\nsoc_initial = 0.5\n", ["battery.soc_min", "soc_max"]),
        ("[bodyy]\nmass_kg = 1500.0\n", ["bodyy", "unknown key"]),
        ("[body\nmass_kg = 1\n", ["malformed TOML"]),
    ],
)
def test_bad_vehicle_toml_is_one_line_exit_2(tmp_path, text, words):
    path = _bad_toml(tmp_path, text)
    res = CliRunner().invoke(cli, ["cycle", "udds", "--vehicle", str(path)])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error:")
    assert str(path) in lines[0]
    for w in words:
        assert w in lines[0]
    assert "Traceback" not in res.output


def test_unknown_cycle_and_missing_vehicle_file(tmp_path):
    res = CliRunner().invoke(cli, ["cycle", "wltp"])
    assert res.exit_code == 2 and res.output.strip().splitlines() == [
        "Error: unknown cycle 'wltp' (allowed: udds, hwfet, us06)"]
    res = CliRunner().invoke(cli, ["cycle", "udds", "--vehicle", str(tmp_path / "none.toml")])
    assert res.exit_code == 2 and "no such file" in res.output and len(res.output.strip().splitlines()) == 1
    res = CliRunner().invoke(cli, ["cycle", "udds", "--soc", "0.95"])
    assert res.exit_code == 2 and "--soc" in res.output


def test_default_toml_round_trips_through_the_cli(tmp_path):
    path = tmp_path / "copy.toml"
    path.write_text(default_vehicle_path().read_text())  # map_file resolves to the shipped map
    res = _run(["cycle", "hwfet", "--no-bsg", "--json", "--vehicle", str(path)])
    assert res.exit_code == 0
    s = json.loads(res.stdout)
    assert 3.5 < s["fuel_l_per_100km"] < 6.5  # highway, 1.8 L turbo midsize sedan


def test_cycles_and_fastsim_files_ship_in_the_package(monkeypatch, tmp_path):
    """`ecotai cycle` reads the EPA cycles from the package, not ../shared/data."""
    from ecotai.cycles import CYCLES, load_cycle

    monkeypatch.setenv("ECOTAI_SHARED_DATA", str(tmp_path / "absent"))
    for name in CYCLES:
        cyc = load_cycle(name)
        assert cyc.duration_s > 500.0
    from importlib import resources

    from ecotai.validation import DEFAULT_FASTSIM_VEHICLE

    assert (resources.files("ecotai") / "data" / DEFAULT_FASTSIM_VEHICLE).is_file()
