"""A recorder whose Rerun work runs in a child process, off the simulation's critical path.

:class:`BackgroundRecorder` has the methods of :class:`~ecotai.record.recorder.Recorder`
but never imports rerun: each call is queued (about a microsecond), a thread
pickles the queue every ``flush_tick_s`` and writes it to the stdin of a child
``python -m ecotai.record.background PATH APP_ID``, which replays the calls on a
real ``Recorder``. The child's start-up (importing rerun, storing the
blueprint: about a second of CPU) overlaps the simulation instead of delaying it.

Crash behaviour: if the parent dies (even by SIGKILL) the child reads EOF,
closes the file properly (footer included) and exits — at most the last
``flush_tick_s`` of calls is lost; an exception or a normal exit loses nothing
(``close()`` runs from the context manager, ``SimLogger`` and an atexit hook).
If the child fails, the parent warns once and keeps running without a recording.
"""

from __future__ import annotations

import atexit
import os
import pickle
import select
import signal
import subprocess
import sys
import threading
import warnings
from pathlib import Path
from typing import Any

from ecotai.errors import EcotaiError
from ecotai.record.lifecycle import RecordingLifecycle, check_level

#: Recorder methods a BackgroundRecorder forwards.
FORWARDED = ("set_time", "declare_series", "scalars", "event", "static_json", "line_strip",
             "strip_style", "points", "boxes", "tensor", "flush")


