"""``ecotai review``: read .rrd recordings back and summarize, compare, plot or open them."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import click

from ecotai.errors import EcotaiError


def _has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _rerun_command() -> list[str]:
    exe = shutil.which("rerun")
    return [exe] if exe else [sys.executable, "-m", "rerun"]


def _open_viewer(paths: list[Path], web: bool) -> None:
    files = [str(p) for p in paths]
    if web:
        click.echo("serving the Rerun web viewer on http://localhost:9090 (Ctrl-C to stop)", err=True)
        try:
            subprocess.run([*_rerun_command(), "--web-viewer", *files], check=False)
        except OSError as exc:
            raise EcotaiError(f"cannot start the Rerun web viewer ({exc.strerror})") from None
        return
    try:
        subprocess.Popen([*_rerun_command(), *files], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True)
    except OSError as exc:
        raise EcotaiError(f"cannot start the Rerun viewer ({exc.strerror})") from None
    click.echo(f"opened the Rerun viewer on {', '.join(files)}", err=True)


@click.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True,
              help="Print the summary as JSON (same keys as `ecotai simulate --json`; a list for several files).")
@click.option("--plot", "plot_path", type=click.Path(path_type=Path), default=None,
              help="Draw speed, time-space (red phases) and gap figures from the recording(s) to this image.")
@click.option("--open", "open_viewer", is_flag=True, help="Open the Rerun viewer on the file(s).")
@click.option("--web", is_flag=True, help="With --open: serve the web viewer (http://localhost:9090) instead.")
def review(files: tuple[Path, ...], as_json: bool, plot_path: Path | None, open_viewer: bool, web: bool) -> None:
    """Summarize recordings written by `ecotai simulate --record` (no viewer needed).

    Reads each .rrd back and prints scenario, controller, predictor, departure,
    fuel, travel time, minimum gap, violations, fallbacks and solver-time
    statistics; several files are shown side by side. A run that crashed is
    read up to the crash (marked complete: no).

    \b
    Example:
      ecotai review recordings/run.rrd
      ecotai review recordings/run.rrd --json
      ecotai review recordings/mpc.rrd recordings/baseline.rrd
      ecotai review recordings/run.rrd --plot run.png
      ecotai review recordings/run.rrd --open
    """
    from ecotai.cli.common import echo_json

    from ecotai.record.reader import read_recording
    from ecotai.record.review import (
        format_table,
        review_summary,
        solver_stats,
        stop_sign_positions,
        traces,
    )

    if web and not open_viewer:
        raise click.UsageError("--web needs --open")
    if open_viewer and not web and not _has_display():
        raise EcotaiError(
            "no display to open the Rerun viewer on (DISPLAY/WAYLAND_DISPLAY unset): use "
            f"--open --web to serve the web viewer, or run `rerun {' '.join(map(str, files))}` on a "
            "machine with a display"
        )
    datas = [read_recording(p) for p in files]
    summaries = [review_summary(d) for d in datas]
    for d in datas:
        if d.truncated or not d.complete:
            click.echo(f"warning: {d.path}: the run did not finish; read up to the crash", err=True)
    if plot_path is not None:
        from ecotai.figures import run_figure, save_figure

        tr = [traces(d) for d in datas]
        title = Path(files[0]).name if len(files) == 1 else None
        fig = run_figure([t[0] for t in tr], lead=tr[0][1], signals=tr[0][2],
                         stop_signs_m=stop_sign_positions(datas[0]), title=title)
        save_figure(fig, plot_path)
    if as_json:
        echo_json(summaries[0] if len(summaries) == 1 else summaries)
    else:
        names = [str(p) for p in files]
        click.echo(format_table(names, summaries, [solver_stats(d) for d in datas]))
    if plot_path is not None:
        click.echo(f"wrote {plot_path}", err=True)
    if open_viewer:
        _open_viewer(list(files), web)
