"""Rerun recordings: the only package that imports rerun.

- :class:`~ecotai.record.recorder.Recorder` writes an ``.rrd`` file (no viewer spawned);
  :class:`~ecotai.record.background.BackgroundRecorder` has the same methods and does the
  Rerun work in a child process (what ``SimLogger(path)`` uses).
- :class:`~ecotai.record.steplog.SimLogger` logs the co-simulation's control steps.
- :mod:`ecotai.record.reader` reads a recording back (``read_summary``, ``read_recording``).

Names are imported lazily, so ``import ecotai.record`` does not load rerun.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Recorder": "ecotai.record.recorder",
    "BackgroundRecorder": "ecotai.record.background",
    "unit_from_name": "ecotai.record.recorder",
    "SimLogger": "ecotai.record.steplog",
    "read_summary": "ecotai.record.reader",
    "read_recording": "ecotai.record.reader",
    "RecordingData": "ecotai.record.reader",
    "default_blueprint": "ecotai.record.blueprint",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'ecotai.record' has no attribute {name!r}")
