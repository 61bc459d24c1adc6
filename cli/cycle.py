"""``ecotai cycle NAME``: drive the forward plant over an EPA cycle and report fuel economy."""

from __future__ import annotations

from pathlib import Path

import click
from ecotai.cli.common import echo_json


@click.command("cycle")
@click.argument("name", metavar="NAME")
@click.option("--no-bsg", is_flag=True, help="Disable the BSG: conventional car (no regen, assist, start-stop).")
@click.option("--no-sail", is_flag=True, help="Disable sailing (engine-off coasting): overrun fuel cut only.")
@click.option("--vehicle", "vehicle_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Vehicle TOML (default: the shipped 48 V mild-hybrid sedan).")
@click.option("--dt", "dt_s", type=click.FloatRange(0.01, 0.1), default=0.1, show_default=True,
              help="Plant time step [s] (>= 10 Hz).")
@click.option("--soc", "soc_start", type=click.FloatRange(0.0, 1.0), default=None,
              help="Initial SoC [-] (default: the vehicle's battery.soc_initial).")
@click.option("--roll-within", "roll_within", type=click.FloatRange(0.05, 2.0), default=None, is_flag=False,
              flag_value=0.6, metavar="[M/S]",
              help="While the car sails, the driver keeps the pedals released as long as the speed stays "
                   "within this much of the trace (bare: 0.6 m/s, inside the EPA's 2 mph); default: the "
                   "PI driver follows the trace at every step.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--record", "record", is_flag=False, flag_value="", default=None, metavar="PATH.rrd",
              help="Write a Rerun recording (bare --record: recordings/cycle_NAME.rrd).")
def cycle(name: str, no_bsg: bool, no_sail: bool, vehicle_path: Path | None, dt_s: float, soc_start: float | None,
          roll_within: float | None, as_json: bool, record: str | None) -> None:
    """Drive the EPA cycle NAME (udds, hwfet, us06) with the PI driver and the forward plant.

    Prints distance, fuel [g], L/100 km, mpg, SoC start/end, SoC-corrected fuel and the
    speed-trace RMSE, and the time spent sailing (sail_time_s, sail_events). Where the powertrain cannot follow the trace, the time it missed is
    reported (trace_misses_s), not an error.

    \b
    Example:
      ecotai cycle udds
      ecotai cycle us06 --no-bsg --json
      ecotai cycle hwfet --no-sail
      ecotai cycle udds --roll-within --json       # a driver who lets the sailing car roll
      ecotai cycle udds --record recordings/udds.rrd
    """
    from ecotai.cycles import load_cycle, run_cycle
    from ecotai.errors import EcotaiError
    from ecotai.paths import recordings_dir
    from ecotai.vehicle import load_vehicle

    cyc = load_cycle(name)
    params = load_vehicle(vehicle_path)
    if no_bsg:
        params = params.with_bsg(False)
    if no_sail:
        params = params.with_sail(False)
    if soc_start is not None and not params.battery.soc_min <= soc_start <= params.battery.soc_max:
        raise EcotaiError(f"--soc {soc_start:g} is outside the battery window "
                          f"(allowed: {params.battery.soc_min:g} to {params.battery.soc_max:g})")
    rec = None
    if record is not None:
        from ecotai.record import Recorder

        path = Path(record) if record else recordings_dir() / f"cycle_{cyc.name}.rrd"
        rec = Recorder(path)
    try:
        if rec is not None:
            rec.static_json("run/settings", {"command": "cycle", "cycle": cyc.name, "bsg": params.bsg.enabled,
                                             "sail": params.sail.enabled,
                                             "vehicle": str(vehicle_path or "default"), "dt_s": dt_s,
                                             "roll_within_mps": roll_within,
                                             "vehicle_name": params.name})
        run = run_cycle(params, cyc, dt_s=dt_s, soc_start=soc_start, progress=True, recorder=rec,
                        roll_within_mps=roll_within)
        s = dict(run.summary)
        if rec is not None:
            s["recording"] = str(rec.path)
            rec.static_json("run/summary", s)
    finally:
        if rec is not None:
            rec.close()
    if as_json:
        echo_json(s)
        return
    mode = ("mild hybrid, BSG on" + (", sailing" if s["sail"] else ", no sailing")) if s["bsg"] \
        else "BSG disabled (conventional)"
    click.echo(f"{cyc.name.upper()} ({mode}): {s['distance_km']:.2f} km in {s['duration_s']:.0f} s")
    click.echo(f"  fuel             {s['fuel_g']:7.1f} g   {s['fuel_l_per_100km']:5.2f} L/100 km   {s['mpg']:5.1f} mpg")
    click.echo(f"  SoC              {s['soc_start']:.3f} -> {s['soc_end']:.3f}   corrected: "
               f"{s['fuel_soc_corrected_g']:.1f} g  {s['fuel_soc_corrected_l_per_100km']:.2f} L/100 km")
    click.echo(f"  speed trace      RMSE {s['trace_rmse_mps']:.3f} m/s, max {s['trace_max_error_mps']:.2f} m/s, "
               f"misses {s['trace_misses_s']:.1f} s")
    click.echo(f"  engine           {s['engine_starts']} starts, off {s['engine_off_s']:.0f} s; "
               f"positive tractive energy {s['positive_tractive_energy_mj']:.2f} MJ")
    click.echo(f"  sailing          {s['sail_time_s']:.0f} s in {s['sail_events']} sails")
    if "recording" in s:
        click.echo(f"  recording        {s['recording']}")
