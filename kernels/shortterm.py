"""Taichi short-term sweep: J[k, i, s, t] over (v, SoC, t), kernels per stage.

Four move kernels, same results:

- ``slab`` (CPU default up to 16 SoC points): a work item is one velocity and a
  time chunk for every SoC point; per offset the SoC rows of J[k+1] are
  interpolated in t once and shared by all (SoC, level) pairs (the rows kernel
  redoes them per SoC point); the wait at v = 0 runs in the same launch.
- ``rows`` (CPU default): like ``chunk`` below, but per offset o it first
  interpolates in t the few SoC rows s + d that the BSG levels reach (a local
  buffer of 8 rows x 128 times, or 16 x 64 for wider spreads), so the
  per-level inner loop reads two local values; falls back to ``chunk`` when
  the SoC changes spread wider still.
- ``chunk`` (CPU): the parallel loop runs over work items (i, s, t-chunk); inside, the loops are o -> u -> t with everything that does not
  depend on t (next velocity, cost, SoC index and weight, time shift) hoisted
  out of the innermost loop, which streams over contiguous t of J[k+1] into
  local accumulators (registers/stack, so LLVM vectorizes it).
- ``point`` (GPU): one thread per state (i, s, t), best value in registers.

The work items come from per-stage work lists (``reach.work_items``): every
(i, t) of the grid for a full sweep, only the reachable time bands when
solved from a start state (``reach.reachable_set``). Windows and the lead gap
mask apply per state after the min over controls.
Waiting at v = 0 then runs backward in t within the boundary (one serial
kernel on CPU, one parallel-over-SoC launch per time step on a GPU).
"""


import math
import time

import numpy as np

from ecotai.errors import ConfigError

from . import backend
from .longterm import from_device, to_device
from .problems import (
    MAX_STATES,
    POLICY_INFEASIBLE,
    ShortTermProblem,
    ShortTermSolution,
    used_profiles,
)
from .reach import full_set, reachable_set, work_items
from .tables import (
    index_weights,
    lead_ok_mask,
    move_ok_mask,
    sentinel_to_inf,
    sweep_tables,
    terminal_values,
)

ti = backend.import_taichi()

nd = ti.types.ndarray
KERNELS = ("auto", "slab", "rows", "chunk", "point")


#: Capacity of the chunk kernel's local accumulators (time points per work item).
TB = 256


