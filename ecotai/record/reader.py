"""Read an ecotai ``.rrd`` recording back without a viewer (``rerun.chunk.RrdReader``).

``read_recording(path)`` returns the run's settings and summary (static JSON),
every scalar series (time [s], step, value, unit) and the text events.
``read_summary(path)`` returns only the summary.

A recording whose writer died mid-run (no footer, possibly a half-written last
message) is read up to the last complete message: the frame layout of the file
is scanned first and, when it ends inside a message, the complete prefix is
read from a temporary copy (``RecordingData.truncated`` is then True).

Bad input raises ``EcotaiError`` with one line: missing, empty, truncated
beyond repair or non-Rerun file; a recording of another application id; a
recording without ecotai settings or summary.
"""

from __future__ import annotations

import json
import os
import re
import struct
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader

from ecotai.errors import EcotaiError

#: The application id every ecotai recording is written with.
APPLICATION_ID = "ecotai"
SETTINGS_ENTITY = "run/settings"
SUMMARY_ENTITY = "run/summary"

_MAGIC = b"RRF2"
_FILE_HEADER = 12  # magic (4) + version (4) + options (4)
_FRAME_HEADER = 16  # kind u64 + payload length u64
_KIND_END = 0  # end-of-stream marker, followed by the footer
_KNOWN_KINDS = (1, 2, 3)  # store info, Arrow chunk, blueprint activation
_UNIT_RE = re.compile(r"^(?P<label>.*?)\s*\[(?P<unit>[^\]]*)\]\s*$")

# Entities holding bulky geometry that the summary/series reader skips.
_SKIP_CONTENT = ["+ /**", "- /plan/**", "- /dp/**"]


@dataclass(frozen=True)
class Series:
    """One scalar series: samples sorted by time."""

    time_s: np.ndarray
    """Simulated time of each sample [s]."""
    step: np.ndarray
    """Control-step index of each sample (-1 where none was set)."""
    values: np.ndarray
    """Sample values, in ``unit``."""
    unit: str = "-"
    """Unit from the series name (``speed_mps [m/s]`` -> ``m/s``)."""

    def __len__(self) -> int:
        return len(self.values)


@dataclass(frozen=True)
class Event:
    """A text event of the recording."""

    time_s: float
    """Simulated time [s] (NaN for events logged without a time)."""
    level: str
    """``DEBUG``, ``INFO``, ``WARN`` or ``ERROR``."""
    text: str
    """The message."""


@dataclass
class RecordingData:
    """Everything a review needs from one recording."""

    path: Path
    application_id: str
    recording_id: str
    settings: dict | None
    """Static JSON at ``run/settings`` (None if never written)."""
    summary: dict | None
    """Static JSON at ``run/summary`` (None if the run did not finish)."""
    series: dict[str, Series] = field(default_factory=dict)
    """Entity path (no leading slash, e.g. ``ego/speed_mps``) -> series."""
    events: list[Event] = field(default_factory=list)
    static: dict[str, Any] = field(default_factory=dict)
    """Every static JSON document by entity path."""
    truncated: bool = False
    """True when the file ended inside a message (the writer was killed)."""
    has_blueprint: bool = False
    """True when a default blueprint is stored in the file."""

    @property
    def complete(self) -> bool:
        """True when the run wrote its summary (it finished)."""
        return self.summary is not None

    def get(self, entity: str) -> Series | None:
        """The series at ``entity`` (leading slash optional), or None."""
        return self.series.get(entity.lstrip("/"))


def _scan_frames(path: Path) -> tuple[int, bool]:
    """Return (byte length of the readable prefix, whether the file is cut inside a message).

    Raises EcotaiError for an empty or non-Rerun file.
    """
    size = path.stat().st_size
    if size == 0:
        raise EcotaiError(f"{path}: empty file, not a Rerun recording")
    with open(path, "rb") as fh:
        head = fh.read(_FILE_HEADER)
        if head[:4] != _MAGIC:
            raise EcotaiError(f"{path}: not a Rerun recording (.rrd; no RRF2 header)")
        if len(head) < _FILE_HEADER:
            raise EcotaiError(f"{path}: truncated Rerun recording with no data")
        off = _FILE_HEADER
        while off < size:
            if off + _FRAME_HEADER > size:
                return off, True
            fh.seek(off)
            kind, length = struct.unpack("<QQ", fh.read(_FRAME_HEADER))
            if kind == _KIND_END:
                return size, False  # a finished file: footer follows
            if kind not in _KNOWN_KINDS:
                raise EcotaiError(f"{path}: corrupt Rerun recording (unknown message at byte {off})")
            if off + _FRAME_HEADER + length > size:
                return off, True
            off += _FRAME_HEADER + length
        return size, False


def _open_reader(path: Path) -> tuple[RrdReader, bool, str | None]:
    """An RrdReader on the file, or on a temporary copy of its complete prefix."""
    end, truncated = _scan_frames(path)
    tmp = None
    target = path
    if truncated:
        if end <= _FILE_HEADER:
            raise EcotaiError(f"{path}: truncated Rerun recording with no complete message")
        fd, tmp = tempfile.mkstemp(suffix=".rrd", prefix="ecotai-truncated-")
        with os.fdopen(fd, "wb") as out, open(path, "rb") as src:
            out.write(src.read(end))
        target = Path(tmp)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "no footer/manifest" on crashed recordings
            reader = RrdReader(target)
    except Exception as exc:
        if tmp:
            os.unlink(tmp)
        raise EcotaiError(f"{path}: unreadable Rerun recording ({_first_line(exc)})") from None
    return reader, truncated, tmp


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _as_seconds(col: pa.ChunkedArray | pa.Array) -> np.ndarray:
    if pa.types.is_duration(col.type) or pa.types.is_timestamp(col.type):
        ns = col.cast(pa.int64()).to_numpy(zero_copy_only=False)
        return ns.astype(np.float64) / 1e9
    return np.asarray(col.to_numpy(zero_copy_only=False), dtype=np.float64)


