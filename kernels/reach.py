"""Forward reachability of the short-term problem from one start state (NumPy, host side).

From a measured start (v0, soc0, t0) only a thin band of arrival times is
reachable at each boundary and velocity. ``reachable_set`` propagates, per
(boundary k, velocity i), the time-index band [lo, hi] of every grid node
that the backward sweep's interpolation can read on the way from the start:
the start's neighbour nodes, then per feasible move (i, o) the band shifted by
the move's time (``lo + t_lo``, ``hi + t_lo2``: the floor and ceil nodes of
the shifted times), hulled over all sources of a target velocity, plus the
nodes a wait at v = 0 reads one step later (while the gap constraint holds).

Why bands (intervals) make the sweep exact: J at a node depends only on the
nodes its controls read, so a set closed under "read by" is swept exactly.
A continuous state between band nodes (the rollouts carry SoC and time
off-grid) reads nodes between its neighbours' reads, which the hull covers.
Pruning: a node where the gap constraint fails, or farther than one grid step
from every signal window, has no move (+inf), so nothing downstream is read
from it (a continuous state inside a window between two nodes has both within
one step). At boundary 0 nothing is pruned, so the rollouts' first moves read
exactly what the full sweep gives them even from an infeasible start. SoC is
not banded: the BSG levels spread it over the whole SoC grid within a few
stages of a 10 m grid.

Outputs: ``ReachSet`` with the move bands (the nodes the move kernels
evaluate, per k < N) and the node bands (every node read, per k <= N);
``work_items`` turns bands into the compact per-stage work lists the Taichi
kernels loop over.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ecotai.errors import ConfigError

from .problems import ShortTermProblem
from .tables import index_weights, lead_ok_mask, move_ok_mask, node_weights

#: Band sentinel of an empty (k, i) row: lo = EMPTY_LO > hi = -1.
EMPTY_LO = 2**30


@dataclass(frozen=True, eq=False)
class ReachSet:
    """Time-index bands per (boundary, velocity) reachable from one start state.

    Bands are inclusive index ranges on ``t_grid``; an empty row has ``lo > hi``.
    """

    band_lo: np.ndarray
    """First time index of a node read at (k, i), shape (N+1, nv), int32."""
    band_hi: np.ndarray
    """Last time index of a node read at (k, i), shape (N+1, nv), int32 (-1: empty)."""
    move_lo: np.ndarray
    """First time index the move kernels evaluate at (k, i), shape (N, nv), int32."""
    move_hi: np.ndarray
    """Last time index the move kernels evaluate at (k, i), shape (N, nv), int32 (-1: empty)."""
    ns: int
    """SoC grid size (every SoC node of a reached (k, i, t) is swept)."""
    full: bool = False
    """True for the whole grid (the full sweep's "reach set")."""

    @property
    def terminal_reachable(self) -> bool:
        """Whether any node of the last boundary is reachable (else the problem is infeasible)."""
        return bool(np.any(self.band_hi[-1] >= self.band_lo[-1]))

    @property
    def states_swept(self) -> int:
        """(i, s, t) states whose controls the move kernels evaluate (the cheap one-step wait
        recursion at v = 0 not counted)."""
        return int(self.ns * np.maximum(self.move_hi.astype(np.int64) - self.move_lo + 1, 0).sum())

    def mask(self, nt: int) -> np.ndarray:
        """Node mask of the bands, shape (N+1, nv, nt), bool."""
        t = np.arange(nt)
        return (t >= self.band_lo[..., None]) & (t <= self.band_hi[..., None])


def full_set(problem: ShortTermProblem) -> ReachSet:
    """The whole grid as a ``ReachSet`` (the full sweep: every (k, i, s, t))."""
    n = problem.n_stages
    nv, ns, nt = problem.shape
    lo = np.zeros((n + 1, nv), np.int32)
    hi = np.full((n + 1, nv), nt - 1, np.int32)
    return ReachSet(band_lo=lo, band_hi=hi, move_lo=lo[:n].copy(), move_hi=hi[:n].copy(), ns=ns, full=True)


def check_start(problem: ShortTermProblem, v0_mps: float, soc0: float, t0_s: float) -> None:
    """Raise ``ConfigError`` naming the argument when the start lies outside the grids."""
    v, sg, tg = (np.asarray(g, np.float64) for g in (problem.v_grid, problem.soc_grid, problem.t_grid))
    for name, val, lo, hi in (("v0_mps", v0_mps, v[0], v[-1]), ("soc0", soc0, sg[0], sg[-1]),
                              ("t0_s", t0_s, tg[0], tg[-1])):
        try:
            x = float(val)
        except (TypeError, ValueError):
            raise ConfigError("reachable_set", name, f"must be a number, got {val!r}") from None
        if not (lo - 1e-9 <= x <= hi + 1e-9):
            raise ConfigError("reachable_set", name, f"{val} is outside the grid", f"{lo:g}..{hi:g}")


def _first_last(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and last True index per row of a (rows, nt) mask; (EMPTY_LO, -1) for none."""
    any_ = mask.any(axis=1)
    nt = mask.shape[1]
    first = np.where(any_, np.argmax(mask, axis=1), EMPTY_LO)
    last = np.where(any_, nt - 1 - np.argmax(mask[:, ::-1], axis=1), -1)
    return first.astype(np.int64), last.astype(np.int64)


def near_window_mask(problem: ShortTermProblem) -> np.ndarray:
    """Whether a move out of boundary k is allowed within one grid step of t, shape (N, nt)."""
    t = np.asarray(problem.t_grid, np.float64)
    dtg = (t[-1] - t[0]) / (t.size - 1)
    ws = np.asarray(problem.window_start, np.float64)[: problem.n_stages, :, None]
    we = np.asarray(problem.window_end, np.float64)[: problem.n_stages, :, None]
    return np.any((ws <= t + dtg * (1 + 1e-9)) & (we >= t - dtg * (1 + 1e-9)), axis=1)


def reachable_set(problem: ShortTermProblem, v0_mps: float, soc0: float, t0_s: float = 0.0,
                  lead_ok: np.ndarray | None = None) -> ReachSet:
    """Bands of the nodes the sweep can read from the start (v0_mps, soc0, t0_s).

    A start outside the grids raises ``ConfigError`` naming ``v0_mps``, ``soc0`` or
    ``t0_s``. ``lead_ok``: the gap mask of ``tables.lead_ok_mask`` if already computed.
    """
    check_start(problem, v0_mps, soc0, t0_s)
    n = problem.n_stages
    nv, ns, nt = problem.shape
    v = np.asarray(problem.v_grid, np.float64)
    tg = np.asarray(problem.t_grid, np.float64)
    i_lo, i_hi, _, _ = node_weights(np.array((float(v0_mps) - v[0]) / ((v[-1] - v[0]) / (nv - 1))), nv)
    t_lo0, t_hi0, _, _ = node_weights(np.array((float(t0_s) - tg[0]) / ((tg[-1] - tg[0]) / (nt - 1))), nt)
    if lead_ok is None:
        lead_ok = lead_ok_mask(problem)
    near = near_window_mask(problem)
    dtg = (tg[-1] - tg[0]) / (nt - 1)
    dt = np.asarray(problem.stage_dt, np.float64)
    cost = np.asarray(problem.stage_cost, np.float64)
    movable = np.isfinite(dt) & (dt >= 0) & np.isfinite(cost).any(axis=3)  # (P, nv, no)
    sh_lo, sh_hi, _, _, _ = index_weights(np.where(movable, dt / dtg, np.nan), nt)
    sh_lo, sh_hi = sh_lo.astype(np.int64), sh_hi.astype(np.int64)
    no = cost.shape[2]
    om = int(problem.offset_min)
    vmax = np.asarray(problem.v_max_index, np.int64)
    prof = np.asarray(problem.stage_profile, np.int64)
    wait = np.isfinite(np.broadcast_to(np.asarray(problem.wait_cost, float), (n + 1,))) & (nt > 1)  # per boundary
    lo = np.full((n + 1, nv), EMPTY_LO, np.int64)
    hi = np.full((n + 1, nv), -1, np.int64)
    lo[0, int(i_lo):int(i_hi) + 1] = int(t_lo0)
    hi[0, int(i_lo):int(i_hi) + 1] = int(t_hi0)
    mlo = np.full((n, nv), EMPTY_LO, np.int64)
    mhi = np.full((n, nv), -1, np.int64)
    tix = np.arange(nt)
    i_all = np.arange(nv)
    j = i_all[:, None] + om + np.arange(no)[None, :]  # (nv, no)
    for k in range(n):
        lok = np.ones((nv, nt), bool) if k == 0 else lead_ok[k]
        if wait[k] and hi[k, 0] >= lo[k, 0]:
            # waiting at v = 0 reads one step later from every node where the gap holds
            h = int(hi[k, 0])
            if k == 0 or lok[0, h]:
                blocked = np.nonzero(~lok[0, h + 1:])[0]
                hi[k, 0] = nt - 1 if blocked.size == 0 else h + 1 + int(blocked[0])
        inband = (tix >= lo[k][:, None]) & (tix <= hi[k][:, None])
        src = inband if k == 0 else inband & lok & near[k][None, :]
        src &= (i_all <= vmax[k])[:, None]
        s_lo, s_hi = _first_last(src)
        mlo[k], mhi[k] = s_lo, s_hi
        p = int(prof[k])
        ok = movable[p] & (j >= 0) & (j <= vmax[k + 1]) & (s_hi >= s_lo)[:, None]
        a = np.maximum(s_lo[:, None] + sh_lo[p], 0)
        b = np.minimum(s_hi[:, None] + sh_hi[p], nt - 1)
        ok &= a <= b
        if ok.any():
            np.minimum.at(lo[k + 1], j[ok], a[ok])
            np.maximum.at(hi[k + 1], j[ok], b[ok])
    # Latest time index from which the last boundary can still be reached (backward): later
    # nodes are +inf in the full sweep too, so the move kernels skip them.
    late = _latest(problem, lead_ok, movable, sh_hi, j, vmax, prof)
    mhi = np.minimum(mhi, late[:n])
    hi[:n, 0] = np.where(hi[:n, 0] >= lo[:n, 0], np.minimum(hi[:n, 0], np.maximum(late[:n, 0], lo[:n, 0])),
                         hi[:n, 0])
    empty = lo > hi
    lo[empty], hi[empty] = EMPTY_LO, -1
    empty = mlo > mhi
    mlo[empty], mhi[empty] = EMPTY_LO, -1
    return ReachSet(band_lo=lo.astype(np.int32), band_hi=hi.astype(np.int32),
                    move_lo=mlo.astype(np.int32), move_hi=mhi.astype(np.int32), ns=ns)


def _latest(problem: ShortTermProblem, lead_ok: np.ndarray, movable: np.ndarray, sh_hi: np.ndarray,
            j: np.ndarray, vmax: np.ndarray, prof: np.ndarray) -> np.ndarray:
    """Latest time index per (k, i) whose J can be finite, shape (N+1, nv) (-1: none).

    J[N] is finite only where the gap holds, i <= v_max_index[N] and the terminal
    cost is finite somewhere in SoC; a move from t reads t + sh_hi at k + 1, and a
    wait reads t + 1 at the same boundary, which adds nothing later.
    """
    n = problem.n_stages
    nv, _, nt = problem.shape
    late = np.full((n + 1, nv), -1, np.int64)
    term = np.isfinite(np.asarray(problem.terminal_cost, np.float64)).any(axis=1) & (np.arange(nv) <= vmax[n])
    has = lead_ok[n].any(axis=1) & term
    late[n] = np.where(has, nt - 1 - np.argmax(lead_ok[n][:, ::-1], axis=1), -1)
    for k in range(n - 1, -1, -1):
        p = int(prof[k])
        ok = movable[p] & (j >= 0) & (j <= vmax[k + 1])
        nxt = late[k + 1][np.clip(j, 0, nv - 1)]
        cand = np.where(ok & (nxt >= 0), nxt - sh_hi[p], -1)
        late[k] = np.maximum(cand.max(axis=1), -1)
    return late


def _or_shifted(dst: np.ndarray, src: np.ndarray, ds: int, dt: int) -> None:
    """dst[s + ds, t + dt] |= src[s, t] for every (s, t) landing inside dst."""
    ns, nt = src.shape
    s0, s1 = max(0, -ds), min(ns, ns - ds)
    t0, t1 = max(0, -dt), min(nt, nt - dt)
    if s0 < s1 and t0 < t1:
        dst[s0 + ds:s1 + ds, t0 + dt:t1 + dt] |= src[s0:s1, t0:t1]


def read_closure(p, J: np.ndarray, v0: float, soc0: float, t0: float = 0.0) -> np.ndarray:
    """Mask (N+1, nv, ns, nt) of the start's read closure restricted to finite ``J`` (the full
    sweep's cost-to-go): the neighbour nodes of the start (v0 [m/s], soc0 [-], t0 [s]), and every
    node read with non-zero weight by a move or a wait at v = 0 out of a closure node with finite
    J (the sweep's window, gap and velocity limits applied). Node by node, SoC resolved: what
    an exact sweep without cost bounds evaluates at the least (each such node's J can reach the
    start's through an interpolation weight), against which the bands of :func:`reachable_set`
    are measured (``benchmarks/reach_floor.py``); NumPy loops, for analysis and tests, not the MPC.
    """
    n = p.n_stages
    nv, ns, nt = p.shape
    v, sg, tg = (np.asarray(g, np.float64) for g in (p.v_grid, p.soc_grid, p.t_grid))
    dv, ds, dtg = v[1] - v[0], sg[1] - sg[0], tg[1] - tg[0]
    fin = np.isfinite(J)
    lead_ok, move_ok = lead_ok_mask(p), move_ok_mask(p)
    vmax = np.asarray(p.v_max_index, np.int64)
    prof = np.asarray(p.stage_profile, np.int64)
    cost = np.asarray(p.stage_cost, np.float64)
    sdt = np.asarray(p.stage_dt, np.float64)
    dsoc = np.asarray(p.stage_dsoc, np.float64)
    no, nu = cost.shape[2], cost.shape[3]
    m = np.zeros((n + 1, nv, ns, nt), bool)
    ii = node_weights(np.array([(v0 - v[0]) / dv]), nv)
    si = node_weights(np.array([(soc0 - sg[0]) / ds]), ns)
    ti = node_weights(np.array([(t0 - tg[0]) / dtg]), nt)
    for i in {int(ii[0][0]), int(ii[1][0])}:
        for s in {int(si[0][0]), int(si[1][0])}:
            for t in {int(ti[0][0]), int(ti[1][0])}:
                m[0, i, s, t] = True
    wl, wl2, ww, wf, wst = index_weights(np.array([float(p.wait_dsoc) / ds]), ns)
    for k in range(n + 1):
        m[k] &= fin[k]
        if k == n:
            break
        if np.isfinite(p.wait_cost_at(k)) and vmax[k] >= 0:  # waits at v = 0, forward in t
            sv = np.zeros(ns, bool)
            sv[int(wf[0]):int(wst[0])] = True
            for t in range(nt - 1):
                if not lead_ok[k, 0, t]:
                    continue
                src = m[k, 0, :, t] & sv
                if src.any():
                    for d in {int(wl[0]), int(wl2[0])}:
                        lo, hi = max(0, -d), min(ns, ns - d)
                        m[k, 0, lo + d:hi + d, t + 1] |= src[lo:hi] & fin[k, 0, lo + d:hi + d, t + 1]
        pk = int(prof[k])
        for i in range(min(nv - 1, int(vmax[k])) + 1):
            src_i = m[k, i] & move_ok[k][None, :] & lead_ok[k, i][None, :]
            if not src_i.any():
                continue
            for o in range(no):
                j = i + int(p.offset_min) + o
                if j < 0 or j > vmax[k + 1] or not np.isfinite(sdt[pk, i, o]):
                    continue
                tl, tl2, _, tf, tstop = index_weights(np.array([sdt[pk, i, o] / dtg]), nt)
                for u in range(nu):
                    if not np.isfinite(cost[pk, i, o, u]):
                        continue
                    sl, sl2, _, sf, sstop = index_weights(np.array([dsoc[pk, i, o, u] / ds]), ns)
                    src = np.zeros_like(src_i)
                    src[int(sf[0]):int(sstop[0]), int(tf[0]):int(tstop[0])] = \
                        src_i[int(sf[0]):int(sstop[0]), int(tf[0]):int(tstop[0])]
                    if not src.any():
                        continue
                    for a in {int(sl[0]), int(sl2[0])}:
                        for b in {int(tl[0]), int(tl2[0])}:
                            _or_shifted(m[k + 1, j], src, a, b)
    return m & fin


@dataclass(frozen=True)
class WorkItems:
    """Compact per-stage work lists: item w of stage k covers velocity ``i[w]``, times ``ta[w]..tb[w]-1``."""

    i: np.ndarray
    """Velocity index per item, int32."""
    ta: np.ndarray
    """First time index per item, int32."""
    tb: np.ndarray
    """One past the last time index per item, int32."""
    start: np.ndarray
    """Items of stage k are start[k]..start[k+1]-1, shape (N+1,), int64."""


def work_items(lo: np.ndarray, hi: np.ndarray, cap: int, fixed: int | None = None) -> WorkItems:
    """Split the bands (N, nv) into items of at most ``cap`` time points (balanced per band,
    or exactly ``fixed`` points but the last); stage-major, then velocity, then time."""
    length = np.maximum(hi.astype(np.int64) - lo + 1, 0)
    if fixed is not None:
        size = np.full(length.shape, int(fixed), np.int64)
        nch = -(-length // size)
    else:
        nch = -(-length // cap)
        size = np.where(nch > 0, -(-length // np.maximum(nch, 1)), 1)
    flat_n = nch.reshape(-1)
    total = int(flat_n.sum())
    rows = np.repeat(np.arange(flat_n.size), flat_n)
    first = np.cumsum(flat_n) - flat_n
    q = np.arange(total) - np.repeat(first, flat_n)  # chunk number within its band
    lo_f, sz_f, len_f = lo.reshape(-1).astype(np.int64), size.reshape(-1), length.reshape(-1)
    ta = lo_f[rows] + q * sz_f[rows]
    tb = np.minimum(ta + sz_f[rows], lo_f[rows] + len_f[rows])
    nv = lo.shape[1]
    start = np.concatenate([[0], np.cumsum(nch.sum(axis=1))]).astype(np.int64)
    return WorkItems(i=(rows % nv).astype(np.int32), ta=ta.astype(np.int32), tb=tb.astype(np.int32),
                     start=start)
