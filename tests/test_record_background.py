"""BackgroundRecorder: rerun runs in a child process; the parent never imports it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from ecotai.record import read_recording
from ecotai.record.background import BackgroundRecorder


def test_round_trip_and_no_rerun_in_the_parent(tmp_path):
    path = tmp_path / "bg.rrd"
    code = textwrap.dedent(f"""
        import sys
        import numpy as np
        from ecotai.record import SimLogger
        with SimLogger({str(path)!r}) as log:
            log.start({{"controller": "mpc"}}, signals=[{{"id": "J1", "position_m": 50.0}}])
            for k in range(200):
                log.step(0.1 * k, k, plant={{"speed_mps": float(k), "position_m": 2.0 * k}},
                         obs={{"lead": {{"gap_m": 20.0, "speed_mps": 5.0, "position_m": 2.0 * k + 20}}}},
                         command={{"target_speed_mps": 1.0, "plan": {{"time_s": 0.1 * k + np.arange(3.0),
                                   "position_m": np.arange(3.0), "speed_mps": np.ones(3)}}}},
                         signal_states={{"J1": "R" if k < 50 else "G"}})
            log.event("replan", "INFO")
            log.finish({{"fuel_g": 12.5, "third": 1 / 3}})
        print("rerun" in sys.modules)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"  # the parent process never imported rerun
    data = read_recording(path)
    assert data.summary == {"fuel_g": 12.5, "third": 1 / 3} and data.settings == {"controller": "mpc"}
    np.testing.assert_array_equal(data.get("ego/speed_mps").values, np.arange(200.0))
    assert len(data.get("signals/J1/red_m")) == 50 and data.events[-1].text == "replan"
    assert not data.truncated


def test_parent_killed_child_finishes_the_file(tmp_path):
    path = tmp_path / "killed.rrd"
    code = textwrap.dedent(f"""
        import os, signal, time
        from ecotai.record import SimLogger
        from ecotai.record.background import BackgroundRecorder
        log = SimLogger(BackgroundRecorder({str(path)!r}, flush_tick_s=0.05))
        log.start({{"controller": "mpc"}})
        for k in range(400):
            log.step(0.1 * k, k, plant={{"speed_mps": 1.0, "position_m": float(k)}})
            time.sleep(0.001)
        time.sleep(0.3)
        print(log.rec.pid, flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL
    child = int(proc.stdout.strip())
    _wait_gone(child)
    data = read_recording(path)
    assert data.settings == {"controller": "mpc"} and data.summary is None
    assert not data.truncated  # the child closed the file properly after the parent died
    pos = data.get("ego/position_m")
    assert len(pos) == 400
    np.testing.assert_array_equal(pos.values, np.arange(400.0))


def _wait_gone(pid: int, timeout_s: float = 60.0) -> None:
    import time

    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    raise AssertionError(f"writer {pid} still running")


def test_a_dead_writer_is_a_warning_not_a_crash(tmp_path):
    rec = BackgroundRecorder(tmp_path / "dead.rrd", flush_tick_s=0.05)
    os.kill(rec.pid, signal.SIGKILL)
    rec._child.wait()
    rec.set_time(0.0, 0)
    rec.scalars({"ego/speed_mps": 1.0})
    with pytest.warns(RuntimeWarning, match="writer failed"):
        rec.close()
    with pytest.raises(RuntimeError, match="closed"):
        rec.scalars({"a": 1.0})


def test_unwritable_path(tmp_path):
    from ecotai.errors import EcotaiError

    with pytest.raises(EcotaiError, match="folder"):
        BackgroundRecorder(tmp_path)
    (tmp_path / "f").write_text("")
    with pytest.raises(EcotaiError, match="cannot write"):
        BackgroundRecorder(tmp_path / "f" / "x.rrd")
