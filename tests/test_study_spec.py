"""Study files, trip seeds, results folders and the summary's intervals (no SUMO)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
from click.testing import CliRunner
from ecotai.cli.main import cli

from ecotai.errors import ConfigError, EcotaiError
from ecotai.study.results import ResultsStore
from ecotai.study.spec import baseline_eco_study_toml, load_study, trip_seed
from ecotai.study.summary import JSON_KEYS, mean_ci95, summarize, t_quantile

DATA = Path(__file__).parent / "data"
MINI = DATA / "scenario_mini.toml"


def _study(tmp_path: Path, body: str, overrides: str = "") -> Path:
    p = tmp_path / "s.toml"
    p.write_text(f"[study]\n{body}\n{overrides}")
    return p


GOOD = f'''name = "t"
scenarios = ["{MINI}"]
departures = [0, 1]
seeds = {{ count = 3 }}
drivers = ["idm", "krauss"]
runs = ["baseline", "glosa", "eco:cv"]'''


def test_trips_and_seeds_come_from_the_coordinates(tmp_path):
    spec = load_study(_study(tmp_path, GOOD, '[overrides."eco:cv"]\nseeds = [0, 2]\nproblem = { gamma = 0.8 }\n'))
    trips = spec.trips()
    assert len(trips) == 2 * 3 * 2 * 2 + 2 * 2 * 2  # baseline + glosa everywhere, eco:cv on 2 of 3 seeds
    assert len({t.key for t in trips}) == len(trips)
    for t in trips:
        assert t.trip_seed == trip_seed("mini", t.departure, t.seed, t.driver)  # not the controller's
    eco = [t for t in trips if t.controller == "eco"]
    assert {t.seed for t in eco} == {0, 2} and eco[0].options() == {"problem": {"gamma": 0.8}}
    seeds = {(t.departure, t.seed, t.driver): t.trip_seed for t in trips}
    assert len(set(seeds.values())) == len(seeds)  # every coordinate its own stream
    h = spec.settings_hash()
    assert h == load_study(_study(tmp_path, GOOD, '[overrides."eco:cv"]\nseeds = [0, 2]\nproblem = { gamma = 0.8 }\n')
                           ).settings_hash()
    assert h != load_study(_study(tmp_path, GOOD)).settings_hash()


@pytest.mark.parametrize("body, extra, match", [
    (GOOD.replace(f'"{MINI}"', '"nowhere"'), "", "study.scenarios"),
    (GOOD.replace('"krauss"', '"wiedemann"'), "", "study.drivers"),
    (GOOD.replace('"glosa"', '"acc"'), "", "study.runs"),
    (GOOD.replace('"eco:cv"', '"eco:lstm"'), "", "study.runs"),
    (GOOD.replace('"baseline", ', ""), "", "no baseline"),
    (GOOD + "\ncolour = 1", "", "study.colour: unknown key"),
    (GOOD, "[extra]\n", "extra: unknown key"),
    (GOOD.replace("count = 3", "count = 0"), "", "empty product"),
    (GOOD.replace('["idm", "krauss"]', "[]"), "", "no trips"),
    (GOOD.replace("[0, 1]", "[0, 9]"), "", "study.departures"),
    (GOOD, '[overrides."eco:gru"]\n', "names no run"),
    (GOOD, '[overrides."eco:cv"]\nproblem = { gamma = 7.0 }\n', "gamma"),
    (GOOD, '[overrides."eco:cv"]\nseeds = [5]\n', "outside"),
])
def test_bad_study_files(tmp_path, body, extra, match):
    path = _study(tmp_path, body, extra)
    with pytest.raises(ConfigError, match=match):
        load_study(path)
    r = CliRunner().invoke(cli, ["study", str(path), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2, r.output
    lines = [x for x in r.output.splitlines() if x.strip()]
    assert lines[-1].startswith("Error:") and str(path) in lines[-1] and "Traceback" not in r.output
    assert not (tmp_path / "out").exists()


def test_results_folder_guards(tmp_path):
    folder = tmp_path / "res"
    st = ResultsStore(folder, "a", "h1", {}, resume=False)
    st.add({"key": "k1", "scenario": "s", "departure": 0, "seed": 0, "driver": "idm", "controller": "baseline",
            "predictor": None, "status": "ok", "fuel_g": 1.5})
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    with pytest.raises(EcotaiError, match="settings hash"):
        ResultsStore(folder, "b", "h2", {}, resume=True)
    with pytest.raises(EcotaiError, match="--resume"):
        ResultsStore(folder, "a", "h1", {}, resume=False)
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before  # nothing overwritten
    again = ResultsStore(folder, "a", "h1", {}, resume=True)
    assert again.done_keys() == {"k1"} and again.rows["k1"]["fuel_g"] == 1.5


def test_t_quantiles_match_the_tables():
    for df, q in ((1, 12.706), (2, 4.303), (4, 2.776), (9, 2.262), (29, 2.045), (120, 1.980)):
        assert t_quantile(0.975, df) == pytest.approx(q, abs=1e-3)


def _row(dep, seed, ctrl, fuel, time, soc_corr=None, **kw):
    return {"scenario": "s", "departure": dep, "seed": seed, "driver": "idm", "controller": ctrl,
            "predictor": "gru" if ctrl == "eco" else None, "status": kw.pop("status", "ok"), "fuel_g": fuel,
            "travel_time_s": time, "fuel_soc_corrected_g": soc_corr if soc_corr is not None else fuel,
            "collisions": 0, "red_light_violations": kw.pop("red", 0), "stop_sign_violations": 0}


def test_summary_pairs_against_the_baseline_by_hand():
    rows = [_row(0, 0, "baseline", 100.0, 200.0), _row(0, 1, "baseline", 200.0, 100.0),
            _row(0, 2, "baseline", 50.0, 100.0),
            _row(0, 0, "eco", 90.0, 210.0), _row(0, 1, "eco", 176.0, 102.0, red=1), _row(0, 2, "eco", 43.0, 104.0),
            _row(0, 3, "eco", 10.0, 10.0),  # no baseline with these coordinates: not paired
            _row(0, 4, "eco", 1.0, 1.0, status="error: x")]
    s = {r["controller"]: r for r in summarize(rows)}
    eco = s["eco"]
    # savings 10 %, 12 %, 14 %: mean 12, sd 2, half-width t(0.975, 2) * 2 / sqrt(3) = 4.303 * 1.1547 = 4.9683
    assert eco["saving_mean"] == pytest.approx(12.0)
    assert eco["saving_ci95"] == pytest.approx(4.3027 * 2 / math.sqrt(3), rel=1e-4)
    assert eco["pairs"] == 3 and eco["n"] == 4 and eco["failed"] == 1 and eco["violations"] == 1
    # time changes +5 %, +2 %, +4 %: mean 11/3, sd 1.5275
    assert eco["time_change_mean"] == pytest.approx(11 / 3)
    assert eco["time_change_ci95"] == pytest.approx(4.3027 * math.sqrt(7 / 3) / math.sqrt(3), rel=1e-4)
    fm, fc, n = mean_ci95([90.0, 176.0, 43.0, 10.0])
    assert (eco["fuel_g_mean"], eco["fuel_g_ci95"]) == (fm, fc) and n == 4
    assert s["baseline"]["saving_mean"] == 0.0
    assert mean_ci95([3.0]) == (3.0, None, 1) and mean_ci95([]) == (None, None, 0)
    assert set(JSON_KEYS) <= set(eco)


def test_address_that_does_not_answer_fails_fast(tmp_path):
    import time

    t0 = time.monotonic()
    r = CliRunner().invoke(cli, ["study", str(_study(tmp_path, GOOD)), "--engine", "ray", "--address",
                                 "127.0.0.1:1", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "Error: --address 127.0.0.1:1" in r.output
    assert time.monotonic() - t0 < 30.0
    r = CliRunner().invoke(cli, ["study", str(_study(tmp_path, GOOD)), "--address", "127.0.0.1:1"])
    assert r.exit_code == 2 and "--engine ray" in r.output


def test_suite_means_the_scenario_suite(tmp_path):
    """``"suite"`` expands to every ``suite/NAME`` scenario (it gave the shipped list, route19
    alone), and one suite scenario can be named on its own."""
    from ecotai.scenario import suite_scenarios

    body = 'name = "s"\nscenarios = [{}]\ndepartures = [0]\nseeds = [0]\ndrivers = ["idm"]\nruns = ["baseline"]'
    spec = load_study(_study(tmp_path, body.format('"suite"')))
    names = sorted(t.scenario_ref for t in spec.trips())
    assert names == suite_scenarios() and len(names) >= 12
    one = load_study(_study(tmp_path, body.format('"suite/no_lead", "route19"')))
    assert sorted(t.scenario_ref for t in one.trips()) == ["route19", "suite/no_lead"]


def test_results_table_reads_whole_while_a_study_rewrites_it(tmp_path):
    """A running study replaces trips.parquet after every trip; a reader (``--resume``, a
    notebook, the kill-and-resume test) gets one whole version, never the footer of one and the
    pages of the next (pyarrow opening the path twice failed hundreds of times a second here)."""
    import threading

    from ecotai.study.results import ResultsStore, read_rows

    store = ResultsStore(tmp_path, "race", "h", {}, resume=False)
    store.add({"key": "k0", "status": "ok", "x": 0.0})
    stop = threading.Event()

    def writer():
        i = 1
        while not stop.is_set():
            store.add({"key": f"k{i % 60}", "status": "ok", "x": float(i), "note": "n" * (i % 60)})
            i += 1

    t = threading.Thread(target=writer)
    t.start()
    try:
        reads = 0
        t0 = time.monotonic()
        while time.monotonic() - t0 < 1.5:
            assert read_rows(tmp_path / "trips.parquet")  # raises EcotaiError on a torn read
            reads += 1
    finally:
        stop.set()
        t.join()
    assert reads > 20


def test_baseline_eco_study_toml_loads_as_the_study_the_scripts_write(tmp_path):
    suite = Path(__file__).resolve().parents[1] / "ecotai" / "data" / "scenarios" / "suite"
    files = [suite / "no_lead.toml", suite / "short_greens.toml"]
    path = tmp_path / "study.toml"
    path.write_text(baseline_eco_study_toml("pair", files))
    spec = load_study(path)
    assert spec.name == "pair" and [s.name for s in spec.scenarios] == ["no_lead", "short_greens"]
    assert spec.departures == (0, 1) and spec.drivers == ("idm",) and len(spec.seeds) == 1
    assert spec.runs == (("baseline", None), ("eco", "gru"))
    assert len(spec.trips()) == 2 * 2 * 2