@ti.kernel
def _move_chunk(J: nd(ndim=2), pol: nd(ndim=2), nv: ti.i32, ns: ti.i32, k: ti.i32, prof: ti.i32, vmax_k: ti.i32,
                vmax_k1: ti.i32, offset_min: ti.i32, cost: nd(ndim=4), s_lo: nd(ndim=4),
                s_lo2: nd(ndim=4), s_w: nd(ndim=4), s_first: nd(ndim=4), s_stop: nd(ndim=4),
                t_lo: nd(ndim=3), t_lo2: nd(ndim=3), t_w: nd(ndim=3), t_first: nd(ndim=3),
                t_stop: nd(ndim=3), move_ok: nd(ndim=2), lead_ok: nd(ndim=3), big: float,
                thresh: float, wi: nd(ndim=1), wta: nd(ndim=1), wtb: nd(ndim=1), w0: ti.i32, nw: ti.i32):
    no, nu = cost.shape[2], cost.shape[3]
    for item in range(nw * ns):
        w = item // ns
        s = item - w * ns
        i = wi[w0 + w]
        ta = wta[w0 + w]
        tb = wtb[w0 + w]
        # Local accumulators: no stores to ndarrays in the hot loop, so LLVM keeps the
        # array pointers in registers and vectorizes the contiguous t loop.
        acc = ti.Vector([big] * TB)
        arg = ti.Vector([-1] * TB, dt=ti.i32)
        tmp = ti.Vector([0.0] * TB)
        if i <= vmax_k:
            for o in range(no):
                j = i + offset_min + o
                if j >= 0 and j <= vmax_k1:
                    t1 = ti.max(ta, t_first[prof, i, o])
                    t2 = ti.min(tb, t_stop[prof, i, o])
                    if t1 < t2:
                        wt = t_w[prof, i, o]
                        b1 = ta + t_lo[prof, i, o]
                        b2 = ta + t_lo2[prof, i, o]
                        for u in range(nu):
                            if s >= s_first[prof, i, o, u] and s < s_stop[prof, i, o, u]:
                                ws = s_w[prof, i, o, u]
                                r1 = s + s_lo[prof, i, o, u]
                                r2 = s + s_lo2[prof, i, o, u]
                                cc = cost[prof, i, o, u]
                                row1 = ((k + 1) * nv + j) * ns + r1
                                row2 = ((k + 1) * nv + j) * ns + r2
                                w00 = (1.0 - ws) * (1.0 - wt)
                                w01 = (1.0 - ws) * wt
                                w10 = ws * (1.0 - wt)
                                w11 = ws * wt
                                code = o * nu + u
                                # Loop over the accumulator index q (t = ta + q) so that both the
                                # local and the J accesses are affine in the loop variable.
                                for q in range(t1 - ta, t2 - ta):
                                    tmp[q] = cc + w00 * J[row1, b1 + q] + w01 * J[row1, b2 + q]
                                for q in range(t1 - ta, t2 - ta):
                                    val = tmp[q] + w10 * J[row2, b1 + q] + w11 * J[row2, b2 + q]
                                    better = val < acc[q]
                                    acc[q] = ti.select(better, val, acc[q])
                                    arg[q] = ti.select(better, code, arg[q])
        row = (k * nv + i) * ns + s
        for t in range(ta, tb):
            q = t - ta
            if acc[q] >= thresh or move_ok[k, t] == 0 or lead_ok[k, i, t] == 0:
                J[row, t] = big
                pol[row, t] = -1
            else:
                J[row, t] = acc[q]
                pol[row, t] = arg[q]


#: Variants of the rows kernel: (time points per work item, most SoC rows interpolated per
#: offset); the first whose row count covers the problem's SoC spread is used (the local
#: buffer holds tr * rmax values). Real MPC problems reach 12 rows at a few (i, o): with
#: only (128, 8) they fell back to the slower chunk kernel.
ROWS_VARIANTS = ((128, 8), (64, 16))
#: Largest SoC spread the rows kernel handles.
RMAX = ROWS_VARIANTS[-1][1]
_rows_cache: dict = {}


