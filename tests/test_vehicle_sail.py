"""Sailing (engine-off coasting): physics, the ECM's entry and exit rules, the car without it, the CLI."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from ecotai.cli.main import cli

from ecotai.vehicle import load_vehicle, quasi_static, road_load
from ecotai.vehicle.plant import ForwardPlant
from ecotai.vehicle.powertrain import aux_battery_power_w

P = load_vehicle()
M_EFF = P.body.mass_kg * P.body.rotating_inertia_factor
DT = 0.1
REFERENCE = Path(__file__).parent / "data" / "cycle_no_sail_reference.csv"


def _cmd(p, v, grade=0.0, brake_mps2=0.0):
    """Acceleration command whose wheel-force demand is -brake_mps2 x m_eff (0: pedal released, no brake)."""
    return (-M_EFF * brake_mps2 - float(road_load.road_load_force_n(p.body, v, grade))) / M_EFF


def _coast(plant, seconds, grade=0.0, brake_mps2=0.0):
    """Coast with a demand in the band for ``seconds``; returns the states."""
    out = []
    for _ in range(round(seconds / DT)):
        out.append(plant.step(_cmd(plant.params, plant.speed_mps, grade, brake_mps2), DT, grade))
    return out


def _sailing_plant(p=P, v=20.0, soc=0.55):
    plant = ForwardPlant(p)
    plant.reset(speed_mps=v, soc=soc)
    states = _coast(plant, p.sail.entry_delay_s + 0.5)
    assert states[-1].sailing
    return plant, states


def _with_sail(**kw):
    return dataclasses.replace(P, sail=dataclasses.replace(P.sail, **kw))


def test_sail_decelerates_less_than_overrun_fuel_cut():
    """At the same speed the least fuel-free deceleration: coast-down in sail, engine drag on overrun."""
    v = np.full(400, 20.0)
    accel = -np.linspace(0.0, 1.0, 400)
    dd = 5.0
    v1 = np.sqrt(np.maximum(v**2 + 2 * accel * dd, 0.0))
    over = quasi_static(P.with_sail(False), v, v1, dd, 0.0, 0.0)
    sail = quasi_static(P, v, v1, dd, 0.0, 0.0, sail=True)
    a_cut = accel[(over.fuel_g <= 0) & over.feasible].max()  # least deceleration with the fuel cut off
    a_sail = accel[sail.feasible].max()
    b = P.body
    coast = -(b.mass_kg * b.gravity_mps2 * b.rolling_resistance + 0.5 * b.air_density_kgpm3 * b.cda_m2 * 20.0**2) / M_EFF
    assert a_sail == pytest.approx(coast, abs=0.01)
    assert a_sail > a_cut + 0.05
    assert np.all(sail.fuel_g[sail.feasible] == 0.0)
    assert np.all(sail.brake_force_n[sail.feasible] <= 0.0)
    # Forward plant, pedal released: the sailing car rolls on at the coast-down.
    plant, states = _sailing_plant(v=20.0)
    assert states[-1].accel_mps2 == pytest.approx(coast, abs=0.01)


def test_no_fuel_aux_from_battery_and_no_regen_while_sailing():
    plant, _ = _sailing_plant()
    soc0 = plant.soc
    states = _coast(plant, 2.0, brake_mps2=0.5 * P.sail.brake_band_mps2)  # light braking inside the band
    for st in states:
        assert st.sailing and not st.engine_on
        assert st.fuel_rate_gps == 0.0 and st.engine_speed_rpm == 0.0
        assert st.bsg_torque_nm == 0.0  # no regeneration: the BSG stands with the engine
        assert st.battery_power_w == pytest.approx(aux_battery_power_w(P))
        assert st.brake_force_n < 0.0  # the light braking goes to the friction brakes
    assert plant.soc < soc0
    assert states[-1].fuel_g == states[0].fuel_g
    # Without sailing the same coast regenerates nothing either but the engine turns.
    ref = ForwardPlant(P.with_sail(False))
    ref.reset(speed_mps=20.0)
    st = _coast(ref, 2.0)[-1]
    assert st.engine_on and not st.sailing and st.sail_time_s == 0.0


def test_leaving_a_sail_costs_a_restart_and_a_reengagement_delay():
    plant, _ = _sailing_plant()
    before = plant.state
    st = plant.step(1.0, DT)  # the driver asks for traction
    assert not st.sailing and st.engine_starts == before.engine_starts + 1
    # start fuel plus idling while the driveline re-engages
    assert st.fuel_g - before.fuel_g >= P.engine.start_fuel_g
    e_start = P.bsg.start_energy_j / (47.8 * P.battery.capacity_c)  # OCV at SoC 0.55 ~ 47.8 V
    assert before.soc - st.soc > 0.9 * e_start
    n_delay = round(P.sail.reengage_delay_s / DT)
    states = [st] + [plant.step(1.0, DT) for _ in range(n_delay + 2)]
    for s in states[:n_delay]:
        assert s.engine_speed_rpm == P.engine.idle_rpm and s.accel_mps2 < 0.0 and s.trace_miss
    assert states[-1].accel_mps2 > 0.5  # traction again
    assert states[-1].engine_starts == st.engine_starts


@pytest.mark.parametrize(("case", "v", "soc", "grade"), [
    ("below the speed floor", 0.9 * P.sail.min_speed_mps, 0.55, 0.0),
    ("above the speed ceiling", P.sail.max_speed_mps + 3.0, 0.55, 0.0),
    ("below the SoC floor", 20.0, P.sail.min_soc - 0.02, 0.0),
    ("steep descent", 20.0, 0.55, P.sail.min_grade - 0.01),
    ("steep climb", 20.0, 0.55, P.sail.max_grade + 0.01),
])
def test_no_sail_outside_the_windows(case, v, soc, grade):
    plant = ForwardPlant(P)
    plant.reset(speed_mps=v, soc=soc)
    states = _coast(plant, 3.0, grade=grade)
    assert not any(s.sailing for s in states), case
    # inside the windows the same coast sails
    plant.reset(speed_mps=20.0, soc=0.55)
    assert any(s.sailing for s in _coast(plant, 3.0))


def test_entry_waits_for_the_lift_off_delay_and_braking_beyond_the_band_ends_it():
    plant = ForwardPlant(P)
    plant.reset(speed_mps=20.0)
    states = _coast(plant, 3.0)
    first = next(i for i, s in enumerate(states) if s.sailing)
    assert first * DT == pytest.approx(P.sail.entry_delay_s, abs=DT + 1e-9)
    st = plant.step(_cmd(P, plant.speed_mps, brake_mps2=3 * P.sail.brake_band_mps2), DT)
    assert not st.sailing  # harder braking: restart, the BSG regenerates after re-engagement
    # one sail per pedal release: coasting again does not sail until the accelerator was pressed
    assert not any(s.sailing for s in _coast(plant, 3.0))
    plant.step(1.0, DT)
    assert any(s.sailing for s in _coast(plant, 3.0))


def test_least_sail_duration_holds_soft_exits():
    """A sail whose speed leaves the window lasts at least min_duration_s; then it ends."""
    p = _with_sail(min_speed_mps=8.0, min_duration_s=4.0, entry_delay_s=0.0)
    plant = ForwardPlant(p)
    plant.reset(speed_mps=8.1)
    states = _coast(plant, 8.0, brake_mps2=0.09)  # light braking: below 8 m/s within a second
    sail = np.array([s.sailing for s in states])
    below = next(i for i, s in enumerate(states) if s.speed_mps < 8.0)
    assert below < 15 and sail[below]  # still sailing below the floor
    assert sail.sum() * DT == pytest.approx(4.0, abs=DT + 1e-9)
    assert states[-1].sail_events == 1
    # a zero least duration ends it as soon as the speed leaves the window
    plant = ForwardPlant(dataclasses.replace(p, sail=dataclasses.replace(p.sail, min_duration_s=0.0)))
    plant.reset(speed_mps=8.1)
    states = _coast(plant, 8.0, brake_mps2=0.09)
    assert sum(s.sailing for s in states) <= below + 1


def test_longest_sail_then_wait_for_the_next_lift_off():
    p = _with_sail(max_duration_s=5.0, min_duration_s=2.0)
    plant = ForwardPlant(p)
    plant.reset(speed_mps=30.0)
    states = _coast(plant, 12.0)
    assert sum(s.sailing for s in states) * DT == pytest.approx(5.0, abs=DT + 1e-9)
    assert states[-1].sail_events == 1 and not states[-1].sailing


def test_external_bsg_command_does_not_sail():
    """The ECM's sail rules govern its own split only; an external plan (the eco MPC) decides itself."""
    plant = ForwardPlant(P)
    plant.reset(speed_mps=20.0)
    for _ in range(40):
        st = plant.step(_cmd(P, plant.speed_mps), DT, 0.0, None, 0.0)
        assert not st.sailing


