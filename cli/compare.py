"""``ecotai compare``: baseline, GLOSA and the eco MPC per departure, the paper's Table 2 extended."""

from __future__ import annotations

import os
from pathlib import Path

import click
from ecotai.cli.common import echo_json, load_settings_option, parse_int_range, settings_option


@click.command("compare")
@click.option("--scenario", "scenario_name", default="route19", show_default=True,
              help="Shipped scenario name or TOML file.")
@click.option("--departures", default=None,
              help="Departure indices, e.g. 0-4 or 0,2 [default: 0-4; with --suite: 0].")
@click.option("--controllers", default=None,
              help="Comma-separated controller[+predictor] list [default: baseline,glosa,eco+cv,eco+gru,eco+oracle; "
                   "with --suite: baseline,eco+gru].")
@click.option("--driver", default=None,
              help="Human-driver model of the lead and the baseline ego: idm, idm-noise, idm-sampled, krauss "
                   "[default: each scenario's lead.human_model].")
@click.option("--jobs", type=click.IntRange(min=1), default=None,
              help="Worker processes [default: the CPU count, at most 4].")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="CSV file [default: recordings/compare-<scenario>.csv].")
@click.option("--plots", "plot_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for the PNG figures [default: recordings/compare-<scenario>/].")
@click.option("--no-plots", is_flag=True, help="Skip the figures.")
@click.option("--suite", is_flag=True,
              help="Run the scenario suite (ecotai/data/scenarios/suite) instead of --scenario (no figures); one line per "
                   "scenario and controller [default controllers: baseline,eco+gru; departures: 0].")
@click.option("--suite-filter", default=None,
              help="With --suite: comma-separated suite names or globs, e.g. 'short_greens,long_cycle_*'.")
@settings_option
@click.option("--json", "as_json", is_flag=True,
              help='Print {"runs": [...], "averages": [...], "targets": {...}} as JSON.')
def compare(scenario_name: str, departures: str | None, controllers: str | None, driver: str | None,
            jobs: int | None, csv_path: Path | None, plot_dir: Path | None, no_plots: bool, suite: bool,
            suite_filter: str | None, settings_path: Path | None, as_json: bool) -> None:
    """Run every controller for every departure and print the comparison table.

    Per run and averaged over departures: fuel [g], travel time [s], fuel
    saving and travel-time change against the baseline [%], SoC at the end,
    minimum gap [m], collisions, red-light and stop-sign violations, fallbacks
    (control periods the safety layer commanded) and the MPC's solve time
    (median and p95 [ms]). Trips run in parallel worker processes. Below the
    table: per eco run, how many trips meet every one of issue 14's targets
    against the baseline trip of the same departure (no violation, gap >= d0,
    SoC-corrected fuel >= 5 % below at <= +5 % time, comfort_exceed_s 0,
    creep_time_s <= 2 s, completed; docs/suite.md) and the trips that miss.

    With --suite: every suite scenario (or those --suite-filter names), one
    line per scenario and controller with fuel, SoC-corrected fuel and time
    against that scenario's baseline, the safety columns and the ride metrics
    (max decel/accel, comfort_exceed_s, creep_time_s, overrides per rule); a
    refused scenario shows its error.

    --settings FILE.toml overrides the settings of every eco run (baseline and
    GLOSA keep theirs, so the table shows what the overrides change); without
    an eco run in --controllers it is an error. Each run's JSON has
    settings_overrides.

    \b
    Example:
      ecotai compare --scenario route19 --departures 0-4
      ecotai compare --departures 0 --controllers baseline,eco+gru --json
      ecotai compare --departures 0-4 --controllers baseline,eco+gru --driver krauss
      ecotai compare --suite --jobs 2
      ecotai compare --suite --suite-filter 'short_greens,long_cycle_*' --json
      ecotai compare --departures 0-4 --controllers baseline,eco+gru --settings my-eco.toml
    """
    import sys

    from tqdm import tqdm

    from ecotai import compare as C
    from ecotai.controllers import CONTROLLERS
    from ecotai.paths import recordings_dir
    from ecotai.scenario import load_scenario

    if suite_filter is not None and not suite:
        raise click.BadParameter("needs --suite", param_hint="--suite-filter")
    if driver is not None:
        from ecotai.drivers import check_human_model

        check_human_model(driver)
    deps = parse_int_range(departures or ("0" if suite else "0-4"), "--departures")
    runs = C.parse_runs(controllers or ("baseline,eco+gru" if suite else "baseline,glosa,eco+cv,eco+gru,eco+oracle"))
    for c, _ in runs:
        if c not in CONTROLLERS:
            raise click.BadParameter(f"{c!r} is not a controller (one of {', '.join(CONTROLLERS)})",
                                     param_hint="--controllers")
    settings = load_settings_option(settings_path, [c for c, _ in runs])
    if suite:
        _suite(suite_filter, deps, runs, driver, jobs, csv_path, as_json, settings)
        return
    scen = _with_driver(load_scenario(scenario_name), driver)
    for d in deps:
        scen.departure_s(d)
    n = len(runs) * len(deps)
    jobs = jobs or max(1, min(os.cpu_count() or 1, 4, n))
    bar = tqdm(total=n, unit="trip", desc="compare", file=sys.stderr)

    def done(row: dict) -> None:
        bar.set_postfix_str(f"{C.label(row['controller'], row.get('predictor'))} dep {row['departure']}")
        bar.update(1)

    rows = C.compare(scen, deps, runs, jobs=jobs, keep_trace=not no_plots, on_done=done, settings=settings)
    bar.close()
    avgs = C.averages(rows)
    csv_path = csv_path or recordings_dir() / f"compare-{scen.name}.csv"
    C.write_csv(rows, avgs, csv_path)
    pngs = [] if no_plots else C.figures(scen, rows, plot_dir or recordings_dir() / f"compare-{scen.name}")
    _emit_targets(rows, avgs, csv_path, as_json, f"{scen.name}: departures {', '.join(map(str, deps))}; "
                  "averages over departures", C.table_text(avgs), {"figures": [str(p) for p in pngs]})