def _first_values(col: pa.Array) -> list[Any]:
    """The first element of each row of a list column (None for empty/null rows)."""
    out = []
    for row in col.to_pylist():
        out.append(row[0] if row else None)
    return out


def read_recording(path: str | Path, *, require_ecotai: bool = True) -> RecordingData:
    """Read a recording's settings, summary, scalar series and events.

    Args:
        path: the ``.rrd`` file.
        require_ecotai: raise unless the application id is ``ecotai`` and the run's
            settings or summary is present.

    Raises:
        EcotaiError: missing, empty, non-Rerun or unreadable file; another program's recording.
    """
    path = Path(path)
    if not path.exists():
        raise EcotaiError(f"{path}: no such file")
    if path.is_dir():
        raise EcotaiError(f"{path}: is a folder, not a recording")
    reader, truncated, tmp = _open_reader(path)
    try:
        return _read(reader, path, truncated, require_ecotai)
    except EcotaiError:
        raise
    except Exception as exc:
        raise EcotaiError(f"{path}: unreadable Rerun recording ({_first_line(exc)})") from None
    finally:
        if tmp:
            os.unlink(tmp)


def _read(reader: RrdReader, path: Path, truncated: bool, require_ecotai: bool) -> RecordingData:
    stores = reader.recordings()
    if not stores:
        raise EcotaiError(f"{path}: the file holds no Rerun recording")
    store = stores[0]
    if require_ecotai and store.application_id != APPLICATION_ID:
        raise EcotaiError(
            f"{path}: a recording of application {store.application_id!r}, not an ecotai recording"
        )
    has_blueprint = any(b.application_id == store.application_id for b in reader.blueprints())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chunks = reader.stream(store=store).filter(content=_SKIP_CONTENT).to_chunks()

    static: dict[str, Any] = {}
    units: dict[str, str] = {}
    parts: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
    events: list[tuple[float, int, str, str]] = []
    for chunk in chunks:
        entity = chunk.entity_path.lstrip("/")
        rb = chunk.to_record_batch()
        names = rb.schema.names
        if chunk.is_static:
            if "TextDocument:text" in names:
                text = _first_values(rb.column("TextDocument:text"))[-1]
                try:
                    static[entity] = json.loads(text) if text is not None else None
                except json.JSONDecodeError:
                    static[entity] = text
            for comp in ("SeriesLines:names", "SeriesPoints:names"):
                if comp in names:
                    name = _first_values(rb.column(comp))[-1]
                    m = _UNIT_RE.match(name or "")
                    if m:
                        units[entity] = m.group("unit")
            continue
        if "Scalars:scalars" in names:
            vals = np.array(
                [np.nan if v is None else v for v in _first_values(rb.column("Scalars:scalars"))],
                dtype=np.float64,
            )
            t = _as_seconds(rb.column("sim_time")) if "sim_time" in names else np.full(len(vals), np.nan)
            k = (
                np.asarray(rb.column("step").to_numpy(zero_copy_only=False), dtype=np.int64)
                if "step" in names
                else np.full(len(vals), -1, dtype=np.int64)
            )
            parts.setdefault(entity, []).append((t, k, vals))
        if "TextLog:text" in names:
            texts = _first_values(rb.column("TextLog:text"))
            levels = (
                _first_values(rb.column("TextLog:level"))
                if "TextLog:level" in names
                else ["INFO"] * len(texts)
            )
            t = _as_seconds(rb.column("sim_time")) if "sim_time" in names else np.full(len(texts), np.nan)
            for ti, lv, tx in zip(t, levels, texts, strict=True):
                events.append((float(ti), len(events), lv or "INFO", tx or ""))

    series: dict[str, Series] = {}
    for entity, chunks_of in parts.items():
        t = np.concatenate([p[0] for p in chunks_of])
        k = np.concatenate([p[1] for p in chunks_of])
        v = np.concatenate([p[2] for p in chunks_of])
        order = np.argsort(t, kind="stable")
        series[entity] = Series(t[order], k[order], v[order], units.get(entity, "-"))
    events.sort(key=lambda e: (np.nan_to_num(e[0], nan=-np.inf), e[1]))

    settings = static.get(SETTINGS_ENTITY)
    summary = static.get(SUMMARY_ENTITY)
    if require_ecotai and settings is None and summary is None:
        raise EcotaiError(f"{path}: no ecotai run settings or summary in the recording")
    return RecordingData(
        path=path,
        application_id=store.application_id,
        recording_id=store.recording_id,
        settings=settings if isinstance(settings, dict) else None,
        summary=summary if isinstance(summary, dict) else None,
        series=series,
        events=[Event(e[0], e[2], e[3]) for e in events],
        static=static,
        truncated=truncated,
        has_blueprint=has_blueprint,
    )


def read_summary(path: str | Path) -> dict:
    """The summary written with ``rec.static_json("run/summary", ...)``.

    Raises EcotaiError when the file is bad or the run never wrote its summary
    (it crashed: use :func:`read_recording` to read what it logged).
    """
    data = read_recording(path)
    if data.summary is None:
        raise EcotaiError(f"{path}: the run did not finish (no summary); the recording ends at "
                          f"sim_time {_last_time(data):.1f} s")
    return data.summary


def _last_time(data: RecordingData) -> float:
    ends = [s.time_s[-1] for s in data.series.values() if len(s) and np.isfinite(s.time_s[-1])]
    return float(max(ends)) if ends else 0.0