def test_sailing_needs_the_bsg():
    plant = ForwardPlant(P.with_bsg(False))
    plant.reset(speed_mps=20.0)
    assert not any(s.sailing for s in _coast(plant, 3.0))


def _reference():
    with REFERENCE.open() as fh:
        return {r["cycle"]: r for r in csv.DictReader(ln for ln in fh if not ln.startswith("#"))}


def _cycle_json(*args):
    res = CliRunner().invoke(cli, ["cycle", *args, "--json"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


@pytest.mark.parametrize("name", ["udds", "hwfet"])
def test_no_sail_is_the_car_before_sailing(name):
    ref = _reference()[name]
    s = _cycle_json(name, "--no-sail")
    assert s["sail_time_s"] == 0.0 and s["sail_events"] == 0 and s["sail"] is False
    for key in ("fuel_g", "fuel_soc_corrected_g", "soc_end"):
        assert s[key] == pytest.approx(float(ref[key]), rel=1e-12, abs=1e-12), key
    assert s["engine_starts"] == int(ref["engine_starts"])


def test_cycle_reports_sailing():
    s = _cycle_json("hwfet")
    assert s["sail"] is True and s["sail_time_s"] > 0 and s["sail_events"] >= 1
    assert s["sail_time_s"] <= s["sail_events"] * P.sail.max_duration_s
    assert s["engine_starts"] >= s["sail_events"]  # every sail ended by a restart (none at standstill here)
    res = CliRunner().invoke(cli, ["cycle", "--help"])
    assert "--no-sail" in res.output


@pytest.mark.parametrize(("text", "words"), [
    ("[sail]\nmin_speed_mps = 30.0\nmax_speed_mps = 20.0\n", ["sail.min_speed_mps", "allowed: >= 0 and < 20"]),
    ("[sail]\nmin_soc = 0.85\n", ["sail.min_soc", "allowed: >= 0.3 and < 0.8"]),
    ("[battery]\nsoc_max = 0.45\nsoc_initial = 0.4\n[ecm]\nsoc_target = 0.4\n[sail]\nmin_soc = 0.5\n",
     ["sail.min_soc", "< 0.45"]),
    ("[sail]\nmin_grade = 0.02\n", ["sail.min_grade", ">= -0.3 and <= 0"]),
    ("[sail]\nbrake_band_mps2 = 5.0\n", ["sail.brake_band_mps2", ">= 0 and <= 3"]),
    ("[sail]\nmin_duration_s = 30.0\nmax_duration_s = 20.0\n", ["sail.min_duration_s", "<= 20"]),
])
def test_bad_sail_thresholds_are_one_line_exit_2(tmp_path, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    res = CliRunner().invoke(cli, ["cycle", "udds", "--vehicle", str(path)])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error:"), res.output
    for w in words:
        assert w in lines[0], lines[0]


@pytest.mark.parametrize("name", ["udds", "hwfet"])
def test_a_driver_who_lets_the_car_roll_gets_sailing_s_saving_within_the_trace_tolerance(name):
    """The strict PI driver presses the pedal whenever the trace falls slower than the coast-down,
    so its sails last about a second; one who keeps the pedals released while the speed stays
    within --roll-within of the trace sails longer and uses less fuel per km than the same car
    without sailing, and the speed never leaves the EPA's 2 mph around the trace."""
    import numpy as np

    from ecotai.cycles import EPA_TRACE_TOLERANCE_MPS, ROLL_BAND_MPS, load_cycle, run_cycle

    strict = _cycle_json(name)
    off = _cycle_json(name, "--no-sail")
    roll = _cycle_json(name, "--roll-within")
    assert roll["driver_rolls_within_mps"] == ROLL_BAND_MPS and strict["driver_rolls_within_mps"] is None
    assert roll["sail_time_s"] > 2 * strict["sail_time_s"]
    assert roll["fuel_soc_corrected_l_per_100km"] < off["fuel_soc_corrected_l_per_100km"] * (1 - 0.01)
    # a car that cannot sail never rolls: the rolling driver is then the strict one
    assert _cycle_json(name, "--no-sail", "--roll-within")["fuel_g"] == off["fuel_g"]
    run = run_cycle(P, load_cycle(name), roll_within_mps=ROLL_BAND_MPS)
    assert np.max(np.abs(run.speed_mps - run.target_mps)) < EPA_TRACE_TOLERANCE_MPS


def test_roll_band_out_of_range_is_one_line_exit_2():
    res = CliRunner().invoke(cli, ["cycle", "udds", "--roll-within", "5"])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.startswith("Error:")]
    assert len(lines) == 1 and "--roll-within" in lines[0] and "0.05<=x<=2.0" in lines[0], res.output
    assert "Traceback" not in res.output
    from ecotai.cycles import ROLL_BAND_MPS  # the CLI's bare --roll-within is this band

    res = CliRunner().invoke(cli, ["cycle", "--help"])
    assert f"bare: {ROLL_BAND_MPS:g} m/s" in " ".join(res.output.split())


def test_glides_do_not_wind_up_the_drivers_integral():
    """Pulse and glide through the EgoVehicle, as the eco tracker drives it: a commanded sail
    whose target follows the coast-down, then a launch whose target rises at 0.95 x 1.5 m/s^2,
    at most that much above the measured speed. Each re-engagement delay leaves a speed error
    that the catch-up integrates; the sail used to freeze that integral, so it ratcheted up cycle
    after cycle and every later catch-up overshot 1.5 m/s^2 by its bias (the 0.1 s accelerations
    smoothed over 0.5 s, as the ride metrics' comfort test does)."""
    from ecotai.sim.ride_metrics import smooth
    from ecotai.vehicle.ego import EgoVehicle

    ego = EgoVehicle(P)
    ego.reset(speed_mps=9.0, soc=0.6)
    up = 0.95 * 1.5 * DT
    target, accel = 9.0, []
    for _cycle in range(10):
        for _ in range(round(8.0 / DT)):  # glide: the target is the coast-down's own speed
            st = ego.step(ego.state.speed_mps - 0.01, DT, sail=True)
            target = st.speed_mps
        for _ in range(round(10.0 / DT)):  # launch back to 9 m/s
            target = min(target + up, max(target, ego.state.speed_mps + up), 9.0)
            st = ego.step(target, DT)
            accel.append(st.accel_mps2)
            if st.speed_mps >= 8.95:
                break
        assert st.speed_mps >= 8.95
    assert st.sailing is False and ego.state.sail_events >= 10
    a = smooth(np.asarray(accel), 5)
    assert a.max() < 1.5 + 0.05, a.max()
