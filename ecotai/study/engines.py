"""Engines that run study trips: worker processes on this machine (``local``) or Ray tasks (``ray``).

An engine takes the trips and yields their result rows as they finish (in
completion order). A trip never knows which engine runs it: both call
:func:`ecotai.study.trip.run_trip` in a process of their own (libsumo runs one
simulation per process, and each worker runs one trip at a time).

``ray``: ``address=None`` starts a local Ray instance with ``num_cpus = jobs``
and stops it afterwards; an address joins that cluster (its CPUs decide the
parallelism). An address that does not answer raises ``EcotaiError`` within
:data:`CONNECT_TIMEOUT_S`.
"""

from __future__ import annotations

import os
import socket
import threading
from collections.abc import Iterable, Iterator

from ecotai.errors import EcotaiError
from ecotai.study.spec import Trip
from ecotai.study.trip import run_trip

ENGINES = ("local", "ray")
CONNECT_TIMEOUT_S = 25.0
"""Longest wait for ``ray.init`` to join a cluster [s] (plus a 5 s TCP probe first)."""


def _order(trips: list[Trip]) -> list[Trip]:
    """Trips of the same coordinates together (so a stopped study leaves complete pairs), the longest
    (eco) first within each, in the study's enumeration order."""
    first: dict[tuple, int] = {}
    for i, t in enumerate(trips):
        first.setdefault((t.scenario, t.driver, t.seed, t.departure), i)
    return sorted(trips, key=lambda t: (first[(t.scenario, t.driver, t.seed, t.departure)], t.controller != "eco"))


PARENT_POLL_S = 1.0
"""How often a local worker checks that the study process still runs [s]."""


def _worker_init() -> None:
    """A local worker's stdout goes to stderr (Taichi and libsumo print there), keeping ``--json``
    clean; and the worker exits within ``PARENT_POLL_S`` once the study process is gone. Why:
    a study killed by a signal that reaches only its own process (``kill``, SIGTERM) left its
    workers running, each finishing its trip at full CPU with no one to take the result."""
    import sys

    sys.stdout.flush()
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    parent = os.getppid()

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            threading.Event().wait(PARENT_POLL_S)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def run_local(trips: Iterable[Trip], settings_hash: str, version: str, jobs: int = 1) -> Iterator[dict]:
    """Run the trips in ``jobs`` spawned worker processes; yield rows as they finish."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    trips = _order(list(trips))
    if not trips:
        return
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    with ProcessPoolExecutor(max_workers=max(1, jobs), mp_context=mp.get_context("spawn"),
                             initializer=_worker_init) as ex:
        futs = [ex.submit(run_trip, t, settings_hash, version) for t in trips]
        try:
            for f in as_completed(futs):
                yield f.result()
        finally:
            for f in futs:
                f.cancel()


def _probe(address: str) -> None:
    """Raise ``EcotaiError`` unless ``host:port`` accepts a TCP connection within 5 s."""
    addr = address.removeprefix("ray://")
    host, _, port = addr.rpartition(":")
    if not host or not port.isdigit():
        raise EcotaiError(f"--address {address!r}: expected HOST:PORT (e.g. 10.0.0.5:6379) or 'auto'")
    try:
        with socket.create_connection((host, int(port)), timeout=5.0):
            pass
    except OSError as exc:
        raise EcotaiError(f"--address {address}: no Ray cluster answers there ({exc})") from None


def _ray_init(ray, address: str | None, jobs: int) -> None:
    env = {"env_vars": {"OMP_NUM_THREADS": "1"}}
    if address is None:
        ray.init(num_cpus=max(1, jobs), include_dashboard=False, log_to_driver=False, runtime_env=env)
        return
    if address != "auto":
        _probe(address)
    err: list[BaseException] = []

    def connect() -> None:
        try:
            ray.init(address=address, log_to_driver=False, runtime_env=env)
        except BaseException as exc:  # noqa: BLE001 - reported below
            err.append(exc)

    th = threading.Thread(target=connect, daemon=True)
    th.start()
    th.join(CONNECT_TIMEOUT_S)
    if th.is_alive():
        raise EcotaiError(f"--address {address}: Ray did not connect within {CONNECT_TIMEOUT_S:.0f} s")
    if err:
        raise EcotaiError(f"--address {address}: Ray could not connect ({' '.join(str(err[0]).split())[:300]})")


def run_ray(trips: Iterable[Trip], settings_hash: str, version: str, jobs: int = 1,
            address: str | None = None) -> Iterator[dict]:
    """Run every trip as a Ray task (1 CPU each); yield rows as they finish; stop a Ray started here."""
    try:
        import ray
    except ImportError as exc:
        raise EcotaiError(f"--engine ray needs ray ({exc}); `pip install ray`") from None
    trips = _order(list(trips))
    if not trips:
        return
    if ray.is_initialized():
        raise EcotaiError("Ray is already initialised in this process")
    _ray_init(ray, address, jobs)
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(run_trip)
        pending = [task.remote(t, settings_hash, version) for t in trips]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
        ray.shutdown()


def run_trips(engine: str, trips: Iterable[Trip], settings_hash: str, version: str, jobs: int = 1,
              address: str | None = None) -> Iterator[dict]:
    """Dispatch to :func:`run_local` or :func:`run_ray`."""
    if engine == "local":
        if address is not None:
            raise EcotaiError("--address needs --engine ray")
        return run_local(trips, settings_hash, version, jobs)
    if engine == "ray":
        return run_ray(trips, settings_hash, version, jobs, address)
    raise EcotaiError(f"--engine {engine!r} is not an engine (allowed: {', '.join(ENGINES)})")
