"""A Rerun recording written straight to an ``.rrd`` file (no viewer is spawned).

``Recorder`` is the only writer of Rerun data in ecotai; callers pass plain
Python/NumPy values and never import rerun themselves::

    with Recorder("recordings/run.rrd") as rec:
        rec.static_json("run/settings", {"controller": "mpc"})
        for k in range(n):
            rec.set_time(k * 0.1, k)
            rec.scalars({"ego/speed_mps": v[k], "ego/soc": soc[k]})
        rec.static_json("run/summary", summary)

Timelines: ``sim_time`` (a duration, seconds of simulated time) and ``step``
(the control-step index). Scalars carry their unit in the series name shown by
the viewer (``speed_mps [m/s]``); the unit is inferred from the name's suffix
(``_mps``, ``_m``, ``_nm``, ``_g``, ...) unless given. Data reach the file
incrementally (buffers are pushed every ``flush_tick_s`` of wall time), so a process that
dies mid-run leaves a recording that :mod:`ecotai.record.reader` reads up to
the crash.
"""

from __future__ import annotations

import atexit
import json
import math
import time
import uuid
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from ecotai.errors import EcotaiError
from ecotai.record.jsonable import to_jsonable
from ecotai.record.lifecycle import LEVELS, RecordingLifecycle, check_level

__all__ = ["LEVELS", "Recorder", "to_jsonable", "unit_from_name"]

#: Name suffix -> unit, longest suffix first (used when no unit is given).
_SUFFIX_UNITS: tuple[tuple[str, str], ...] = (
    ("_mps2", "m/s²"),
    ("_mps", "m/s"),
    ("_kmh", "km/h"),
    ("_rpm", "rpm"),
    ("_nm", "N m"),
    ("_gps", "g/s"),
    ("_kw", "kW"),
    ("_ms", "ms"),
    ("_km", "km"),
    ("_m", "m"),
    ("_s", "s"),
    ("_g", "g"),
    ("_w", "W"),
    ("_n", "N"),
    ("soc", "-"),
)


def unit_from_name(name: str) -> str:
    """The unit implied by a scalar's name suffix (``"gap_m"`` -> ``"m"``), ``"-"`` if none."""
    leaf = name.rsplit("/", 1)[-1].lower()
    for suffix, unit in _SUFFIX_UNITS:
        if leaf.endswith(suffix):
            return unit
    return "-"


def _rgba(color: Sequence[int] | None) -> list[int] | None:
    return None if color is None else [int(c) for c in color]


