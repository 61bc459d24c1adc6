"""Issue 14's per-trip targets (``ecotai.targets``): each bound at its edge, the pairing with the
baseline of the same coordinates, the counts the suite table and the study summary show."""

from __future__ import annotations

import pytest

from ecotai import targets as T


def _trip(ctrl="eco", fuel=90.0, time=100.0, dep=0, seed=0, driver="idm", **kw):
    r = {"scenario": "s", "departure": dep, "seed": seed, "driver": driver, "controller": ctrl,
         "predictor": "gru" if ctrl == "eco" else None, "status": "arrived", "fuel_g": fuel,
         "fuel_soc_corrected_g": fuel, "travel_time_s": time, "collisions": 0, "red_light_violations": 0,
         "stop_sign_violations": 0, "min_gap_m": 6.0, "comfort_exceed_s": 0.0, "creep_time_s": 0.0,
         "completed": True, "mpc_solve_ms_median": 60.0 if ctrl == "eco" else None,
         "control_period_s": 1.0}
    r.update(kw)
    return r


BASE = _trip("baseline", fuel=100.0, time=100.0)


def test_a_trip_at_every_bound_meets_every_target():
    edge = _trip(fuel=95.0, time=105.0, min_gap_m=5.0, comfort_exceed_s=0.0, creep_time_s=2.0,
                 mpc_solve_ms_median=1000.0)
    assert T.missed(edge, BASE) == ()
    assert T.missed(_trip(min_gap_m=None), BASE) == ()  # no lead: no gap to keep


@pytest.mark.parametrize("change, name", [
    (dict(fuel_soc_corrected_g=95.1), "fuel"),
    (dict(travel_time_s=105.1), "time"),
    (dict(min_gap_m=4.99), "gap"),
    (dict(comfort_exceed_s=0.1), "comfort"),
    (dict(creep_time_s=2.1), "creep"),
    (dict(red_light_violations=1), "safety"),
    (dict(stop_sign_violations=1), "safety"),
    (dict(collisions=1), "safety"),
    (dict(completed=False), "completed"),
    (dict(mpc_solve_ms_median=1000.1), "solve"),
    (dict(mpc_solve_ms_median=501.0, control_period_s=0.5), "solve"),
])
def test_each_target_is_missed_alone(change, name):
    assert T.missed(_trip(**change), BASE) == (name,)


def test_the_solve_target_is_the_trips_own_control_period():
    # a 0.5 s period needs the plan within 500 ms; a row without a period takes the
    # scenario default (1 s); a controller without an MPC has no solve to time
    assert T.missed(_trip(mpc_solve_ms_median=499.0, control_period_s=0.5), BASE) == ()
    assert T.missed(_trip(mpc_solve_ms_median=999.0, control_period_s=None), BASE) == ()
    assert T.missed(_trip(mpc_solve_ms_median=1001.0, control_period_s=""), BASE) == ("solve",)
    assert T.missed(_trip("glosa", mpc_solve_ms_median=None), BASE) == ()
    half = T.Targets(solve_period_fraction=0.5)
    assert T.missed(_trip(mpc_solve_ms_median=600.0), BASE, half) == ("solve",)


def test_the_gap_target_is_the_trips_own_d0():
    # a trip run with d0 = 8 m (``--settings``) must keep 8 m; its summary's overrides say so,
    # as a dict (compare) or as the JSON text of a study's trips.csv
    assert T.missed(_trip(min_gap_m=6.0, settings_overrides={"gap.d0_m": 8.0}), BASE) == ("gap",)
    assert T.missed(_trip(min_gap_m=8.0, settings_overrides='{"gap.d0_m": 8.0}'), BASE) == ()
    assert T.missed(_trip(min_gap_m=4.0, settings_overrides={"gap.d0_m": 3.5}), BASE) == ()
    assert T.missed(_trip(min_gap_m=4.9, settings_overrides="{}"), BASE) == ("gap",)  # the default 5 m
    assert T.missed(_trip(min_gap_m=6.0, settings_overrides={"gap.d0_m": 8.0}), BASE,
                    T.Targets(min_gap_m=5.0)) == ()  # an explicit bound overrides the trip's


