"""``ecotai compare``: baseline, GLOSA and the eco MPC per departure, the paper's Table 2 extended."""

from __future__ import annotations

import os
from pathlib import Path

import click
from ecotai.cli.common import echo_json, parse_int_range


@click.command("compare")
@click.option("--scenario", "scenario_name", default="route19", show_default=True,
              help="Shipped scenario name or TOML file.")
@click.option("--departures", default="0-4", show_default=True, help="Departure indices, e.g. 0-4 or 0,2.")
@click.option("--controllers", default="baseline,glosa,eco+cv,eco+gru,eco+oracle", show_default=True,
              help="Comma-separated controller[+predictor] list.")
@click.option("--driver", default=None,
              help="Human-driver model of the lead and the baseline ego: idm, idm-noise, idm-sampled, krauss "
                   "[default: the scenario's lead.human_model].")
@click.option("--jobs", type=click.IntRange(min=1), default=None,
              help="Worker processes [default: the CPU count, at most 4].")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="CSV file [default: recordings/compare-<scenario>.csv].")
@click.option("--plots", "plot_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for the PNG figures [default: recordings/compare-<scenario>/].")
@click.option("--no-plots", is_flag=True, help="Skip the figures.")
@click.option("--json", "as_json", is_flag=True, help='Print {"runs": [...], "averages": [...]} as JSON.')
def compare(scenario_name: str, departures: str, controllers: str, driver: str | None, jobs: int | None,
            csv_path: Path | None,
            plot_dir: Path | None, no_plots: bool, as_json: bool) -> None:
    """Run every controller for every departure and print the comparison table.

    Per run and averaged over departures: fuel [g], travel time [s], fuel
    saving and travel-time change against the baseline [%], SoC at the end,
    minimum gap [m], collisions, red-light and stop-sign violations, fallbacks
    (control periods the safety layer commanded) and the MPC's solve time
    (median and p95 [ms]). Trips run in parallel worker processes.

    \b
    Example:
      ecotai compare --scenario route19 --departures 0-4
      ecotai compare --departures 0 --controllers baseline,eco+gru --json
      ecotai compare --departures 0-4 --controllers baseline,eco+gru --driver krauss
    """
    import sys

    from tqdm import tqdm

    from ecotai import compare as C
    from ecotai.paths import recordings_dir
    from ecotai.scenario import load_scenario

    scen = load_scenario(scenario_name)
    if driver is not None:
        from ecotai.drivers import with_human_model

        scen = with_human_model(scen, driver)
    deps = parse_int_range(departures, "--departures")
    for d in deps:
        scen.departure_s(d)
    runs = C.parse_runs(controllers)
    from ecotai.controllers import CONTROLLERS

    for c, _ in runs:
        if c not in CONTROLLERS:
            raise click.BadParameter(f"{c!r} is not a controller (one of {', '.join(CONTROLLERS)})",
                                     param_hint="--controllers")
    n = len(runs) * len(deps)
    jobs = jobs or max(1, min(os.cpu_count() or 1, 4, n))
    bar = tqdm(total=n, unit="trip", desc="compare", file=sys.stderr)

    def done(row: dict) -> None:
        bar.set_postfix_str(f"{C.label(row['controller'], row.get('predictor'))} dep {row['departure']}")
        bar.update(1)

    rows = C.compare(scen, deps, runs, jobs=jobs, keep_trace=not no_plots, on_done=done)
    bar.close()
    avgs = C.averages(rows)
    csv_path = csv_path or recordings_dir() / f"compare-{scen.name}.csv"
    C.write_csv(rows, avgs, csv_path)
    pngs = [] if no_plots else C.figures(scen, rows, plot_dir or recordings_dir() / f"compare-{scen.name}")
    clean = [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]
    if as_json:
        echo_json({"runs": clean, "averages": avgs, "csv": str(csv_path), "figures": [str(p) for p in pngs]})
        return
    click.echo(f"{scen.name}: departures {', '.join(map(str, deps))}; averages over departures")
    click.echo(C.table_text(avgs))
    errors = [r for r in clean if str(r.get("status", "")).startswith("error")]
    for r in errors:
        click.echo(f"  {C.label(r['controller'], r.get('predictor'))} departure {r['departure']}: {r['status']}")
    click.echo(f"CSV: {csv_path}")
    for p in pngs:
        click.echo(f"figure: {p}")
