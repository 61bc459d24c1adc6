"""Throughput of the short-term DP sweep: Taichi vs NumPy vs numba-parallel (vs a GPU).

Evaluations = stages x states (nv * ns * nt) x controls (no * nu), counted
nominally (every control of every state, including those the kernels skip as
out of grid or infeasible; all implementations skip the same ones). Every
(grid, impl) pair runs in its own subprocess so that peak memory and compile
time are its own:

- ``seconds``: median wall time of the steady-state solves (all stages, host
  tables and transfers included); ``evals_per_s`` = evaluations / seconds;
- ``compile_s``: first call minus steady call (JIT compile or kernel cache load);
- ``peak_mem_mb``: peak RSS during the run minus the RSS before the problem was built.

NumPy on the big grids is timed over fewer stages and scaled to all stages
(``estimated_from_stages`` in the row). The numba kernel is a peer written the
way a strong Python user would: the same algorithm as Taichi's default CPU
kernel (hoisted tables, t-interpolated SoC rows shared across BSG levels),
``prange`` over states, contiguous inner loop over t, fastmath. Ratios are only meaningful within one
run (the machine may be shared). Prints JSON with ``--json``.

    python benchmarks/dp_sweep.py --json
    python benchmarks/dp_sweep.py --grids S,M --impls taichi-cpu,numba
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

GRIDS = {  # name: (nv, ns, nt, stages)
    "S": (50, 20, 50, 8),
    "M": (100, 50, 200, 3),
    "L": (200, 100, 600, 2),
}
CONTROLS = (30, 10)  # (no, nu)
NUMPY_STAGES = {"S": 8, "M": 1, "L": 1}
REPEATS = {"S": 5, "M": 3, "L": 1}
IMPLS = ("taichi-cpu", "numpy", "numba", "taichi-cuda")


def make_problem(grid: str):
    """The benchmark problem of one grid (synthetic tables, windows, waiting, lead)."""
    from ecotai.kernels.synthetic import random_shortterm

    nv, ns, nt, n = GRIDS[grid]
    no, nu = CONTROLS
    p = random_shortterm(np.random.default_rng(0), nv=nv, ns=ns, nt=nt, n_stages=n, no=no, nu=nu,
                         profiles=2, p_infeasible=0.05, dt_grid_s=20.0 / nt, v_top=25.0)
    return dataclasses.replace(p, v_max_index=np.full(n + 1, nv - 1, dtype=np.int32))


# ------------------------------------------------------------------------------- numba peer
def _numba_solver():
    import numba
    from numba import prange

    @numba.njit(parallel=True, fastmath=True, cache=True)
    def move(J, pol, k, prof, vmax_k, vmax_k1, om, cost, s_lo, s_lo2, s_w, s_w1, s_first, s_stop,
             t_lo, t_lo2, t_w, t_w1, t_first, t_stop, d_min, d_max, move_ok, lead_ok, big, thresh):
        # Same algorithm as the Taichi "rows" kernel: per offset, interpolate in t the SoC
        # rows the BSG levels reach once, then one contiguous loop over t per level.
        nv, ns, nt = J.shape[1], J.shape[2], J.shape[3]
        no, nu = cost.shape[2], cost.shape[3]
        for item in prange(nv * ns):
            i = item // ns
            s = item - i * ns
            acc = np.full(nt, big, dtype=J.dtype)
            arg = np.full(nt, -1, dtype=np.int32)
            jt = np.empty((16, nt), dtype=J.dtype)
            if i <= vmax_k:
                for o in range(no):
                    j = i + om + o
                    if j < 0 or j > vmax_k1:
                        continue
                    t1, t2 = t_first[prof, i, o], t_stop[prof, i, o]
                    dmin = d_min[prof, i, o]
                    dlo, dhi = max(dmin, -s), min(d_max[prof, i, o], ns - 1 - s)
                    if t1 >= t2 or dlo > dhi:
                        continue
                    wt, wt1 = t_w[prof, i, o], t_w1[prof, i, o]  # w and 1 - w, same float type
                    l1, l2 = t_lo[prof, i, o], t_lo2[prof, i, o]
                    for d in range(dlo, dhi + 1):
                        row = J[k + 1, j, s + d]
                        buf = jt[d - dmin]
                        for t in range(t1, t2):
                            buf[t] = wt1 * row[t + l1] + wt * row[t + l2]
                    for u in range(nu):
                        if s < s_first[prof, i, o, u] or s >= s_stop[prof, i, o, u]:
                            continue
                        ws, ws1 = s_w[prof, i, o, u], s_w1[prof, i, o, u]
                        cc = cost[prof, i, o, u]
                        a = jt[s_lo[prof, i, o, u] - dmin]
                        b = jt[s_lo2[prof, i, o, u] - dmin]
                        code = o * nu + u
                        for t in range(t1, t2):
                            val = cc + ws1 * a[t] + ws * b[t]
                            if val < acc[t]:
                                acc[t] = val
                                arg[t] = code
            for t in range(nt):
                if acc[t] >= thresh or move_ok[k, t] == 0 or lead_ok[k, i, t] == 0:
                    J[k, i, s, t] = big
                    pol[k, i, s, t] = -1
                else:
                    J[k, i, s, t] = acc[t]
                    pol[k, i, s, t] = arg[t]

    @numba.njit(cache=True)
    def wait(J, pol, k, wc, lo, lo2, w, first, stop, lead_ok):
        nt = J.shape[3]
        for t in range(nt - 2, -1, -1):
            if lead_ok[k, 0, t] == 0:
                continue
            for s in range(first, stop):
                val = wc + (1 - w) * J[k, 0, s + lo, t + 1] + w * J[k, 0, s + lo2, t + 1]
                if val < J[k, 0, s, t]:
                    J[k, 0, s, t] = val
                    pol[k, 0, s, t] = -2

    def solve(p, dtype=np.float32):
        from ecotai.kernels.tables import (
            index_weights,
            lead_ok_mask,
            move_ok_mask,
            sentinel_to_inf,
            sweep_tables,
            terminal_values,
        )

        n = p.n_stages
        nv, ns, nt = p.shape
        tb = sweep_tables(p, dtype, nt)
        lead_ok = lead_ok_mask(p)
        move_ok = move_ok_mask(p).astype(np.int32)
        J = np.full((n + 1, nv, ns, nt), tb.big, dtype=dtype)
        J[n] = np.where(lead_ok[n][:, None, :], terminal_values(p, dtype, tb.big)[:, :, None], tb.big)
        pol = np.full((n, nv, ns, nt), -1, dtype=np.int32)
        li = lead_ok.astype(np.int32)
        feas = tb.s_stop > tb.s_first
        d_min = np.where(feas, tb.s_lo, 2**20).min(axis=3).astype(np.int32)
        d_max = np.where(feas, tb.s_lo2, -(2**20)).max(axis=3).astype(np.int32)
        assert not np.any(feas.any(axis=3) & (d_max - d_min + 1 > 16)), "SoC spread too wide for the peer"
        ds = (p.soc_grid[-1] - p.soc_grid[0]) / (ns - 1)
        wl, wl2, ww, wf, wsp = index_weights(np.array([float(p.wait_dsoc) / ds]), ns)
        i64 = {f: getattr(tb, f).astype(np.int64) for f in ("s_lo", "s_lo2", "s_first", "s_stop", "t_lo",
                                                             "t_lo2", "t_first", "t_stop")}
        tb = dataclasses.replace(tb, **i64)  # int64 indices: no int32/int64 mixing in the loops
        d_min, d_max = d_min.astype(np.int64), d_max.astype(np.int64)
        for k in range(n - 1, -1, -1):
            move(J, pol, k, int(p.stage_profile[k]), int(p.v_max_index[k]), int(p.v_max_index[k + 1]),
                 int(p.offset_min), tb.cost, tb.s_lo, tb.s_lo2, tb.s_w, (1 - tb.s_w).astype(dtype),
                 tb.s_first, tb.s_stop, tb.t_lo, tb.t_lo2, tb.t_w, (1 - tb.t_w).astype(dtype), tb.t_first,
                 tb.t_stop, d_min, d_max, move_ok, li, dtype(tb.big), dtype(tb.thresh))
            if np.isfinite(p.wait_cost_at(k)):
                wait(J, pol, k, dtype(min(p.wait_cost_at(k), tb.big)), int(wl[0]), int(wl2[0]), dtype(ww[0]),
                     int(wf[0]), int(wsp[0]), li)
        sentinel_to_inf(J, tb.thresh, pol)
        return J, pol

    return solve


# ------------------------------------------------------------------------------- one row
def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def run_one(grid: str, impl: str) -> dict:
    """Time one implementation on one grid (in this process)."""
    nv, ns, nt, n = GRIDS[grid]
    no, nu = CONTROLS
    rss0 = _rss_mb()
    p = make_problem(grid)
    evals_per_stage = nv * ns * nt * no * nu
    row = {"grid": grid, "impl": impl, "states": nv * ns * nt, "controls": no * nu, "stages": n}
    if impl.startswith("taichi"):
        from ecotai.kernels import init_backend, solve_shortterm

        row["arch"] = init_backend("cpu" if impl == "taichi-cpu" else "cuda", "f32")

        def solve():
            return solve_shortterm(p).J
    elif impl == "numba":
        import numba

        nb = _numba_solver()
        row["threads"] = numba.get_num_threads()

        def solve():
            return nb(p)[0]
    elif impl == "numpy":
        from ecotai.kernels import reference

        stages = NUMPY_STAGES[grid]

        def solve():
            return reference.solve_shortterm(p, dtype=np.float32, stages=stages).J
        if stages < n:
            row["estimated_from_stages"] = stages
    else:
        raise SystemExit(f"unknown impl {impl}")
    t0 = time.perf_counter()
    J = solve()
    first = time.perf_counter() - t0
    times = []
    for _ in range(REPEATS[grid] if impl != "numpy" else 1):
        t0 = time.perf_counter()
        J = solve()
        times.append(time.perf_counter() - t0)
    sec = statistics.median(times)
    stages_done = row.get("estimated_from_stages", n)
    sec_all = sec * n / stages_done
    row.update(seconds=round(sec_all, 4), evals_per_s=float(f"{evals_per_stage * n / sec_all:.4g}"),
               compile_s=round(max(0.0, first - sec), 3) if impl != "numpy" else 0.0,
               peak_mem_mb=round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - rss0, 1),
               feasible_fraction=round(float(np.isfinite(J[n - stages_done:n]).mean()), 4))
    # Cross-check the first stage computed against the NumPy reference on S.
    if grid == "S" and impl != "numpy":
        from ecotai.kernels import reference

        ref = reference.solve_shortterm(p, dtype=np.float64).J
        fin = np.isfinite(ref)
        row["max_rel_err_vs_numpy"] = float(f"{np.max(np.abs(J[fin] - ref[fin]) / np.maximum(np.abs(ref[fin]), 1e-9)):.3g}")
        row["same_feasibility"] = bool(np.array_equal(fin, np.isfinite(J)))
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object {rows: [...]}")
    ap.add_argument("--grids", default="S,M,L", help="comma-separated subset of S,M,L")
    ap.add_argument("--impls", default="auto", help="comma-separated subset of " + ",".join(IMPLS)
                    + " (auto: all CPU ones, plus taichi-cuda when a GPU is present)")
    ap.add_argument("--one", nargs=2, metavar=("GRID", "IMPL"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(run_one(*a.one)))
        return 0
    grids = [g.strip() for g in a.grids.split(",") if g.strip()]
    if a.impls == "auto":
        from ecotai.kernels.backend import probe

        impls = ["taichi-cpu", "numba", "numpy"] + (["taichi-cuda"] if probe("cuda") else [])
    else:
        impls = [i.strip() for i in a.impls.split(",") if i.strip()]
    bad = [g for g in grids if g not in GRIDS] + [i for i in impls if i not in IMPLS]
    if bad:
        ap.error(f"unknown grid/impl {bad}")
    rows = []
    info = {"cpu_count": os.cpu_count(), "loadavg_start": os.getloadavg()[0]}
    for g in grids:
        for impl in impls:
            print(f"[dp_sweep] {g} {impl} ...", file=sys.stderr, flush=True)
            out = subprocess.run([sys.executable, __file__, "--one", g, impl], capture_output=True, text=True)
            if out.returncode != 0:
                rows.append({"grid": g, "impl": impl, "error": out.stderr.strip().splitlines()[-1:]})
                continue
            rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    info["loadavg_end"] = os.getloadavg()[0]
    for g in grids:
        base = {r["impl"]: r.get("evals_per_s") for r in rows if r["grid"] == g}
        for r in rows:
            if r["grid"] == g and base.get("numpy") and r.get("evals_per_s"):
                r["x_numpy"] = round(r["evals_per_s"] / base["numpy"], 1)
            if r["grid"] == g and base.get("numba") and r.get("evals_per_s"):
                r["x_numba"] = round(r["evals_per_s"] / base["numba"], 2)
    if a.json:
        print(json.dumps({"rows": rows, "machine": info}, indent=2))
    else:
        cols = ("grid", "impl", "evals_per_s", "seconds", "compile_s", "peak_mem_mb", "x_numpy", "x_numba")
        print(" ".join(f"{c:>12}" for c in cols))
        for r in rows:
            print(" ".join(f"{str(r.get(c, '')):>12}" for c in cols) + ("  (numpy estimated from "
                  f"{r['estimated_from_stages']} stage(s))" if "estimated_from_stages" in r else ""))
        print(f"machine: {info}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