def test_the_fuel_target_reads_soc_corrected_fuel():
    # 4 % less raw fuel but 6 % less once the SoC difference is corrected: met
    assert T.missed(_trip(fuel=96.0, fuel_soc_corrected_g=94.0), BASE) == ()
    assert T.missed(_trip(fuel=90.0, fuel_soc_corrected_g=96.0), BASE) == ("fuel",)


def test_misses_are_listed_in_order_and_csv_strings_are_read():
    bad = _trip(fuel=120.0, time=130.0, creep_time_s=3.0)
    assert T.missed(bad, BASE) == ("fuel", "time", "creep")
    row = {k: ("" if v is None else str(v)) for k, v in _trip(fuel=80.0, min_gap_m=None).items()}
    base = {k: ("" if v is None else str(v)) for k, v in BASE.items()}
    assert T.missed(row, base) == ()
    assert T.missed({**row, "completed": "False"}, base) == ("completed",)


def test_no_baseline_or_no_result_cannot_be_compared():
    assert T.missed(_trip(), None) is None
    err = {"scenario": "s", "departure": 0, "controller": "eco", "status": "error: refused"}
    assert T.missed(err, BASE) is None
    assert T.missed(_trip(), {**BASE, "fuel_soc_corrected_g": None}) is None


def test_each_trip_is_paired_with_the_baseline_of_its_own_coordinates():
    rows = [_trip("baseline", fuel=100.0, seed=0), _trip("baseline", fuel=200.0, seed=1),
            _trip("baseline", fuel=100.0, seed=0, driver="krauss", time=90.0),
            _trip(fuel=90.0, seed=0),                  # -10 %: met
            _trip(fuel=190.0, seed=1),                 # -5 % against its own 200 g: met
            _trip(fuel=90.0, seed=0, driver="krauss"),  # +11 % time against the Krauss human
            _trip(fuel=90.0, seed=7)]                  # no baseline
    pairs = T.with_misses(rows)
    assert [m for _, m in pairs] == [(), (), ("time",), None]
    counts = T.tally(rows)
    eco = counts["eco+gru"]
    assert (eco["trips"], eco["compared"], eco["met"]) == (4, 3, 2)
    assert eco["per_target"]["time"] == 2 and eco["per_target"]["fuel"] == 3
    # the means over the three compared trips: fuel -10, -5, -10 %; time 0, 0, +11.1 %
    assert eco["fuel_change_pct"] == pytest.approx(-25 / 3) and eco["time_change_pct"] == pytest.approx(100 / 27)
    assert eco["missed"] == [{"scenario": "s", "departure": 0, "seed": 0, "driver": "krauss", "targets": ["time"]},
                             {"scenario": "s", "departure": 0, "seed": 7, "driver": "idm", "targets": None}]
    text = "\n".join(T.tally_text(counts))
    assert "eco+gru: 2 of 4 trips meet every target" in text and "time 2" in text
    assert "mean SoC-corrected fuel -8.3 %, time +3.7 %" in text
    assert "s departure 0 seed 0 (krauss): time" in text and "seed 7 (idm): no baseline trip" in text


def test_the_suite_table_counts_the_trips_on_every_target():
    from ecotai import suite as S

    rows = [_trip("baseline", fuel=100.0, dep=0), _trip("baseline", fuel=100.0, dep=1, time=200.0),
            _trip(dep=0, fuel=90.0), _trip(dep=1, fuel=90.0, time=220.0)]  # the second +10 % time
    for r in rows:
        r.update(fallbacks=0, max_decel_mps2=1.0, max_accel_mps2=1.0, overrides={})
    tab = {a["controller"]: a for a in S.suite_rows(rows)}
    assert tab["eco"]["targets_met"] == 1 and tab["eco"]["trips"] == 2
    assert tab["baseline"]["targets_met"] is None
    text = S.suite_table_text(list(tab.values()))
    assert "targets" in text.splitlines()[0] and " 1/2 " in text


