"""Study engines: bit-identical trips whatever the engine, the workers and the order; kill and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ecotai.study.engines import run_local, run_ray
from ecotai.study.results import read_rows
from ecotai.study.spec import Trip, load_study
from ecotai.study.trip import TIMING_KEYS

pytestmark = pytest.mark.sumo

STUDY = Path(__file__).parent / "data" / "study_mini.toml"


@pytest.fixture(scope="module")
def spec():
    return load_study(STUDY)


def _strip(rows):
    return {r["key"]: {k: v for k, v in r.items() if k not in TIMING_KEYS} for r in rows}


@pytest.fixture(scope="module")
def local_two(spec):
    return _strip(run_local(spec.trips(), spec.settings_hash(), "test", jobs=2))


def test_one_worker_in_reverse_order_equals_two_workers(spec, local_two):
    one = _strip(run_local(list(reversed(spec.trips())), spec.settings_hash(), "test", jobs=1))
    assert len(one) == len(spec.trips()) == 8
    assert one == local_two
    assert all(r["status"] == "ok" for r in one.values())
    # the coordinates decide the trip: the drivers and seeds give different trips, the runs share a lead
    fuels = {(r["driver"], r["seed"]) for r in one.values()}
    assert len(fuels) == 4 and len({r["fuel_g"] for r in one.values()}) == 8


@pytest.mark.slow
def test_ray_equals_local(spec, local_two):
    """One Ray start for the suite: 2 CPUs, shut down by the engine."""
    import ray

    rows = _strip(run_ray(spec.trips(), spec.settings_hash(), "test", jobs=2))
    assert not ray.is_initialized()
    assert rows == local_two


def test_a_failing_trip_is_recorded_and_the_others_run(spec):
    good = spec.trips()[0]
    bad = Trip(good.scenario, "/nonexistent/scenario.toml", 0, 0, "idm", "baseline", None, (), 1)
    bad = Trip("broken", bad.scenario_ref, 0, 0, "idm", "baseline", None, (), 1)
    rows = {r["key"]: r for r in run_local([bad, good], spec.settings_hash(), "test", jobs=1)}
    assert rows[bad.key]["status"].startswith("error: ConfigError") and "\n" not in rows[bad.key]["status"]
    assert rows[good.key]["status"] == "ok"


@pytest.mark.slow
def test_killed_and_resumed_study_has_every_trip_once(spec, local_two, tmp_path):
    out = tmp_path / "res"
    cmd = [sys.executable, "-m", "ecotai.cli.main", "study", str(STUDY), "--jobs", "1", "--out", str(out),
           "--no-plots"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 120:
            if (out / "trips.parquet").exists() and len(read_rows(out / "trips.parquet")) >= 2:
                break
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the study and its worker, mid-way
        proc.wait()
    done = len(read_rows(out / "trips.parquet"))
    assert 2 <= done < 8
    r = subprocess.run(cmd + ["--resume", "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(r.stdout)  # stdout is only the JSON
    assert res["trips_skipped"] == done and res["trips_run"] == 8 - done and res["trips_failed"] == 0
    rows = read_rows(out / "trips.parquet")
    assert sorted(r["key"] for r in rows) == sorted(t.key for t in spec.trips())  # each trip exactly once
    got = {k: {c: v for c, v in r.items() if c not in ("code_version",)} for k, r in _strip(rows).items()}
    want = {k: {c: v for c, v in r.items() if c not in ("code_version",)} for k, r in local_two.items()}
    assert got == want
    assert (out / "summary.csv").read_text().startswith("scenario,driver,controller")


def test_local_workers_keep_stdout_clean_for_json():
    """Taichi and libsumo print on the worker's fd 1; the worker sends it to stderr."""
    code = ("from ecotai.study.engines import _worker_init; _worker_init(); print('py'); "
            "import os; os.write(1, b'fd')")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout == "" and "py" in r.stderr and "fd" in r.stderr


def _alive(pid: int) -> bool:
    """The process runs (an exited one not yet reaped by its new parent counts as gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        status = open(f"/proc/{pid}/status").read()
    except OSError:
        return True
    return "State:\tZ" not in status


def test_a_worker_exits_when_its_study_process_is_killed(tmp_path):
    """The study process is killed alone (SIGKILL, not its group): its worker, busy with a
    long task, exits within a few seconds instead of running on."""
    pid_file = tmp_path / "worker.pid"
    code = ("import multiprocessing as mp, os, time\n"
            "from concurrent.futures import ProcessPoolExecutor\n"
            "from ecotai.study.engines import _worker_init\n"
            "def busy(path):\n"
            "    open(path, 'w').write(str(os.getpid()))\n"
            "    time.sleep(120)\n"
            "if __name__ == '__main__':\n"
            "    with ProcessPoolExecutor(1, mp_context=mp.get_context('spawn'), initializer=_worker_init) as ex:\n"
            f"        ex.submit(busy, {str(pid_file)!r}).result()\n")
    script = tmp_path / "study_like.py"
    script.write_text(code)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        t0 = time.monotonic()
        while not pid_file.exists() or not pid_file.read_text():
            assert time.monotonic() - t0 < 60, "the worker never started"
            time.sleep(0.1)
        worker = int(pid_file.read_text())
        time.sleep(1.5)  # longer than the watch's poll: the worker stays while its parent runs
        assert _alive(worker)
    finally:
        proc.kill()
        proc.wait()
    t0 = time.monotonic()
    while time.monotonic() - t0 < 15:
        if not _alive(worker):
            break
        time.sleep(0.2)
    else:
        os.kill(worker, signal.SIGKILL)
        pytest.fail("the worker outlived its study process by 15 s")

