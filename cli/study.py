"""``ecotai study``: Monte Carlo over scenarios x seeds x human-driver models x controllers."""

from __future__ import annotations

import os
from pathlib import Path

import click
from ecotai.cli.common import echo_json


@click.command("study")
@click.argument("study_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--engine", type=click.Choice(["local", "ray"]), default="local", show_default=True,
              help="local: worker processes on this machine; ray: one Ray task per trip.")
@click.option("--address", default=None,
              help="Ray cluster to join (HOST:PORT or 'auto'); without it --engine ray starts and stops a "
                   "local Ray with --jobs CPUs.")
@click.option("--jobs", type=click.IntRange(min=1), default=None,
              help="Parallel trips (worker processes / local Ray CPUs) [default: the CPU count].")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Results folder [default: recordings/study-<name>/].")
@click.option("--resume", is_flag=True, help="Continue the study in --out: skip the trips already done.")
@click.option("--no-plots", is_flag=True, help="Skip the figures.")
@click.option("--json", "as_json", is_flag=True,
              help='Print {"trips_run", "trips_skipped", "trips_failed", "summary": [...], "targets": {...}} as JSON.')
def study(study_file: Path, engine: str, address: str | None, jobs: int | None, out_dir: Path | None,
          resume: bool, no_plots: bool, as_json: bool) -> None:
    """Run every trip of a study file and summarise the paired savings.

    Every (scenario, departure, seed, driver, run) is one trip; its seed comes
    from its coordinates, so a trip's result is the same on any engine, with
    any number of workers, in any order. Each finished trip is written at once
    to OUT/trips.parquet and OUT/trips.csv (a failed trip is recorded and the
    study goes on); --resume skips the trips already done. The summary
    (OUT/summary.csv, printed, --json) gives per scenario, driver and run the
    mean fuel and travel time and the fuel saving and travel-time change paired
    against the baseline trip with the same coordinates, each with its 95 %
    Student-t interval, the same saving on SoC-corrected fuel, and how many
    trips meet every one of issue 14's targets against the baseline trip with
    the same coordinates (per run; --json "targets" lists the trips that
    miss, with the targets they miss). Figures:
    OUT/saving_distribution.png, OUT/fuel_vs_time.png.

    \b
    Example:
      ecotai study studies/route19-mc.toml --jobs 2
      ecotai study studies/route19-mc.toml --engine ray --jobs 2 --out recordings/mc
      ecotai study studies/route19-mc.toml --engine ray --address 10.0.0.5:6379
      ecotai study studies/route19-mc.toml --out recordings/mc --resume --json
    """
    import sys

    from tqdm import tqdm

    from ecotai.errors import EcotaiError
    from ecotai.paths import recordings_dir
    from ecotai.study.runner import open_store, run_study
    from ecotai.study.summary import json_entries, table_text

    if address is not None and engine != "ray":
        raise EcotaiError("--address needs --engine ray")
    from ecotai.study.spec import load_study

    spec = load_study(study_file)
    out_dir = out_dir or recordings_dir() / f"study-{spec.name}"
    store = open_store(spec, out_dir, resume)
    jobs = jobs or max(1, os.cpu_count() or 1)
    bar = tqdm(total=0, unit="trip", desc=f"study {spec.name}", file=sys.stderr, smoothing=0.0)

    def start(n: int) -> None:
        bar.reset(total=n)

    def done(row: dict) -> None:
        run = row["controller"] + (f":{row['predictor']}" if row.get("predictor") else "")
        bar.set_postfix_str(f"{row['driver']} seed {row['seed']} dep {row['departure']} {run}: {row['status'][:30]}")
        bar.update(1)

    try:
        res = run_study(spec, store, engine=engine, jobs=jobs, address=address, on_start=start, on_done=done,
                        figures=not no_plots)
    finally:
        bar.close()
    from ecotai.targets import tally, tally_text

    counts = tally(res.rows)  # a trip that did not complete misses "completed"; a failed one is not compared
    if as_json:
        echo_json({"trips_run": res.trips_run, "trips_skipped": res.trips_skipped, "trips_failed": res.trips_failed,
                   "summary": json_entries(res.summary), "targets": counts})
        return
    click.echo(f"study {spec.name}: {res.trips_run} trips run, {res.trips_skipped} skipped (done), "
               f"{res.trips_failed} failed; mean ± 95 % t half-width")
    click.echo(table_text(res.summary))
    for line in tally_text(counts):
        click.echo(line)
    for r in res.rows:
        if r.get("status") != "ok":
            click.echo(f"  failed: {r['key']}: {r['status']}")
    click.echo(f"results: {res.folder / 'trips.parquet'} (+ trips.csv, summary.csv)")
    for p in res.figures:
        click.echo(f"figure: {p}")
