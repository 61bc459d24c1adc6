"""Real short-term problems solved full and reachable: Taichi CPU, numba (and a GPU when present).

The problems are the MPC's own: ``mpc_capture.capture`` runs a route19 eco +
GRU-ED trip (departure 0) and saves about 50 of the short-term problems it
built, with their start states, into ``$ECOTAI_CACHE/mpc_problems`` (not
committed; the first run takes the trip's time, later runs reuse the files).
Every implementation solves every problem in both modes in its own
subprocess (one Taichi/numba runtime each, compile excluded by a warm-up
solve); per row:

- ``median_ms`` / ``p95_ms``: solve wall time per problem (host tables, reach set and
  transfers included, the MPC's rollout not);
- ``states_swept``: median (i, s, t) states per problem whose controls were evaluated;
- ``horizon_time_s``: the time grid's span; the ``reach`` rows at twice the MPC's span
  solve the same problems on a time grid twice as long (same step; the lead prediction
  extended at its last speed, as the builder extends it beyond the predictor's horizon).

``plans_identical``: the MPC's rollout (``ecotai.kernels.rollout``) from each problem's start
gives bit-identical plans (speeds, SoC, times, BSG torques, feasibility) from the reach
and the full solution of every implementation. ``taichi-cuda`` rows appear only where a
CUDA GPU is found (probed in a subprocess). The numba peer is the Taichi rows kernel's
algorithm (``benchmarks/dp_sweep.py``) over the same work lists. Ratios are only
meaningful within one run (the machine may be shared).

    python benchmarks/mpc_solve.py --json
    python benchmarks/mpc_solve.py --impls taichi-cpu --count 20
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from mpc_capture import capture, capture_dir, extend_time_grid, load_problems  # noqa: E402

IMPLS = ("taichi-cpu", "numba", "taichi-cuda")
PLAN_KEYS = ("speed_mps", "soc", "time_s", "wait_s", "offset", "bsg_level", "feasible")


# ------------------------------------------------------------------------------- numba peer
def numba_solver():
    """solve(problem, start|None, dtype) -> (J, states_swept): the rows algorithm over work lists."""
    import numba
    from numba import prange

    @numba.njit(parallel=True, fastmath=True, cache=True)
    def move(J, pol, k, prof, vmax_k, vmax_k1, om, cost, s_lo, s_lo2, s_w, s_w1, s_first, s_stop,
             t_lo, t_lo2, t_w, t_w1, t_first, t_stop, d_min, d_max, move_ok, lead_ok, big, thresh,
             wi, wta, wtb, w0, nw):
        ns = J.shape[2]
        no, nu = cost.shape[2], cost.shape[3]
        for item in prange(nw * ns):
            w = item // ns
            s = item - w * ns
            i, ta, tb = wi[w0 + w], wta[w0 + w], wtb[w0 + w]
            n = tb - ta
            acc = np.full(n, big, dtype=J.dtype)
            arg = np.full(n, -1, dtype=np.int32)
            jt = np.empty((32, n), dtype=J.dtype)
            if i <= vmax_k:
                for o in range(no):
                    j = i + om + o
                    if j < 0 or j > vmax_k1:
                        continue
                    t1, t2 = max(ta, t_first[prof, i, o]), min(tb, t_stop[prof, i, o])
                    dmin = d_min[prof, i, o]
                    dlo, dhi = max(dmin, -s), min(d_max[prof, i, o], ns - 1 - s)
                    if t1 >= t2 or dlo > dhi:
                        continue
                    wt, wt1 = t_w[prof, i, o], t_w1[prof, i, o]
                    l1, l2 = t_lo[prof, i, o], t_lo2[prof, i, o]
                    for d in range(dlo, dhi + 1):
                        row = J[k + 1, j, s + d]
                        buf = jt[d - dmin]
                        for t in range(t1, t2):
                            buf[t - ta] = wt1 * row[t + l1] + wt * row[t + l2]
                    for u in range(nu):
                        if s < s_first[prof, i, o, u] or s >= s_stop[prof, i, o, u]:
                            continue
                        ws, ws1 = s_w[prof, i, o, u], s_w1[prof, i, o, u]
                        cc = cost[prof, i, o, u]
                        a = jt[s_lo[prof, i, o, u] - dmin]
                        b = jt[s_lo2[prof, i, o, u] - dmin]
                        code = o * nu + u
                        for t in range(t1 - ta, t2 - ta):
                            val = cc + ws1 * a[t] + ws * b[t]
                            if val < acc[t]:
                                acc[t] = val
                                arg[t] = code
            for q in range(n):
                t = ta + q
                if acc[q] >= thresh or move_ok[k, t] == 0 or lead_ok[k, i, t] == 0:
                    J[k, i, s, t] = big
                    pol[k, i, s, t] = -1
                else:
                    J[k, i, s, t] = acc[q]
                    pol[k, i, s, t] = arg[q]

    @numba.njit(cache=True)
    def wait(J, pol, k, wc, lo, lo2, w, first, stop, lead_ok, t_from, t_to):
        for t in range(t_to - 1, t_from - 1, -1):
            if lead_ok[k, 0, t] == 0:
                continue
            for s in range(first, stop):
                val = wc + (1 - w) * J[k, 0, s + lo, t + 1] + w * J[k, 0, s + lo2, t + 1]
                if val < J[k, 0, s, t]:
                    J[k, 0, s, t] = val
                    pol[k, 0, s, t] = -2

    def solve(p, start=None, dtype=np.float32):
        from ecotai.kernels.problems import used_profiles
        from ecotai.kernels.reach import full_set, reachable_set, work_items
        from ecotai.kernels.tables import (
            index_weights,
            lead_ok_mask,
            move_ok_mask,
            sentinel_to_inf,
            sweep_tables,
            terminal_values,
        )

        p, _ = used_profiles(p)
        n = p.n_stages
        nv, ns, nt = p.shape
        tb = sweep_tables(p, dtype, nt)
        lead_ok = lead_ok_mask(p)
        band = full_set(p) if start is None else reachable_set(p, *start, lead_ok=lead_ok)
        items = work_items(band.move_lo, band.move_hi, 128)
        move_ok = move_ok_mask(p).astype(np.int32)
        J = np.full((n + 1, nv, ns, nt), tb.big, dtype=dtype)
        term_ok = lead_ok[n] if start is None else lead_ok[n] & band.mask(nt)[n]
        J[n] = np.where(term_ok[:, None, :], terminal_values(p, dtype, tb.big)[:, :, None], tb.big)
        pol = np.full((n, nv, ns, nt), -1, dtype=np.int32)
        li = lead_ok.astype(np.int32)
        feas = tb.s_stop > tb.s_first
        d_min = np.where(feas, tb.s_lo, 2**20).min(axis=3).astype(np.int64)
        d_max = np.where(feas, tb.s_lo2, -(2**20)).max(axis=3).astype(np.int64)
        assert not np.any(feas.any(axis=3) & (d_max - d_min + 1 > 32)), "SoC spread too wide for the peer"
        ds = (p.soc_grid[-1] - p.soc_grid[0]) / (ns - 1)
        wl, wl2, ww, wf, wsp = index_weights(np.array([float(p.wait_dsoc) / ds]), ns)
        i64 = {f: getattr(tb, f).astype(np.int64) for f in ("s_lo", "s_lo2", "s_first", "s_stop", "t_lo",
                                                             "t_lo2", "t_first", "t_stop")}
        tb = dataclasses.replace(tb, **i64)
        s_w1, t_w1 = (1 - tb.s_w).astype(dtype), (1 - tb.t_w).astype(dtype)
        wi, wta, wtb = (a.astype(np.int64) for a in (items.i, items.ta, items.tb))
        for k in range(n - 1, -1, -1):
            w0, nw = int(items.start[k]), int(items.start[k + 1] - items.start[k])
            if nw:
                move(J, pol, k, int(p.stage_profile[k]), int(p.v_max_index[k]), int(p.v_max_index[k + 1]),
                     int(p.offset_min), tb.cost, tb.s_lo, tb.s_lo2, tb.s_w, s_w1, tb.s_first, tb.s_stop,
                     tb.t_lo, tb.t_lo2, tb.t_w, t_w1, tb.t_first, tb.t_stop, d_min, d_max, move_ok, li,
                     dtype(tb.big), dtype(tb.thresh), wi, wta, wtb, w0, nw)
            t_from, t_to = int(band.band_lo[k, 0]), int(band.band_hi[k, 0])
            if np.isfinite(p.wait_cost_at(k)) and t_to > t_from:
                wait(J, pol, k, dtype(min(p.wait_cost_at(k), tb.big)), int(wl[0]), int(wl2[0]), dtype(ww[0]),
                     int(wf[0]), int(wsp[0]), li, t_from, t_to)
        sentinel_to_inf(J, tb.thresh, pol)
        return J, band.states_swept

    return solve


# ------------------------------------------------------------------------------- one impl
def run_impl(impl: str, folder: Path, count: int) -> dict:
    """Solve every captured problem full and reach with one implementation (this process)."""
    from types import SimpleNamespace

    from ecotai.kernels.rollout import rollout

    probs = load_problems(folder)[:count]
    if impl.startswith("taichi"):
        from ecotai.kernels import init_backend, solve_shortterm

        arch = init_backend("cpu" if impl == "taichi-cpu" else "cuda", "f32")

        def solve(p, start):
            sol = solve_shortterm(p, start=start)
            return sol.J, sol.states_swept
    elif impl == "numba":
        import numba

        arch = f"numba-{numba.get_num_threads()}-threads"
        solve = numba_solver()
    else:
        raise SystemExit(f"unknown impl {impl}")
    p0, i0, s0, _ = probs[0]
    for mode_start in (None, (float(p0.v_grid[i0]), s0, 0.0)):  # compile / cache load
        solve(p0, mode_start)
    out = {"impl": impl, "arch": arch, "modes": {}}
    long = [(extend_time_grid(p, 2 * float(p.t_grid[-1])), i0, s0, b) for p, i0, s0, b in probs]
    modes = ("full", "reach", "reach_long")
    ms = {m: [] for m in modes}
    states = {m: [] for m in modes}
    plans = {m: [] for m in modes}
    # modes interleaved per problem: a load change on the shared machine hits all modes alike
    for (p, i0, soc0, _bsg), lp in zip(probs, long, strict=True):
        for mode in modes:
            q = lp[0] if mode == "reach_long" else p
            start = None if mode == "full" else (float(q.v_grid[i0]), soc0, 0.0)
            t0 = time.perf_counter()
            J, n_states = solve(q, start)
            ms[mode].append((time.perf_counter() - t0) * 1e3)
            states[mode].append(n_states)
            plans[mode].append(rollout(q, SimpleNamespace(J=J), float(q.v_grid[i0]), soc0, 0.0))
    for mode in modes:
        out["modes"][mode] = {"horizon_time_s": float(probs[0][0].t_grid[-1]) * (2 if mode == "reach_long" else 1),
                              "median_ms": round(statistics.median(ms[mode]), 2),
                              "p95_ms": round(float(np.percentile(ms[mode], 95)), 2),
                              "states_swept": int(statistics.median(states[mode])),
                              "states_swept_total": int(sum(states[mode]))}
    same = [all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True) for k in PLAN_KEYS)
            for a, b in zip(plans["full"], plans["reach"], strict=True)]
    out["plans_identical"] = bool(all(same))
    out["plans_differing"] = int(len(same) - sum(same))
    out["feasible_plans"] = int(sum(bool(a.feasible[-1]) for a in plans["full"]))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--impls", default="auto", help="comma-separated subset of " + ",".join(IMPLS)
                    + " (auto: taichi-cpu and numba, plus taichi-cuda when a GPU is present)")
    ap.add_argument("--count", type=int, default=50, help="problems to capture and solve")
    ap.add_argument("--one", nargs=2, metavar=("IMPL", "FOLDER"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(run_impl(a.one[0], Path(a.one[1]), a.count)))
        return 0
    if a.impls == "auto":
        from ecotai.kernels.backend import probe

        impls = ["taichi-cpu", "numba"] + (["taichi-cuda"] if probe("cuda") else [])
    else:
        impls = [i.strip() for i in a.impls.split(",") if i.strip()]
    bad = [i for i in impls if i not in IMPLS]
    if bad:
        ap.error(f"unknown impl {bad}")
    folder = capture_dir()
    if len(list(folder.glob("p*.npz"))) < a.count:
        print(f"[mpc_solve] capturing {a.count} problems from a route19 trip ...", file=sys.stderr, flush=True)
        folder = capture(a.count, every=10)
    n = min(a.count, len(list(folder.glob("p*.npz"))))
    info = {"cpu_count": os.cpu_count(), "loadavg_start": os.getloadavg()[0], "folder": str(folder)}
    rows, identical, impl_info = [], True, {}
    for impl in impls:
        print(f"[mpc_solve] {impl} ...", file=sys.stderr, flush=True)
        out = subprocess.run([sys.executable, __file__, "--one", impl, str(folder), "--count", str(n)],
                             capture_output=True, text=True)
        if out.returncode != 0:
            rows.append({"impl": impl, "error": out.stderr.strip().splitlines()[-3:]})
            identical = False
            continue
        r = json.loads(out.stdout.strip().splitlines()[-1])
        identical &= r["plans_identical"]
        impl_info[impl] = {k: r[k] for k in ("arch", "plans_identical", "plans_differing", "feasible_plans")}
        for mode, m in r["modes"].items():
            rows.append({"impl": impl, "mode": "reach" if mode == "reach_long" else mode, **m})
    info["loadavg_end"] = os.getloadavg()[0]
    ratios = {}
    for impl in impls:
        m = {(r["mode"], r["horizon_time_s"]): r for r in rows if r["impl"] == impl and "mode" in r}
        short = min((h for _, h in m), default=None)
        full, reach = m.get(("full", short)), m.get(("reach", short))
        long = m.get(("reach", 2 * short)) if short else None
        if full and reach:
            ratios[impl] = {"states_full_over_reach": round(full["states_swept"] / reach["states_swept"], 2),
                            "median_full_over_reach": round(full["median_ms"] / reach["median_ms"], 2)}
            if long:
                ratios[impl]["median_full_over_reach_2x_grid"] = round(full["median_ms"] / long["median_ms"], 2)
    res = {"problems": n, "plans_identical": bool(identical), "rows": rows, "ratios": ratios,
           "impls": impl_info, "machine": info}
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        for r in rows:
            print(r)
        print(json.dumps({"plans_identical": identical, "ratios": ratios}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