def _rows_kernel(tr: int, rmax: int):
    """The rows kernel compiled for local buffers of tr time points x rmax SoC rows."""
    if (tr, rmax) in _rows_cache:
        return _rows_cache[(tr, rmax)]

    @ti.kernel
    def _move_rows(J: nd(ndim=2), pol: nd(ndim=2), nv: ti.i32, ns: ti.i32, k: ti.i32, prof: ti.i32,
                   vmax_k: ti.i32, vmax_k1: ti.i32, offset_min: ti.i32, cost: nd(ndim=4),
                   s_lo: nd(ndim=4), s_lo2: nd(ndim=4), s_w: nd(ndim=4), s_first: nd(ndim=4),
                   s_stop: nd(ndim=4), t_lo: nd(ndim=3), t_lo2: nd(ndim=3), t_w: nd(ndim=3),
                   t_first: nd(ndim=3), t_stop: nd(ndim=3), d_min: nd(ndim=3), d_max: nd(ndim=3),
                   move_ok: nd(ndim=2), lead_ok: nd(ndim=3), big: float, thresh: float, wi: nd(ndim=1),
                   wta: nd(ndim=1), wtb: nd(ndim=1), w0: ti.i32, nw: ti.i32, wait_cost: float,
                   wlo: ti.i32, wlo2: ti.i32, ww: float, wfirst: ti.i32, wstop: ti.i32, t_from: ti.i32,
                   t_to: ti.i32):
        no, nu = cost.shape[2], cost.shape[3]
        for item in range(nw * ns):
            w = item // ns
            s = item - w * ns
            i = wi[w0 + w]
            ta = wta[w0 + w]
            tb = wtb[w0 + w]
            acc = ti.Vector([big] * tr)
            arg = ti.Vector([-1] * tr, dt=ti.i32)
            jt = ti.Vector([0.0] * (tr * rmax))
            if i <= vmax_k:
                for o in range(no):
                    j = i + offset_min + o
                    if j >= 0 and j <= vmax_k1:
                        q1 = ti.max(ta, t_first[prof, i, o]) - ta
                        q2 = ti.min(tb, t_stop[prof, i, o]) - ta
                        dmin = d_min[prof, i, o]
                        dlo = ti.max(dmin, -s)
                        dhi = ti.min(d_max[prof, i, o], ns - 1 - s)
                        if q1 < q2 and dlo <= dhi:
                            # Time interpolation of the SoC rows s + d that the BSG levels reach,
                            # once per offset instead of once per (offset, level).
                            wt = t_w[prof, i, o]
                            b1 = ta + t_lo[prof, i, o]
                            b2 = ta + t_lo2[prof, i, o]
                            rowbase = ((k + 1) * nv + j) * ns + s
                            for d in range(dlo, dhi + 1):
                                off = (d - dmin) * tr
                                for q in range(q1, q2):
                                    jt[off + q] = (1.0 - wt) * J[rowbase + d, b1 + q] + wt * J[rowbase + d, b2 + q]
                            for u in range(nu):
                                if s >= s_first[prof, i, o, u] and s < s_stop[prof, i, o, u]:
                                    ws = s_w[prof, i, o, u]
                                    o1 = (s_lo[prof, i, o, u] - dmin) * tr
                                    o2 = (s_lo2[prof, i, o, u] - dmin) * tr
                                    cc = cost[prof, i, o, u]
                                    code = o * nu + u
                                    for q in range(q1, q2):
                                        val = cc + (1.0 - ws) * jt[o1 + q] + ws * jt[o2 + q]
                                        better = val < acc[q]
                                        acc[q] = ti.select(better, val, acc[q])
                                        arg[q] = ti.select(better, code, arg[q])
            row = (k * nv + i) * ns + s
            for t in range(ta, tb):
                q = t - ta
                if acc[q] >= thresh or move_ok[k, t] == 0 or lead_ok[k, i, t] == 0:
                    J[row, t] = big
                    pol[row, t] = -1
                else:
                    J[row, t] = acc[q]
                    pol[row, t] = arg[q]
        # Waiting at v = 0 (as _wait_serial), in the same launch: t_to <= t_from skips it.
        base = k * nv * ns
        ti.loop_config(serialize=True)
        for it in range(t_to - t_from):
            t = t_to - 1 - it
            if lead_ok[k, 0, t] != 0:
                for s in range(wfirst, wstop):
                    val = wait_cost + (1.0 - ww) * J[base + s + wlo, t + 1] + ww * J[base + s + wlo2, t + 1]
                    if val < J[base + s, t]:
                        J[base + s, t] = val
                        pol[base + s, t] = -2

    _rows_cache[(tr, rmax)] = _move_rows
    return _move_rows


#: Slab kernel: time points per work item and most SoC points (its local buffers hold
#: SLAB_NS x SLAB_T values each).
SLAB_T, SLAB_NS = 64, 16