class BackgroundRecorder(RecordingLifecycle):
    """``Recorder``'s API, written by a child process (see the module docstring).

    Args:
        path: the ``.rrd`` file; parent folders are created; must be writable.
        application_id: Rerun application id (``ecotai``).
        flush_tick_s: how often queued calls are handed to the child [s of wall time].
        close_timeout_s: how long ``close()`` waits for the child to finish the file [s].
    """

    def __init__(self, path: str | Path, *, application_id: str = "ecotai", flush_tick_s: float = 1.0,
                 close_timeout_s: float = 120.0) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise EcotaiError(f"{self.path}: is a folder; give a file name like run.rrd")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, "wb"):
                pass
        except OSError as exc:
            raise EcotaiError(f"{self.path}: cannot write the recording ({exc.strerror})") from None
        self.application_id = application_id
        self.sim_time_s: float | None = None
        self.step: int | None = None
        self._tick = float(flush_tick_s)
        self._close_timeout_s = float(close_timeout_s)
        self._queue: list[tuple[str, tuple, dict]] = []
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = False
        self._closed = False
        self._failed = False
        self._child = subprocess.Popen(
            [sys.executable, "-m", "ecotai.record.background", str(self.path), application_id],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            env={**os.environ, "PYTHONWARNINGS": "ignore"},
        )
        self._thread = threading.Thread(target=self._pump, name="ecotai-recorder", daemon=True)
        self._thread.start()
        atexit.register(self.close)

    # -- the Recorder API (queued) ----------------------------------------------
    def _call(self, name: str, *args: Any, **kwargs: Any) -> None:
        self._check_open()
        with self._lock:
            self._queue.append((name, args, kwargs))

    def set_time(self, sim_time_s: float, step: int | None = None) -> None:
        """Set ``sim_time`` [s] (and ``step``) for what is logged next."""
        self.sim_time_s = float(sim_time_s)
        if step is not None:
            self.step = int(step)
        self._call("set_time", self.sim_time_s, step if step is None else int(step))

    def scalars(self, values, units=None) -> None:
        """Log scalars ``{entity: value}`` at the current time (None/NaN skipped)."""
        if self.sim_time_s is None:
            raise RuntimeError("call set_time() before scalars()")
        self._call("scalars", dict(values), units)

    def event(self, text: str, level: str = "INFO", entity: str = "events") -> None:
        """A text event with a level (DEBUG, INFO, WARN, ERROR)."""
        self._call("event", str(text), check_level(level), entity)

    def static_json(self, entity: str, obj: Any) -> None:
        """Static JSON at ``entity``; handed to the child at once (settings, summary)."""
        self._call("static_json", entity, obj)
        self._wake.set()

    def declare_series(self, entity: str, **kwargs: Any) -> None:
        """See :meth:`Recorder.declare_series`."""
        self._call("declare_series", entity, **kwargs)

    def line_strip(self, entity: str, points_xy: Any, **kwargs: Any) -> None:
        """See :meth:`Recorder.line_strip`."""
        self._call("line_strip", entity, points_xy, **kwargs)

    def strip_style(self, entity: str, **kwargs: Any) -> None:
        """See :meth:`Recorder.strip_style`."""
        self._call("strip_style", entity, **kwargs)

    def points(self, entity: str, points_xy: Any, **kwargs: Any) -> None:
        """See :meth:`Recorder.points`."""
        self._call("points", entity, points_xy, **kwargs)

    def boxes(self, entity: str, mins_xy: Any, sizes_xy: Any, **kwargs: Any) -> None:
        """See :meth:`Recorder.boxes`."""
        self._call("boxes", entity, mins_xy, sizes_xy, **kwargs)

    def tensor(self, entity: str, array: Any, **kwargs: Any) -> None:
        """See :meth:`Recorder.tensor`."""
        self._call("tensor", entity, array, **kwargs)

    def flush(self) -> None:
        """Hand everything queued to the child now (does not wait for the file)."""
        if not self._closed:
            self._call("flush")
            self._wake.set()

    # -- plumbing ----------------------------------------------------------------
    def _pump(self) -> None:
        """Thread: every tick (or on demand), pickle the queue into the child's stdin."""
        while True:
            self._wake.wait(self._tick)
            self._wake.clear()
            with self._lock:
                batch, self._queue = self._queue, []
                stop = self._stop
            if batch and not self._failed:
                try:
                    pickle.dump(batch, self._child.stdin, protocol=pickle.HIGHEST_PROTOCOL)
                    self._child.stdin.flush()
                except (BrokenPipeError, OSError, ValueError):
                    self._failed = True
            if stop:
                return

    def close(self) -> None:
        """Send what is queued, let the child finish the file and wait for it. Safe twice."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        with self._lock:
            self._stop = True
        self._wake.set()
        self._thread.join()
        try:
            self._child.stdin.close()
        except OSError:
            pass
        # The child prints "done" once the file is complete; its interpreter shutdown
        # after that is not waited for.
        done = False
        if not self._failed:
            ready, _, _ = select.select([self._child.stdout], [], [], self._close_timeout_s)
            done = bool(ready) and self._child.stdout.readline().strip() == b"done"
        if not done:
            if self._child.poll() is None:
                self._child.kill()
            rc = self._child.wait()
            warnings.warn(f"{self.path}: the recording writer failed (exit code {rc}); "
                          "the recording may be incomplete", RuntimeWarning, stacklevel=2)
        self._child.stdout.close()

    @property
    def pid(self) -> int:
        """Process id of the writer child."""
        return self._child.pid

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return f"BackgroundRecorder({str(self.path)!r}, pid={self._child.pid}, {state})"


def _child_main(argv: list[str]) -> int:
    """The writer child: replay pickled batches of calls on a Recorder until EOF."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C: the parent decides; EOF ends us
    path, app_id = argv[0], argv[1]
    from ecotai.record.recorder import Recorder

    rec = Recorder(path, application_id=app_id, flush_tick_s=0.2)
    inp = sys.stdin.buffer
    try:
        while True:
            try:
                batch = pickle.load(inp)
            except EOFError:
                break
            except pickle.UnpicklingError:  # parent killed mid-write: a torn last batch
                break
            for name, args, kwargs in batch:
                if name in FORWARDED:
                    getattr(rec, name)(*args, **kwargs)
    finally:
        rec.close()
    sys.stdout.write("done\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(_child_main(sys.argv[1:]))
