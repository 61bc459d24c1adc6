"""Checks of a built network: stop lines where the scenario puts them, signals that follow SPaT."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from ecotai import spat
from ecotai.errors import EcotaiError
from ecotai.scenario import Scenario
from ecotai.sim import sumo as S
from ecotai.sim.network import RouteMap

TOLERANCE_M = 0.05
"""Largest stop-line difference accepted [m]."""


def check_network(scen: Scenario, rm: RouteMap, duration_s: float = 300.0) -> dict:
    """Compare stop lines and simulated signal states with the scenario; raise on a mismatch.

    Runs SUMO without vehicles for ``duration_s`` and compares every signal's
    state on the route's link with :func:`ecotai.spat.signal_state` at every step.
    Returns a report (JSON-ready).
    """
    lines = []
    for kind, items in (("signal", scen.signals), ("stop_sign", scen.stop_signs)):
        for f in items:
            got = rm.stop_lines.get(f.id)
            if got is None or abs(got - f.position_m) > TOLERANCE_M:
                raise EcotaiError(f"{scen.source or scen.name}: {kind} {f.id} stop line at {got} m, "
                                  f"scenario says {f.position_m:g} m")
            lines.append({"id": f.id, "kind": kind, "position_m": f.position_m, "stop_line_m": got})
    work = Path(tempfile.mkdtemp(prefix="ecotai-check-"))
    steps = mismatches = 0
    try:
        routes = work / "empty.rou.xml"
        routes.write_text("<routes/>\n")
        with S.sumo_session(rm, routes, scen, work) as ls:
            tls = [(sig, rm.tls_ids[sig.id], rm.tls_link_index[sig.id]) for sig in scen.signals]
            t_prev = ls.simulation.getTime()
            while t_prev < duration_s:
                ls.simulationStep()
                for sig, tid, idx in tls:
                    c = ls.trafficlight.getRedYellowGreenState(tid)[idx]
                    got = "G" if c in "Gg" else "Y" if c in "yY" else "R"
                    if got != spat.signal_state(sig, t_prev):
                        mismatches += 1
                t_prev = ls.simulation.getTime()
                steps += 1
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if mismatches:
        raise EcotaiError(f"{scen.name}: SUMO's signals differ from the SPaT program in {mismatches} of "
                          f"{steps * len(scen.signals)} signal-steps")
    return {"scenario": scen.name, "net_file": rm.net_file, "route_length_m": rm.route_length_m,
            "route_edges": len(rm.route_edges), "stop_lines": lines, "signals_checked_s": duration_s,
            "spat_mismatches": mismatches, "cache_key": rm.cache_key}