@ti.kernel
def _move_slab(J: nd(ndim=2), pol: nd(ndim=2), nv: ti.i32, ns: ti.i32, k: ti.i32, prof: ti.i32,
               vmax_k: ti.i32, vmax_k1: ti.i32, offset_min: ti.i32, cw: nd(ndim=5), si: nd(ndim=5),
               t_w: nd(ndim=3), tint: nd(ndim=4), move_ok: nd(ndim=2), lead_ok: nd(ndim=3),
               big: float, thresh: float, work: nd(ndim=2), w0: ti.i32, nw: ti.i32, wait_cost: float,
               wlo: ti.i32, wlo2: ti.i32, ww: float, wfirst: ti.i32, wstop: ti.i32, t_from: ti.i32,
               t_to: ti.i32):
    # One work item = one velocity i and a time chunk for *every* SoC s: per offset o the
    # ns SoC rows of J[k+1, j] are interpolated in t once and shared by all (s, u); the
    # same arithmetic per (s, t) as the rows kernel (bit-identical results). The tables
    # come stacked (fewer ndarray arguments: each costs host time per launch):
    # cw = (cost, s_w), si = (s_lo, s_lo2, s_first, s_stop), tint = (t_lo, t_lo2, t_first,
    # t_stop), work = (i, ta, tb).
    no, nu = cw.shape[3], cw.shape[4]
    for w in range(nw):
        i = work[0, w0 + w]
        ta = work[1, w0 + w]
        tb = work[2, w0 + w]
        acc = ti.Vector([big] * (SLAB_NS * SLAB_T))
        arg = ti.Vector([-1] * (SLAB_NS * SLAB_T), dt=ti.i32)
        jt = ti.Vector([0.0] * (SLAB_NS * SLAB_T))
        if i <= vmax_k:
            for o in range(no):
                j = i + offset_min + o
                if j >= 0 and j <= vmax_k1:
                    q1 = ti.max(ta, tint[2, prof, i, o]) - ta
                    q2 = ti.min(tb, tint[3, prof, i, o]) - ta
                    if q1 < q2:
                        wt = t_w[prof, i, o]
                        b1 = ta + tint[0, prof, i, o]
                        b2 = ta + tint[1, prof, i, o]
                        rowbase = ((k + 1) * nv + j) * ns
                        for r in range(ns):
                            off = r * SLAB_T
                            for q in range(q1, q2):
                                jt[off + q] = (1.0 - wt) * J[rowbase + r, b1 + q] + wt * J[rowbase + r, b2 + q]
                        for s in range(ns):
                            sa = s * SLAB_T
                            for u in range(nu):
                                if s >= si[2, prof, i, o, u] and s < si[3, prof, i, o, u]:
                                    ws = cw[1, prof, i, o, u]
                                    o1 = (s + si[0, prof, i, o, u]) * SLAB_T
                                    o2 = (s + si[1, prof, i, o, u]) * SLAB_T
                                    cc = cw[0, prof, i, o, u]
                                    code = o * nu + u
                                    for q in range(q1, q2):
                                        val = cc + (1.0 - ws) * jt[o1 + q] + ws * jt[o2 + q]
                                        better = val < acc[sa + q]
                                        acc[sa + q] = ti.select(better, val, acc[sa + q])
                                        arg[sa + q] = ti.select(better, code, arg[sa + q])
        for s in range(ns):
            row = (k * nv + i) * ns + s
            sa = s * SLAB_T
            for t in range(ta, tb):
                q = sa + t - ta
                if acc[q] >= thresh or move_ok[k, t] == 0 or lead_ok[k, i, t] == 0:
                    J[row, t] = big
                    pol[row, t] = -1
                else:
                    J[row, t] = acc[q]
                    pol[row, t] = arg[q]
    # Waiting at v = 0 (as _wait_serial), in the same launch: t_to <= t_from skips it.
    base = k * nv * ns
    ti.loop_config(serialize=True)
    for it in range(t_to - t_from):
        t = t_to - 1 - it
        if lead_ok[k, 0, t] != 0:
            for s in range(wfirst, wstop):
                val = wait_cost + (1.0 - ww) * J[base + s + wlo, t + 1] + ww * J[base + s + wlo2, t + 1]
                if val < J[base + s, t]:
                    J[base + s, t] = val
                    pol[base + s, t] = -2


