"""What :class:`~ecotai.record.recorder.Recorder` and
:class:`~ecotai.record.background.BackgroundRecorder` share: event levels, the
closed state and the context manager (no rerun import, so the background parent
stays rerun-free).
"""

from __future__ import annotations

from pathlib import Path
from typing import Self

#: Allowed levels of ``event`` (Rerun's TextLog levels).
LEVELS = ("DEBUG", "INFO", "WARN", "ERROR")


def check_level(level: str) -> str:
    """``level`` upper-cased (``WARNING`` -> ``WARN``); ValueError unless in :data:`LEVELS`."""
    lv = level.upper()
    lv = "WARN" if lv == "WARNING" else lv
    if lv not in LEVELS:
        raise ValueError(f"level {level!r} is not one of {', '.join(LEVELS)}")
    return lv


class RecordingLifecycle:
    """Mixin: ``closed``, the open check and ``with`` support for a recorder.

    The class sets ``path`` and ``_closed`` and defines ``event`` and ``close``;
    leaving a ``with`` block by an exception logs it as an ERROR event first.
    """

    path: Path
    _closed: bool

    @property
    def closed(self) -> bool:
        """True once :meth:`close` ran."""
        return self._closed

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"recording {self.path} is closed")

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc is not None and not self._closed:
            self.event(f"run aborted: {exc_type.__name__}: {exc}", level="ERROR")
        self.close()
