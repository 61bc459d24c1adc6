"""Taichi long-term sweep: J[k, i, s] over (v, SoC), one kernel launch per stage.

The outermost (parallel) loop runs over the flattened states (i, s) of a
stage; the controls (o, u) are an inner serial loop that reads only
precomputed tables (``tables.sweep_tables``), so per evaluation the kernel
does two loads of J[k+1], one blend and a compare. ndarray arguments: a new
grid shape does not recompile.
"""


import time

import numpy as np

from ecotai.errors import ConfigError

from . import backend
from .problems import MAX_STATES, LongTermProblem, LongTermSolution
from .tables import sentinel_to_inf, sweep_tables, terminal_values

ti = backend.import_taichi()

nd = ti.types.ndarray


@ti.kernel
def _lt_stage(J: nd(ndim=3), pol: nd(ndim=3), k: ti.i32, prof: ti.i32, vmax_k: ti.i32,
              vmax_k1: ti.i32, offset_min: ti.i32, cost: nd(ndim=4), s_lo: nd(ndim=4),
              s_lo2: nd(ndim=4), s_w: nd(ndim=4), s_first: nd(ndim=4), s_stop: nd(ndim=4),
              big: float, thresh: float):
    nv, ns = J.shape[1], J.shape[2]
    no, nu = cost.shape[2], cost.shape[3]
    for i, s in ti.ndrange(nv, ns):
        best = big
        arg = -1
        if i <= vmax_k:
            for o in range(no):
                j = i + offset_min + o
                if j >= 0 and j <= vmax_k1:
                    for u in range(nu):
                        if s >= s_first[prof, i, o, u] and s < s_stop[prof, i, o, u]:
                            w = s_w[prof, i, o, u]
                            val = (cost[prof, i, o, u] + (1.0 - w) * J[k + 1, j, s + s_lo[prof, i, o, u]]
                                   + w * J[k + 1, j, s + s_lo2[prof, i, o, u]])
                            if val < best:
                                best = val
                                arg = o * nu + u
        if best >= thresh:
            best = big
            arg = -1
        J[k, i, s] = best
        pol[k, i, s] = arg


def to_device(a: np.ndarray, on_cpu: bool):
    """A NumPy array as a kernel argument: itself on CPU, a copied ``ti.ndarray`` on a GPU."""
    a = np.ascontiguousarray(a)
    if on_cpu:
        return a
    dt = {np.dtype(np.float32): ti.f32, np.dtype(np.float64): ti.f64,
          np.dtype(np.int32): ti.i32}[a.dtype]
    d = ti.ndarray(dt, a.shape)
    d.from_numpy(a)
    return d


def from_device(a) -> np.ndarray:
    """Back to NumPy (no copy on CPU)."""
    return a if isinstance(a, np.ndarray) else a.to_numpy()


def solve_longterm(problem: LongTermProblem, *, validate: bool = True) -> LongTermSolution:
    """Backward sweep of the long-term problem on the initialised Taichi backend.

    Returns J (N+1, nv, ns) with +inf for infeasible states and the policy
    (N, nv, ns) int32 (o * nu + u, -1 infeasible). Initialises the ``auto``
    backend if ``init_backend`` was not called.
    """
    st = backend.current()
    if validate:
        problem.validate()
    dtype = backend.dtype_of(st)
    t0 = time.perf_counter()
    n = problem.n_stages
    nv, ns = problem.shape
    if (n + 1) * nv * ns > MAX_STATES:
        raise ConfigError("LongTermProblem", "stage_profile/v_grid/soc_grid",
                          f"(N+1) x nv x ns = {(n + 1) * nv * ns} cost-to-go entries", "< 2^31")
    tb = sweep_tables(problem, dtype)
    J = np.full((n + 1, nv, ns), tb.big, dtype=dtype)
    J[n] = terminal_values(problem, dtype, tb.big)
    pol = np.full((n, nv, ns), -1, dtype=np.int32)
    cpu = st.is_cpu
    Jd, pd = to_device(J, cpu), to_device(pol, cpu)
    tabs = [to_device(a, cpu) for a in (tb.cost, tb.s_lo, tb.s_lo2, tb.s_w, tb.s_first, tb.s_stop)]
    prof = np.asarray(problem.stage_profile, dtype=np.int64)
    vmax = np.asarray(problem.v_max_index, dtype=np.int64)
    om = int(problem.offset_min)
    for k in range(n - 1, -1, -1):
        _lt_stage(Jd, pd, k, int(prof[k]), int(vmax[k]), int(vmax[k + 1]), om, *tabs, tb.big, tb.thresh)
    ti.sync()
    J, pol = from_device(Jd), from_device(pd)
    sentinel_to_inf(J, tb.thresh)
    return LongTermSolution(J=J, policy=pol, backend=st.arch, solve_s=time.perf_counter() - t0)