@ti.kernel
def _move_point(J: nd(ndim=2), pol: nd(ndim=2), nv: ti.i32, ns: ti.i32, k: ti.i32, prof: ti.i32,
                vmax_k: ti.i32, vmax_k1: ti.i32, offset_min: ti.i32, cost: nd(ndim=4),
                s_lo: nd(ndim=4), s_lo2: nd(ndim=4), s_w: nd(ndim=4), s_first: nd(ndim=4),
                s_stop: nd(ndim=4), t_lo: nd(ndim=3), t_lo2: nd(ndim=3), t_w: nd(ndim=3),
                t_first: nd(ndim=3), t_stop: nd(ndim=3), move_ok: nd(ndim=2), lead_ok: nd(ndim=3),
                big: float, thresh: float, wi: nd(ndim=1), wta: nd(ndim=1), wtb: nd(ndim=1), w0: ti.i32,
                nw: ti.i32):
    no, nu = cost.shape[2], cost.shape[3]
    # s outermost, then the work items (i, t): neighbouring threads read neighbouring t
    for item in range(nw * ns):
        s = item // nw
        w = item - s * nw
        i = wi[w0 + w]
        t = wta[w0 + w]
        best = big
        arg = -1
        if i <= vmax_k and move_ok[k, t] != 0 and lead_ok[k, i, t] != 0:
            for o in range(no):
                j = i + offset_min + o
                if j >= 0 and j <= vmax_k1 and t >= t_first[prof, i, o] and t < t_stop[prof, i, o]:
                    wt = t_w[prof, i, o]
                    q1 = t + t_lo[prof, i, o]
                    q2 = t + t_lo2[prof, i, o]
                    base = ((k + 1) * nv + j) * ns + s
                    for u in range(nu):
                        if s >= s_first[prof, i, o, u] and s < s_stop[prof, i, o, u]:
                            ws = s_w[prof, i, o, u]
                            r1 = base + s_lo[prof, i, o, u]
                            r2 = base + s_lo2[prof, i, o, u]
                            val = cost[prof, i, o, u] + (1.0 - ws) * (
                                (1.0 - wt) * J[r1, q1] + wt * J[r1, q2]) + ws * (
                                (1.0 - wt) * J[r2, q1] + wt * J[r2, q2])
                            if val < best:
                                best = val
                                arg = o * nu + u
        if best >= thresh:
            best = big
            arg = -1
        row = (k * nv + i) * ns + s
        J[row, t] = best
        pol[row, t] = arg


@ti.kernel
def _wait_serial(J: nd(ndim=2), pol: nd(ndim=2), nv: ti.i32, ns: ti.i32, k: ti.i32, wait_cost: float,
                 lo: ti.i32, lo2: ti.i32, w: float, first: ti.i32, stop: ti.i32, lead_ok: nd(ndim=3),
                 t_from: ti.i32, t_to: ti.i32):
    base = k * nv * ns
    ti.loop_config(serialize=True)
    for it in range(t_to - t_from):
        t = t_to - 1 - it
        if lead_ok[k, 0, t] != 0:
            for s in range(first, stop):
                val = wait_cost + (1.0 - w) * J[base + s + lo, t + 1] + w * J[base + s + lo2, t + 1]
                if val < J[base + s, t]:
                    J[base + s, t] = val
                    pol[base + s, t] = -2


@ti.kernel
def _wait_step(J: nd(ndim=2), pol: nd(ndim=2), nv: ti.i32, ns: ti.i32, k: ti.i32, wait_cost: float,
               lo: ti.i32, lo2: ti.i32, w: float, first: ti.i32, stop: ti.i32, t: ti.i32):
    base = k * nv * ns
    for s in range(first, stop):
        val = wait_cost + (1.0 - w) * J[base + s + lo, t + 1] + w * J[base + s + lo2, t + 1]
        if val < J[base + s, t]:
            J[base + s, t] = val
            pol[base + s, t] = -2