def test_the_study_summary_counts_the_trips_on_every_target():
    from ecotai.study.summary import CSV_KEYS, summarize, table_text

    rows = [_trip("baseline", fuel=100.0, seed=s, status="ok") for s in (0, 1, 2)]
    rows += [_trip(seed=0, status="ok"), _trip(seed=1, status="ok", creep_time_s=4.0),
             {"scenario": "s", "departure": 0, "seed": 2, "driver": "idm", "controller": "eco",
              "predictor": "gru", "status": "error: x"}]  # a failed trip has no result
    s = {e["controller"]: e for e in summarize(rows)}
    assert s["eco"]["targets_met"] == 1 and s["baseline"]["targets_met"] is None
    assert "targets_met" in CSV_KEYS and "1/3" in table_text(list(s.values()))  # of its 3 trips
    # a trip that ran but did not complete misses "completed"; an error is not compared
    late = _trip(seed=0, status="not completed: timeout", completed=False)
    assert T.missed(late, rows[0]) == ("completed",) and T.missed(rows[-1], rows[2]) is None


def test_a_negative_soc_corrected_baseline_keeps_the_sign_of_the_change():
    """A long descent that charges the battery past what the fuel burned: the human's SoC-corrected
    fuel is -11.7 g, the eco's -26.0 g (8.2 g burned against 22.4 g, the same end SoC). The eco
    is better, so its change is negative (against the magnitude: -122 %), where the ratio read
    +122 % and missed the fuel target; the suite table's saving and the study's paired saving
    say the same."""
    from ecotai.compare import _relative, change_pct
    from ecotai.study.summary import paired

    base = _trip("baseline", fuel=22.4, fuel_soc_corrected_g=-11.7)
    eco = _trip(fuel=8.2, fuel_soc_corrected_g=-26.0)
    fuel_pct, _ = T.changes_pct(eco, base)
    assert fuel_pct == pytest.approx(100.0 * (-26.0 + 11.7) / 11.7) and fuel_pct < 0
    assert T.missed(eco, base) == ()
    assert T.missed(_trip(fuel=30.0, fuel_soc_corrected_g=-5.0), base) == ("fuel",)  # worse: +57 %
    assert _relative(base, eco)["corrected_saving_pct"] == pytest.approx(-fuel_pct)
    assert _relative(base, eco)["fuel_saving_pct"] == pytest.approx(100.0 * (22.4 - 8.2) / 22.4)
    rows = [{**base, "status": "ok"}, {**eco, "status": "ok"}]
    saving = paired(rows, "fuel_soc_corrected_g")[("s", "idm", "eco", "gru")]
    assert saving == [pytest.approx(-fuel_pct)]
    assert change_pct(1.0, 0.0) is None and change_pct(None, 1.0) is None
    assert change_pct(110.0, 100.0) == pytest.approx(10.0)  # a positive base: the plain ratio


def test_the_gap_target_is_the_gap_kept_while_moving():
    """A trip row with ``min_gap_driving_m`` is judged on it (a crossing car 1.3 m in front of the
    standing ego is in ``min_gap_m`` only); None there: no lead while moving; a row without
    the key (written before it existed) falls back to ``min_gap_m``."""
    assert T.missed(_trip(min_gap_m=1.3, min_gap_driving_m=6.5), BASE) == ()
    assert T.missed(_trip(min_gap_m=1.3, min_gap_driving_m=4.0), BASE) == ("gap",)
    assert T.missed(_trip(min_gap_m=1.3, min_gap_driving_m=None), BASE) == ()
    assert T.missed(_trip(min_gap_m=1.3), BASE) == ("gap",)