class Recorder(RecordingLifecycle):
    """An open ``.rrd`` recording (application id ``ecotai`` by default).

    Args:
        path: file to write; parent folders are created; an existing file is replaced.
        application_id: Rerun application id; :mod:`ecotai.record.reader` rejects
            recordings whose id is not ``"ecotai"``.
        blueprint: a ``rerun.blueprint.Blueprint`` stored in the file as the default
            layout; None = :func:`ecotai.record.blueprint.default_blueprint`.
        flush_tick_s: how often buffered data is pushed to the file [s of wall time]: a
            killed process (SIGKILL) loses at most about twice this; an exception or a
            normal exit loses nothing (the context manager and an atexit hook flush).
        max_pending: scalar samples buffered at most before they are sent.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        application_id: str = "ecotai",
        blueprint: Any = None,
        flush_tick_s: float = 1.0,
        max_pending: int = 20000,
    ) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise EcotaiError(f"{self.path}: is a folder; give a file name like run.rrd")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise EcotaiError(f"{self.path}: cannot create the folder ({exc.strerror})") from None
        if blueprint is None:
            from ecotai.record.blueprint import default_blueprint

            blueprint = default_blueprint()
        self.application_id = application_id
        self.recording_id = uuid.uuid4().hex
        self._rec = rr.RecordingStream(
            application_id,
            recording_id=self.recording_id,
            batcher_config=rr.ChunkBatcherConfig(flush_tick=flush_tick_s),
        )
        try:
            self._rec.save(self.path, default_blueprint=blueprint)
        except Exception as exc:  # rerun raises plain exceptions for unwritable paths
            raise EcotaiError(f"{self.path}: cannot write the recording ({exc})") from None
        self._series: dict[str, str] = {}  # entity -> unit
        # Scalars are buffered and sent as columns (one call per entity instead of one per
        # sample: ~50x cheaper); the buffer is emptied every `flush_tick_s` of wall time.
        self._buf: dict[str, tuple[list[float], list[int], list[float]]] = {}
        self._pending = 0
        self._static_dirty = False
        self._max_pending = int(max_pending)
        self._flush_tick_s = float(flush_tick_s)
        self._last_send = time.monotonic()
        self._closed = False
        self.sim_time_s: float | None = None
        self.step: int | None = None
        atexit.register(self.close)

    # -- time -----------------------------------------------------------------
    def set_time(self, sim_time_s: float, step: int | None = None) -> None:
        """Set the current ``sim_time`` [s] (and ``step`` index) for what is logged next."""
        self._check_open()
        self.sim_time_s = float(sim_time_s)
        self._rec.set_time("sim_time", duration=self.sim_time_s)
        if step is not None:
            self.step = int(step)
            self._rec.set_time("step", sequence=self.step)

    # -- scalars --------------------------------------------------------------
    def declare_series(
        self,
        entity: str,
        *,
        unit: str | None = None,
        label: str | None = None,
        color: Sequence[int] | None = None,
        points: bool = False,
        marker_size: float = 3.0,
    ) -> None:
        """Give a scalar series its name, unit and style (static; optional before :meth:`scalars`).

        ``unit`` defaults to :func:`unit_from_name`; the viewer shows ``label [unit]``.
        ``points=True`` draws markers instead of a line (used for the red-phase bars).
        """
        self._check_open()
        unit = unit or unit_from_name(entity)
        name = f"{label or entity.rsplit('/', 1)[-1]} [{unit}]"
        if points:
            style = rr.SeriesPoints(names=name, colors=_rgba(color), marker_sizes=marker_size)
        else:
            style = rr.SeriesLines(names=name, colors=_rgba(color))
        self._rec.log(entity, style, static=True)
        self._series[entity] = unit
        self._static_dirty = True

    def scalars(self, values: Mapping[str, float | None], units: Mapping[str, str] | None = None) -> None:
        """Log one sample per entity at the current time; None and NaN values are skipped.

        Example: ``rec.scalars({"ego/speed_mps": 12.3, "gap/gap_m": 25.0})``.
        """
        self._check_open()
        if self.sim_time_s is None:
            raise RuntimeError("call set_time() before scalars()")
        t = self.sim_time_s
        step = -1 if self.step is None else self.step
        for entity, value in values.items():
            if value is None:
                continue
            v = float(value)
            if math.isnan(v):
                continue
            if entity not in self._series:
                self.declare_series(entity, unit=(units or {}).get(entity))
            buf = self._buf.get(entity)
            if buf is None:
                buf = self._buf[entity] = ([], [], [])
            buf[0].append(t)
            buf[1].append(step)
            buf[2].append(v)
            self._pending += 1
        if self._pending >= self._max_pending or time.monotonic() - self._last_send >= self._flush_tick_s:
            self._send_scalars()

    def _send_scalars(self) -> None:
        """Send the buffered scalar samples as columns (one call per entity)."""
        if self._static_dirty:  # new series names/units: get them to the file early
            self._static_dirty = False
            self._rec.flush()
        for entity, (ts, steps, vs) in self._buf.items():
            if not ts:
                continue
            indexes = [rr.TimeColumn("sim_time", duration=np.asarray(ts))]
            if all(k >= 0 for k in steps):
                indexes.append(rr.TimeColumn("step", sequence=np.asarray(steps, dtype=np.int64)))
            self._rec.send_columns(
                entity, indexes=indexes, columns=rr.Scalars.columns(scalars=np.asarray(vs))
            )
            ts.clear()
            steps.clear()
            vs.clear()
        self._pending = 0
        self._last_send = time.monotonic()

    @property
    def units(self) -> dict[str, str]:
        """Entity -> unit of every scalar series declared so far."""
        return dict(self._series)

    # -- text -----------------------------------------------------------------
    def event(self, text: str, level: str = "INFO", entity: str = "events") -> None:
        """Log a text event (a violation, a fallback, a replan) with a level from :data:`LEVELS`."""
        self._check_open()
        self._rec.log(entity, rr.TextLog(str(text), level=check_level(level)))

    def static_json(self, entity: str, obj: Any) -> None:
        """Store ``obj`` (dict/list of plain or NumPy values) as static JSON text at ``entity``.

        NaN and inf become null, as in ``ecotai ... --json``. Logging the same entity
        again replaces the value (the reader returns the last one).
        """
        self._check_open()
        text = json.dumps(to_jsonable(obj), indent=2, allow_nan=False)
        self._rec.log(entity, rr.TextDocument(text, media_type="text/plain"), static=True)
        self._rec.flush()  # settings/summary must be in the file even if the process dies next

    # -- geometry -------------------------------------------------------------
    def line_strip(
        self,
        entity: str,
        points_xy: Any,
        *,
        color: Sequence[int] | None = None,
        radius: float | None = None,
        label: str | None = None,
        static: bool = False,
    ) -> None:
        """Log one 2-D line strip (``points_xy`` shape [n, 2]) or several (a list of such arrays).

        Per-step strips are cheapest without styling: set colors once with :meth:`strip_style`.
        """
        self._check_open()
        strips = _as_strips(points_xy)
        if color is None and radius is None and label is None:
            arch = rr.LineStrips2D.from_fields(strips=strips)
        else:
            arch = rr.LineStrips2D(strips, colors=_rgba(color), radii=radius, labels=label)
        self._rec.log(entity, arch, static=static)

    def strip_style(
        self,
        entity: str,
        *,
        colors: Sequence[Sequence[int]] | None = None,
        labels: Sequence[str] | None = None,
        radius: float | None = None,
    ) -> None:
        """Static colors/labels (one per strip, in order) and radius for the strips at ``entity``."""
        self._check_open()
        self._rec.log(
            entity,
            rr.LineStrips2D.from_fields(
                colors=None if colors is None else [_rgba(c) for c in colors],
                labels=None if labels is None else list(labels),
                radii=radius,
                show_labels=labels is not None,
            ),
            static=True,
        )
        self._static_dirty = True

    def points(
        self,
        entity: str,
        points_xy: Any,
        *,
        colors: Sequence[Sequence[int]] | Sequence[int] | None = None,
        radius: float | None = None,
        static: bool = False,
    ) -> None:
        """Log 2-D points (shape [n, 2])."""
        self._check_open()
        pts = np.asarray(points_xy, dtype=np.float32).reshape(-1, 2)
        self._rec.log(entity, rr.Points2D(pts, colors=colors, radii=radius), static=static)

    def boxes(
        self,
        entity: str,
        mins_xy: Any,
        sizes_xy: Any,
        *,
        color: Sequence[int] | None = None,
        static: bool = False,
    ) -> None:
        """Log axis-aligned 2-D boxes from their lower corners and sizes (shape [n, 2] each)."""
        self._check_open()
        mins = np.asarray(mins_xy, dtype=np.float32).reshape(-1, 2)
        sizes = np.asarray(sizes_xy, dtype=np.float32).reshape(-1, 2)
        self._rec.log(entity, rr.Boxes2D(mins=mins, sizes=sizes, colors=_rgba(color)), static=static)

    def tensor(self, entity: str, array: Any, *, names: Sequence[str] | None = None) -> None:
        """Log an n-D array (e.g. a cost-to-go slice) at the current time."""
        self._check_open()
        self._rec.log(entity, rr.Tensor(np.asarray(array), dim_names=names))

    # -- lifetime -------------------------------------------------------------
    def flush(self) -> None:
        """Push everything logged so far to the file (blocking)."""
        if not self._closed:
            self._send_scalars()
            self._rec.flush()

    def close(self) -> None:
        """Flush and close the file (writes the footer). Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        try:
            self._send_scalars()
            self._rec.flush()
        finally:
            self._rec.disconnect()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return f"Recorder({str(self.path)!r}, application_id={self.application_id!r}, {state})"


def _as_strips(points_xy: Any) -> list[np.ndarray]:
    if isinstance(points_xy, np.ndarray) and points_xy.ndim == 2:
        return [points_xy.astype(np.float32, copy=False)]
    if isinstance(points_xy, Iterable):
        items = list(points_xy)
        if items and np.ndim(items[0]) == 2:
            return [np.asarray(s, dtype=np.float32).reshape(-1, 2) for s in items]
        return [np.asarray(items, dtype=np.float32).reshape(-1, 2)]
    raise TypeError("points_xy must be an [n, 2] array or a list of them")