def solve_shortterm(problem: ShortTermProblem, *, kernel: str = "auto", t_chunk: int | None = None,
                    wait_kernel: str = "auto", validate: bool = True,
                    start: tuple[float, float, float] | None = None) -> ShortTermSolution:
    """Backward sweep of the short-term problem on the initialised Taichi backend.

    kernel: ``auto`` (slab on CPU up to 16 SoC points, else rows; point on a GPU), ``slab``,
    ``rows``, ``chunk`` or ``point``;
    ``t_chunk``: time points per work item of the rows/chunk kernels (None: balanced
    chunks of at most 128 / 256);
    ``wait_kernel``: ``auto`` (serial on CPU, steps on a GPU), ``serial`` (one
    kernel, serial backward in t) or ``steps`` (one parallel launch per time step); slab
    always waits serially inside its own launch;
    ``start = (v0_mps, soc0, t0_s)``: sweep only the nodes reachable from that start
    (``ecotai.kernels.reach``; J is exact there and +inf elsewhere, the solution carries
    the ``ReachSet``); None sweeps every node. Returns J (N+1, nv, ns, nt) with +inf for
    infeasible and the policy (N, nv, ns, nt) int32 (o * nu + u, -1 infeasible, -2 wait).
    """
    if kernel not in KERNELS:
        raise ConfigError("solve_shortterm", "kernel", f"unknown kernel {kernel!r}", " | ".join(KERNELS))
    if t_chunk is not None and not 1 <= int(t_chunk) <= TB:
        raise ConfigError("solve_shortterm", "t_chunk", f"{t_chunk} is out of range", f"1..{TB}")
    if wait_kernel not in ("auto", "serial", "steps"):
        raise ConfigError("solve_shortterm", "wait_kernel", f"unknown {wait_kernel!r}", "auto | serial | steps")
    st = backend.current()
    if validate:
        problem.validate()
    dtype = backend.dtype_of(st)
    t0 = time.perf_counter()
    n = problem.n_stages
    nv, ns, nt = problem.shape
    if (n + 1) * nv * ns * nt > MAX_STATES:
        raise ConfigError("ShortTermProblem", "stage_profile/v_grid/soc_grid/t_grid",
                          f"(N+1) x nv x ns x nt = {(n + 1) * nv * ns * nt} cost-to-go entries",
                          "< 2^31 for the Taichi kernels (fewer stages or a coarser grid)")
    cpu = st.is_cpu
    if kernel == "auto":
        kernel = ("slab" if ns <= SLAB_NS else "rows") if cpu else "point"
    if kernel == "slab" and ns > SLAB_NS:
        raise ConfigError("solve_shortterm", "kernel", f"slab needs at most {SLAB_NS} SoC points, got {ns}",
                          "rows | chunk | point")
    problem, _ = used_profiles(problem)  # derived tables for the stages' profiles only
    tb = sweep_tables(problem, dtype, nt)
    lead_ok = lead_ok_mask(problem)
    reach = None if start is None else reachable_set(problem, *start, lead_ok=lead_ok)
    band = full_set(problem) if reach is None else reach
    move_ok = move_ok_mask(problem).astype(np.int32)
    J = np.full((n + 1, nv, ns, nt), tb.big, dtype=dtype)
    term_ok = lead_ok[n] if reach is None else lead_ok[n] & reach.mask(nt)[n]
    J[n] = np.where(term_ok[:, None, :], terminal_values(problem, dtype, tb.big)[:, :, None], tb.big)
    pol = np.full((n, nv, ns, nt), POLICY_INFEASIBLE, dtype=np.int32)
    # All short-term kernels index 2-D (row, t) arrays, row = (k * nv + i) * ns + s: the
    # innermost index is then row * nt + t, which LLVM recognises as contiguous (4-D i32
    # index arithmetic blocks vectorization of the chunk kernel's t loop).
    Jd, pd = to_device(J.reshape(-1, nt), cpu), to_device(pol.reshape(-1, nt), cpu)
    tabs = [to_device(a, cpu) for a in (tb.cost, tb.s_lo, tb.s_lo2, tb.s_w, tb.s_first, tb.s_stop,
                                        tb.t_lo, tb.t_lo2, tb.t_w, tb.t_first, tb.t_stop)]
    mo, lo_d = to_device(move_ok, cpu), to_device(lead_ok.astype(np.int32), cpu)
    if kernel == "rows":
        feas = tb.s_stop > tb.s_first
        d_min = np.where(feas, tb.s_lo, 2**20).min(axis=3).astype(np.int32)
        d_max = np.where(feas, tb.s_lo2, -(2**20)).max(axis=3).astype(np.int32)
        spread = int(np.where(feas.any(axis=3), d_max - d_min + 1, 0).max(initial=0))
        variant = next((v for v in ROWS_VARIANTS if spread <= v[1]), None)
        if variant is None:
            kernel = "chunk"  # SoC changes spread over more rows than the local buffers hold
        else:
            tabs += [to_device(d_min, cpu), to_device(d_max, cpu)]
    if kernel == "point":
        items = work_items(band.move_lo, band.move_hi, 1)
    else:
        cap = variant[0] if kernel == "rows" else (SLAB_T if kernel == "slab" else TB)
        items = work_items(band.move_lo, band.move_hi, cap,
                           None if t_chunk is None else min(int(t_chunk), cap))
    if kernel == "slab":
        stacked = [to_device(np.stack([tb.cost, tb.s_w]), cpu),
                   to_device(np.stack([tb.s_lo, tb.s_lo2, tb.s_first, tb.s_stop]), cpu), tabs[8],
                   to_device(np.stack([tb.t_lo, tb.t_lo2, tb.t_first, tb.t_stop]), cpu)]
        work = (to_device(np.stack([items.i, items.ta, items.tb]), cpu),)
    else:
        stacked = tabs
        work = tuple(to_device(a, cpu) for a in (items.i, items.ta, items.tb))
    move = (_rows_kernel(*variant) if kernel == "rows"
            else {"slab": _move_slab, "chunk": _move_chunk, "point": _move_point}[kernel])
    prof = np.asarray(problem.stage_profile, dtype=np.int64)
    vmax = np.asarray(problem.v_max_index, dtype=np.int64)
    om = int(problem.offset_min)
    soc = np.asarray(problem.soc_grid, dtype=np.float64)
    wl, wl2, ww, wf, wsp = index_weights(np.array([float(problem.wait_dsoc) / ((soc[-1] - soc[0]) / (ns - 1))]), ns)
    wrest = (int(wl[0]), int(wl2[0]), float(ww[0]), int(wf[0]), int(wsp[0]))
    serial_wait = wait_kernel == "serial" or (wait_kernel == "auto" and cpu)
    # rows (with a serial wait) and slab (always) run the wait at v = 0 in the move's launch
    fused = kernel == "slab" or (kernel == "rows" and serial_wait)
    for k in range(n - 1, -1, -1):
        w0, nw = int(items.start[k]), int(items.start[k + 1] - items.start[k])
        t_from, t_to = int(band.band_lo[k, 0]), int(band.band_hi[k, 0])
        wc = problem.wait_cost_at(k)
        wargs = (min(wc, tb.big), *wrest)
        waits = math.isfinite(wc) and nt > 1 and t_to > t_from
        if fused:
            if nw > 0 or waits:
                move(Jd, pd, nv, ns, k, int(prof[k]), int(vmax[k]), int(vmax[k + 1]), om, *stacked, mo, lo_d,
                     tb.big, tb.thresh, *work, w0, nw, *wargs, t_from, t_to if waits else t_from)
            continue
        if nw > 0:
            move(Jd, pd, nv, ns, k, int(prof[k]), int(vmax[k]), int(vmax[k + 1]), om, *stacked, mo, lo_d,
                 tb.big, tb.thresh, *work, w0, nw)
        if waits:
            if serial_wait:
                _wait_serial(Jd, pd, nv, ns, k, *wargs, lo_d, t_from, t_to)
            else:
                for t in range(t_to - 1, t_from - 1, -1):
                    if lead_ok[k, 0, t]:
                        _wait_step(Jd, pd, nv, ns, k, *wargs, t)
    ti.sync()
    J = from_device(Jd).reshape(n + 1, nv, ns, nt)
    pol = from_device(pd).reshape(n, nv, ns, nt)
    sentinel_to_inf(J, tb.thresh, pol, POLICY_INFEASIBLE)
    return ShortTermSolution(J=J, policy=pol, backend=st.arch, solve_s=time.perf_counter() - t0, reach=reach)
