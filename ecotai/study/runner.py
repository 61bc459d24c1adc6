"""Run a study: enumerate its trips, skip the finished ones, hand the rest to an engine, keep the rows."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ecotai.study.engines import run_trips
from ecotai.study.results import ResultsStore
from ecotai.study.spec import StudySpec
from ecotai.study.summary import summarize, write_summary_csv
from ecotai.study.trip import code_version


@dataclass
class StudyOutcome:
    """What one ``ecotai study`` call did."""

    trips_run: int
    trips_skipped: int
    trips_failed: int
    rows: list[dict]
    summary: list[dict]
    folder: Path
    figures: list[Path]


def open_store(spec: StudySpec, out: Path, resume: bool) -> ResultsStore:
    """The results folder (refuses another study's folder, or existing results without ``resume``)."""
    return ResultsStore(out, spec.name, spec.settings_hash(), spec.settings(), resume)


def run_study(spec: StudySpec, store: ResultsStore, *, engine: str = "local", jobs: int = 1,
              address: str | None = None, on_start: Callable[[int], None] | None = None,
              on_done: Callable[[dict], None] | None = None, figures: bool = True) -> StudyOutcome:
    """Run the study's missing trips; write every row as it ends, then ``summary.csv`` and the figures."""
    trips = spec.trips()
    done = store.done_keys()
    todo = [t for t in trips if t.key not in done]
    if on_start:
        on_start(len(todo))
    if todo:
        from ecotai.sim import build_network

        for scen in spec.scenarios:
            build_network(scen)  # the cached network once, before the workers start
    failed = 0
    version = code_version()
    for row in run_trips(engine, todo, spec.settings_hash(), version, jobs, address):
        store.add(row)
        failed += row["status"] != "ok"
        if on_done:
            on_done(row)
    keys = {t.key for t in trips}
    rows = [store.rows[k] for k in sorted(store.rows) if k in keys]
    summary = summarize(rows)
    write_summary_csv(summary, store.folder / "summary.csv")
    paths = []
    if figures:
        from ecotai.figures import save_figure
        from ecotai.study.plots import fuel_time_figure, saving_distribution_figure

        paths.append(save_figure(saving_distribution_figure(rows), store.folder / "saving_distribution.png"))
        paths.append(save_figure(fuel_time_figure(rows), store.folder / "fuel_vs_time.png"))
    return StudyOutcome(len(todo), len(trips) - len(todo), failed, rows, summary, store.folder, paths)