def _with_driver(scen, driver: str | None):
    """``scen`` with the ``--driver`` human-driver model (unchanged when None)."""
    if driver is None:
        return scen
    from ecotai.drivers import with_human_model

    return with_human_model(scen, driver)


def _suite(suite_filter: str | None, deps: list[int], runs, driver: str | None, jobs: int | None,
           csv_path: Path | None, as_json: bool, settings=None) -> None:
    """``compare --suite``: every selected suite scenario x controller x departure."""
    import sys

    from tqdm import tqdm

    from ecotai import compare as C
    from ecotai import suite as S
    from ecotai.paths import recordings_dir
    from ecotai.scenario import load_scenario

    scens = [_with_driver(load_scenario(n), driver) for n in S.select_suite(suite_filter)]
    n = len(scens) * len(runs) * len(deps)
    jobs = jobs or max(1, min(os.cpu_count() or 1, 4, n))
    bar = tqdm(total=n, unit="trip", desc="suite", file=sys.stderr)

    def done(row: dict) -> None:
        bar.set_postfix_str(f"{row.get('scenario')} {C.label(row['controller'], row.get('predictor'))} "
                            f"dep {row['departure']}")
        bar.update(1)

    rows = S.run_suite(scens, deps, runs, jobs=jobs, on_done=done, settings=settings)
    bar.close()
    table = S.suite_rows(rows)
    csv_path = csv_path or recordings_dir() / "compare-suite.csv"
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    S.write_suite_csv(table, csv_path)
    _emit_targets(rows, table, csv_path, as_json, f"suite: {len(scens)} scenarios, departures "
                  f"{', '.join(map(str, deps))}; means over departures (violations, comfort and creep seconds "
                  "summed)", S.suite_table_text(table))


def _emit_targets(rows: list[dict], table: list[dict], csv_path: Path, as_json: bool, head: str, text: str,
                  extra: dict | None = None) -> None:
    """Print the table and the issue-14 target counts (``ecotai.targets``), or all as JSON:
    each non-baseline run with ``targets_missed`` (a list; None without a baseline to compare
    with) and ``targets`` per run label."""
    from ecotai import targets as T

    counts = T.tally(rows)
    if as_json:
        miss = {id(r): m for r, m in T.with_misses(rows)}
        runs = [{**{k: v for k, v in r.items() if not k.startswith("_")},
                 **({"targets_missed": None if miss[id(r)] is None else list(miss[id(r)])} if id(r) in miss else {})}
                for r in rows]
        echo_json({"runs": runs, "averages": table, "targets": counts, "csv": str(csv_path), **(extra or {})})
        return
    click.echo(head)
    click.echo(text)
    for line in T.tally_text(counts):
        click.echo(line)
    for r in rows:
        if str(r.get("status", "")).startswith("error"):
            where = f"{r['scenario']} " if r.get("scenario") else ""
            click.echo(f"  {where}{T.run_label(r)} departure {r['departure']}: {r['status']}")
    click.echo(f"CSV: {csv_path}")
    for p in (extra or {}).get("figures", []):
        click.echo(f"figure: {p}")
