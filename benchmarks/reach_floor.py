"""How thin can an exact reachable-set sweep be? The read closure of real short-term problems.

The reach sweep (``ecotai.kernels.reach``) evaluates, per (boundary, velocity), a band of
time nodes: a superset of the nodes the backward sweep's interpolation can read on the way
from the start. This script measures the floor under any exact sweep that evaluates fewer
nodes: the *read closure* of the start, node by node (no bands, SoC resolved too) and
restricted to nodes whose cost-to-go is finite in the full sweep (a node with J = +inf needs no
evaluation: the reach sweep leaves +inf there). A node is in the closure when it is a
neighbour node of the start, or read with non-zero weight by a move or a wait (the floor /
ceil nodes of ``kernels.tables.index_weights`` in SoC and time, the window, gap and velocity
limits of the sweep applied) out of a closure node with finite J. Each closure node's J can
reach the start's through an interpolation weight, so a sweep that skips one without a
bound on the cost may give another J at the start for some stage costs; the test checks the
other direction (sweeping only the closure gives the full sweep's J on it).

Per problem: ``full`` (nv * ns * nt * N, the full sweep's states), ``reach`` (the band sweep's
``states_swept``), ``closure`` (the floor) and ``finite`` (states with finite J in the full
sweep, for scale); the summary gives the medians and the ratios full / reach and full /
closure. The problems are ``benchmarks/mpc_solve.py``'s (captured from a route19 trip into
``$ECOTAI_CACHE/mpc_problems`` on first use) or the four in ``tests/data``:

    python benchmarks/reach_floor.py --json
    python benchmarks/reach_floor.py --tests-data --json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from mpc_capture import capture, capture_dir, load_problems  # noqa: E402


def analyse(problems) -> dict:
    from ecotai.kernels import init_backend, solve_shortterm
    from ecotai.kernels.reach import read_closure

    init_backend("cpu", "f64")
    rows = []
    for p, i0, soc0, _ in problems:
        v0 = float(p.v_grid[i0])
        full = solve_shortterm(p)
        reach = solve_shortterm(p, start=(v0, soc0, 0.0))
        J = np.asarray(full.J)
        closure = read_closure(p, J, v0, soc0)
        n = p.n_stages
        nv, ns, nt = p.shape
        rows.append({"full": nv * ns * nt * n, "reach": int(reach.states_swept),
                     "closure": int(closure[:n].sum()), "finite": int(np.isfinite(J[:n]).sum()),
                     "j_start_equal": bool(np.array_equal(np.asarray(reach.J)[0][closure[0]], J[0][closure[0]]))})
    med = {k: statistics.median(r[k] for r in rows) for k in ("full", "reach", "closure", "finite")}
    return {"problems": len(rows), "median": med,
            "full_over_reach": round(med["full"] / med["reach"], 2),
            "full_over_closure": round(med["full"] / med["closure"], 2),
            "full_over_closure_per_problem_min_max": [round(min(r["full"] / r["closure"] for r in rows), 2),
                                                      round(max(r["full"] / r["closure"] for r in rows), 2)],
            "reach_over_closure": round(med["reach"] / med["closure"], 2),
            "closure_j_equal_reach": all(r["j_start_equal"] for r in rows), "rows": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--count", type=int, default=50, help="captured problems to analyse")
    ap.add_argument("--tests-data", action="store_true", help="the four route19 problems in tests/data instead")
    a = ap.parse_args(argv)
    if a.tests_data:
        from ecotai.kernels.archive import load_shortterm

        files = sorted((Path(__file__).resolve().parents[1] / "tests" / "data").glob("route19_shortterm_*.npz"))
        probs = []
        for f in files:
            p, ex = load_shortterm(f)
            probs.append((p, int(ex["i0"]), float(ex["soc0"]), None))
    else:
        folder = capture_dir()
        if len(list(folder.glob("p*.npz"))) < a.count:
            print(f"[reach_floor] capturing {a.count} problems from a route19 trip ...", file=sys.stderr, flush=True)
            folder = capture(a.count, every=10)
        probs = load_problems(folder)[:a.count]
    res = analyse(probs)
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        print(json.dumps({k: v for k, v in res.items() if k != "rows"}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
