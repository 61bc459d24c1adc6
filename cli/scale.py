"""``ecotai scale``: grid-resolution scaling study of the DP sweeps."""

from __future__ import annotations

from pathlib import Path

import click
from ecotai.cli.common import echo_json, parse_float_list, parse_int_range

CSV_COLUMNS = ("dv_mps", "ns", "dt_s", "backend", "arch", "lt_stages", "lt_states", "lt_controls",
               "lt_solve_s", "lt_evals_per_s", "lt_mem_mb", "lt_build_s", "fuel_g", "travel_time_s",
               "soc_end", "lt_feasible", "st_stages", "st_states", "st_controls", "st_solve_s",
               "st_evals_per_s", "st_mem_mb", "st_feasible", "st_horizon_time_s", "st_cost")


@click.command("scale")
@click.option("--scenario", "scenario_name", default="route19", show_default=True,
              help="Scenario name or TOML path.")
@click.option("--vehicle", "vehicle_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Vehicle TOML (default: the shipped 48 V mild hybrid).")
@click.option("--dv", "dv", default="1.0,0.5,0.25", show_default=True,
              help="Velocity grid steps to try [m/s], comma-separated.")
@click.option("--ns", "ns", default="5,11,21", show_default=True, help="SoC grid sizes to try.")
@click.option("--dt", "dt", default="1.0,0.5", show_default=True,
              help="Short-term time grid steps to try [s].")
@click.option("--backend", "backends", default="cpu", show_default=True,
              help="Backends to try: cpu, auto, cuda, vulkan, metal, numpy (reference).")
@click.option("--full", is_flag=True, help="All combinations instead of one axis at a time.")
@click.option("--repeats", type=click.IntRange(1, 50), default=3, show_default=True,
              help="Timed solves per setting (the median is reported).")
@click.option("--precision", type=click.Choice(["f32", "f64"]), default="f32", show_default=True)
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the rows as CSV.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write a PNG: solve time vs states (log axes), fuel and time vs resolution.")
@click.option("--record", "record", is_flag=False, flag_value="", default=None, metavar="PATH.rrd",
              help="Log the study to Rerun (bare --record: recordings/scale.rrd).")
@click.option("--json", "as_json", is_flag=True, help="Print the rows as JSON.")
def scale(scenario_name: str, vehicle_path: Path | None, dv: str, ns: str, dt: str, backends: str,
          full: bool, repeats: int, precision: str, csv_path: Path | None, plot_path: Path | None,
          record: str | None, as_json: bool) -> None:
    """Vary the velocity, SoC and time resolution (and the backend) of the DP and measure it.

    For each setting: median solve time, evaluations/s and array memory of the long-term
    (v, SoC) sweep over the route and of the first short-term (v, SoC, t) horizon, plus the
    quality of the long-term plan from standstill (fuel [g], travel time [s], end SoC), so you
    see where refining the grid stops paying. By default the first value of each list is the
    base and the other values vary one axis at a time (--full: every combination).

    \b
    Example:
      ecotai scale
      ecotai scale --dv 1,0.5,0.25,0.125 --ns 11 --dt 1 --plot scale.png --csv scale.csv
      ecotai scale --backend cpu,numpy --dv 1 --ns 5 --dt 1 --json
    """
    import csv

    from ecotai.errors import EcotaiError
    from ecotai.scaling import run_study, settings_grid
    from ecotai.scenario import load_scenario
    from ecotai.vehicle import load_vehicle

    settings = settings_grid(parse_float_list(dv, "--dv"), parse_int_range(ns, "--ns"), parse_float_list(dt, "--dt"),
                             [b.strip() for b in backends.split(",") if b.strip()], full=full)
    sc = load_scenario(scenario_name)
    veh = load_vehicle(vehicle_path)
    rec = None
    if record is not None:
        from ecotai.paths import recordings_dir
        from ecotai.record import Recorder

        rec = Recorder(Path(record) if record else recordings_dir() / "scale.rrd")
        rec.static_json("run/settings", {"command": "scale", "scenario": sc.name, "dv": dv, "ns": ns,
                                         "dt": dt, "backends": backends, "repeats": repeats,
                                         "precision": precision, "full": full})

    def on_row(i: int, row: dict) -> None:
        if rec is None:
            return
        rec.set_time(float(i), step=i)
        rec.scalars({f"scale/{k}": float(row[k]) for k in ("lt_solve_s", "lt_evals_per_s", "lt_states",
                     "st_solve_s", "st_evals_per_s", "st_states", "fuel_g", "travel_time_s", "lt_mem_mb",
                     "st_mem_mb") if isinstance(row.get(k), (int, float)) and not isinstance(row.get(k), bool)})

    try:
        rows = run_study(settings, sc, veh, repeats=repeats, precision=precision, on_row=on_row)
    finally:
        if rec is not None:
            rec.static_json("scale/rows", rows if "rows" in locals() else [])
            rec.close()
    if csv_path is not None:
        try:
            csv_path.parent.mkdir(parents=True, exist_ok=True)
            with open(csv_path, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=CSV_COLUMNS, extrasaction="ignore")
                w.writeheader()
                w.writerows(rows)
        except OSError as exc:
            raise EcotaiError(f"--csv {csv_path}: {exc.strerror}") from None
    if plot_path is not None:
        from ecotai.scaling_plot import plot_study

        plot_study(rows, plot_path)
    if as_json:
        echo_json({"rows": rows})
        return
    cols = ("dv_mps", "ns", "dt_s", "backend", "lt_states", "lt_solve_s", "lt_evals_per_s", "fuel_g",
            "travel_time_s", "st_states", "st_solve_s", "st_evals_per_s", "st_feasible")
    click.echo(" ".join(f"{c:>14}" for c in cols))
    for r in rows:
        click.echo(" ".join(f"{str(r.get(c, '')):>14}" for c in cols))
    for p, what in ((csv_path, "CSV"), (plot_path, "plot")):
        if p is not None:
            click.echo(f"{what}: {p}")
