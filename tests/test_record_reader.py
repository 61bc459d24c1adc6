"""Reader: crashed and truncated recordings are read up to the crash; bad files are one-line errors."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from ecotai.errors import EcotaiError
from ecotai.record import Recorder, read_recording, read_summary


def _write(path, n=300, app="ecotai", summary=True, settings=True):
    with Recorder(path, application_id=app) as rec:
        if settings:
            rec.static_json("run/settings", {"controller": "cv"})
        for k in range(n):
            rec.set_time(0.1 * k, k)
            rec.scalars({"ego/speed_mps": float(k)})
            rec.line_strip("plan/speed", np.c_[np.arange(40.0), np.full(40, -k)])
        if summary:
            rec.static_json("run/summary", {"fuel_g": 1.5, "n": n})
    return path


def test_read_summary(tmp_path):
    assert read_summary(_write(tmp_path / "a.rrd")) == {"fuel_g": 1.5, "n": 300}


def test_killed_writer_is_read_up_to_the_crash(tmp_path):
    path = tmp_path / "killed.rrd"
    code = textwrap.dedent(f"""
        import os, signal, time
        from ecotai.record import SimLogger, Recorder
        log = SimLogger(Recorder({str(path)!r}, flush_tick_s=0.05))
        log.start({{"controller": "mpc", "scenario": "route19"}})
        for k in range(100000):
            log.step(0.1 * k, k, plant={{"speed_mps": 10.0, "position_m": float(k), "fuel_g": 0.01 * k}})
            time.sleep(0.002)
            if k == 300:
                time.sleep(0.3)  # let the writer push what it has
                os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL
    data = read_recording(path)
    assert data.settings == {"controller": "mpc", "scenario": "route19"}
    assert data.summary is None and not data.complete
    pos = data.get("ego/position_m")
    assert 100 <= len(pos) <= 301
    np.testing.assert_array_equal(pos.values, np.arange(len(pos)))  # a prefix, in order
    with pytest.raises(EcotaiError, match="did not finish"):
        read_summary(path)


def test_file_cut_inside_a_message(tmp_path):
    full = _write(tmp_path / "full.rrd", n=3000, summary=False)
    raw = full.read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(raw[: int(len(raw) * 0.9)])
    data = read_recording(cut)
    assert data.truncated and data.settings == {"controller": "cv"}
    # the footer-less tail (no end marker) of a complete file is not "truncated"
    assert not read_recording(full).truncated


@pytest.mark.parametrize(
    ("content", "match"),
    [(None, "no such file"), (b"", "empty file"), (b"PK\x03\x04 not rerun at all", "not a Rerun recording"),
     (b"RRF2\x00)", "truncated Rerun recording"), (b"RRF2\x00)\x00\x00\x01\x02\x00\x00\x02\x00", "no complete message")],
)
def test_bad_files(tmp_path, content, match):
    path = tmp_path / "bad.rrd"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(EcotaiError, match=match) as exc:
        read_recording(path)
    assert "\n" not in str(exc.value)


def test_other_program_and_no_summary(tmp_path):
    with pytest.raises(EcotaiError, match="application 'other_app'"):
        read_recording(_write(tmp_path / "o.rrd", app="other_app"))
    with pytest.raises(EcotaiError, match="no ecotai run settings or summary"):
        read_recording(_write(tmp_path / "n.rrd", summary=False, settings=False))
    with pytest.raises(EcotaiError, match="folder"):
        read_recording(tmp_path)
