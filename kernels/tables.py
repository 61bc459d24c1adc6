"""Derived tables shared by every sweep: interpolation indices, weights and masks.

Everything here depends only on the controls (profile, i, o, u), not on the
SoC or time index, so it is computed once per solve on the host and hoisted
out of the kernels' inner loops.

Interpolation rule (the contract's "linear in SoC and t"): a next state at
grid position ``x = s + dsoc / dsoc_grid`` (index space) has ``lo = floor(x)``
and weight ``w = x - lo``; because ``s`` is an integer, ``lo - s`` and ``w``
do not depend on ``s``. Weights within 1e-6 of 0 or 1 snap to the node
(``w = 0``, the next state is on the grid: only node ``lo`` is read). With
``w > 0`` both neighbours ``lo`` and ``lo + 1`` must exist and be feasible.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .problems import ShortTermProblem

#: Weights closer than this to 0 or 1 snap to the grid node [index units].
SNAP = 1e-6


def index_weights(dx: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Split index-space shifts ``dx`` into (lo, lo2, w, first, stop).

    For a point at index ``q`` (integer) the next state sits at ``q + dx``;
    it reads nodes ``q + lo`` (weight ``1 - w``) and ``q + lo2`` (weight ``w``;
    ``lo2 = lo`` when ``w == 0``). Valid ``q`` are ``first <= q < stop``
    (both nodes inside ``0..n-1``). Non-finite ``dx`` gives an empty range.
    """
    dx = np.asarray(dx, dtype=np.float64)
    fin = np.isfinite(dx)
    d = np.where(fin, dx, 0.0)
    lo = np.floor(d)
    w = d - lo
    up = w > 1.0 - SNAP
    lo = np.where(up, lo + 1.0, lo)
    w = np.where(up | (w < SNAP), 0.0, w)
    lo = np.clip(lo, -(2**30), 2**30).astype(np.int64)
    lo2 = lo + (w > 0)
    first = np.clip(-lo, 0, n)
    stop = np.clip(n - lo2, 0, n)
    stop = np.where(fin, np.maximum(stop, first), first)
    return (lo.astype(np.int32), lo2.astype(np.int32), w, first.astype(np.int32), stop.astype(np.int32))


def node_weights(x: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Neighbour nodes and weight of continuous index positions ``x`` (any shape) on 0..n-1.

    Returns (lo, lo2, w, ok): the nodes clipped into 0..n-1 and ``ok`` False where a
    needed neighbour leaves the grid or ``x`` is not finite (same snapping as ``index_weights``).
    """
    lo, lo2, w, first, stop = index_weights(x, n)
    ok = np.isfinite(x) & (first == 0) & (stop > 0)
    return np.clip(lo, 0, n - 1), np.clip(lo2, 0, n - 1), w, ok


def blend(a: np.ndarray, b: np.ndarray, w) -> np.ndarray:
    """(1 - w) a + w b, reading only ``a`` where ``w == 0`` (so inf * 0 never occurs)."""
    with np.errstate(invalid="ignore"):
        return np.where(w > 0, (1.0 - w) * a + w * b, a)


def lead_ok_mask(p: ShortTermProblem) -> np.ndarray:
    """Gap constraint at every grid node (k, i, t), shape (N+1, nv, nt), bool.

    gap = lead_position(t) - boundary_position_m[k] must satisfy
    gap >= max(d0, d0 + v T_gap + v (v - v_lead(t)) / (2 sqrt(a_max b_max)))
    and gap <= gap_max_m, at the node's true time t = t_grid + time_shift_s[k]. All True
    without a lead.
    """
    nv, nt, n = len(p.v_grid), len(p.t_grid), p.n_stages
    if not p.has_lead:
        return np.ones((n + 1, nv, nt), dtype=bool)
    lp = np.asarray(p.lead_position_m, dtype=np.float64)
    lv = np.asarray(p.lead_speed_mps, dtype=np.float64)
    ts = float(p.lead_t0_s) + float(p.lead_dt_s) * np.arange(lp.size)
    t = np.asarray(p.t_grid, dtype=np.float64)
    shift = p.time_shift_s
    t = t[None, :] if shift is None else t[None, :] + np.asarray(shift, np.float64)[:, None]  # (1 | N+1, nt)
    if lp.size == 1:
        pos_t, vl_t = np.full(t.shape, lp[0]), np.full(t.shape, lv[0])
    else:
        pos_t, vl_t = np.interp(t, ts, lp), np.interp(t, ts, lv)
    v = np.asarray(p.v_grid, dtype=np.float64)[None, :, None]
    d0 = float(p.d0_m)
    dsafe = d0 + v * float(p.t_gap_s) + v * (v - vl_t[:, None, :]) / (
        2.0 * np.sqrt(float(p.a_max_mps2) * float(p.b_max_mps2)))
    dsafe = np.maximum(dsafe, d0)  # (1 | N+1, nv, nt)
    gap = pos_t - np.asarray(p.boundary_position_m, dtype=np.float64)[:, None]  # (N+1, nt)
    ok = (gap[:, None, :] >= dsafe) & (gap[:, None, :] <= float(p.gap_max_m))
    return ok


def move_ok_mask(p) -> np.ndarray:
    """Whether a move out of boundary k at grid time t is allowed, shape (N, nt), bool."""
    t = np.asarray(p.t_grid, dtype=np.float64)
    ws = np.asarray(p.window_start, dtype=np.float64)[: p.n_stages]
    we = np.asarray(p.window_end, dtype=np.float64)[: p.n_stages]
    return np.any((t[None, None, :] >= ws[:, :, None]) & (t[None, None, :] <= we[:, :, None]), axis=1)


def big_value(dtype) -> tuple[float, float]:
    """(sentinel, threshold) for infeasible values inside the kernels.

    The kernels use a large finite sentinel instead of +inf so that the
    interpolation is branch-free (0 * inf would be NaN); any value at or above
    the threshold is infeasible and becomes +inf in the output.
    """
    if np.dtype(dtype) == np.float32:
        return 1e30, 1e20
    return 1e200, 1e150


def sentinel_to_inf(J: np.ndarray, thresh: float, pol: np.ndarray | None = None,
                    infeasible: int = -1) -> np.ndarray:
    """In place: every J >= ``thresh`` (the kernels' sentinel) becomes +inf, and where ``pol``
    is given (its leading rows are J's first ``len(pol)`` boundaries) its entry ``infeasible``.

    Compares J's bits as signed integers (for IEEE floats the order of non-negative values
    is their bit patterns' order, negative values compare below, NaN above +inf): the same
    mask as ``J >= thresh`` except that NaN counts as infeasible, in about half the time of
    boolean indexing on the MPC's (N+1, nv, ns, nt) arrays. Returns J.
    """
    if J.dtype not in (np.float32, np.float64):
        raise TypeError(f"sentinel_to_inf: J must be float32 or float64, got {J.dtype}")
    ints = np.int32 if J.dtype == np.float32 else np.int64
    bad = J.view(ints) >= np.array(thresh, J.dtype).view(ints)
    np.copyto(J, np.inf, where=bad)
    if pol is not None:
        np.copyto(pol, infeasible, where=bad[: pol.shape[0]])
    return J


@dataclass(frozen=True)
class SweepTables:
    """Host-side derived tables of one problem in one precision (see module doc)."""

    cost: np.ndarray      # (P, nv, no, nu) float, sentinel for infeasible
    s_lo: np.ndarray      # (P, nv, no, nu) int32
    s_lo2: np.ndarray     # (P, nv, no, nu) int32
    s_w: np.ndarray       # (P, nv, no, nu) float
    s_first: np.ndarray   # (P, nv, no, nu) int32
    s_stop: np.ndarray    # (P, nv, no, nu) int32
    t_lo: np.ndarray      # (P, nv, no) int32 (zeros for long-term)
    t_lo2: np.ndarray     # (P, nv, no) int32
    t_w: np.ndarray       # (P, nv, no) float
    t_first: np.ndarray   # (P, nv, no) int32
    t_stop: np.ndarray    # (P, nv, no) int32
    big: float
    thresh: float


def sweep_tables(p, dtype, nt: int = 1) -> SweepTables:
    """Derived tables of problem ``p`` in ``dtype`` (``nt > 1``: short-term with stage_dt)."""
    dtype = np.dtype(dtype)
    big, thresh = big_value(dtype)
    c = np.asarray(p.stage_cost, dtype=np.float64)
    feas = np.isfinite(c)
    soc = np.asarray(p.soc_grid, dtype=np.float64)
    ds = (soc[-1] - soc[0]) / (soc.size - 1)
    dx = np.where(feas, np.asarray(p.stage_dsoc, dtype=np.float64) / ds, np.nan)
    s_lo, s_lo2, s_w, s_first, s_stop = index_weights(dx, soc.size)
    if nt > 1:
        t = np.asarray(p.t_grid, dtype=np.float64)
        dtg = (t[-1] - t[0]) / (t.size - 1)
        dt = np.asarray(p.stage_dt, dtype=np.float64)
        dt = np.where(np.isfinite(dt) & (dt >= 0) & feas.any(axis=3), dt, np.nan)
        t_lo, t_lo2, t_w, t_first, t_stop = index_weights(dt / dtg, nt)
    else:
        shp = c.shape[:3]
        t_lo = np.zeros(shp, np.int32)
        t_lo2 = np.zeros(shp, np.int32)
        t_w = np.zeros(shp)
        t_first = np.zeros(shp, np.int32)
        t_stop = np.ones(shp, np.int32)
    cost = np.where(feas, np.minimum(c, big), big).astype(dtype)
    return SweepTables(cost=np.ascontiguousarray(cost), s_lo=s_lo, s_lo2=s_lo2, s_w=s_w.astype(dtype),
                       s_first=s_first, s_stop=s_stop, t_lo=t_lo, t_lo2=t_lo2, t_w=t_w.astype(dtype),
                       t_first=t_first, t_stop=t_stop, big=big, thresh=thresh)


def terminal_values(p, dtype, big: float) -> np.ndarray:
    """Terminal cost with the last boundary's speed limit applied, sentinel for infeasible."""
    tc = np.asarray(p.terminal_cost, dtype=np.float64).copy()
    tc[int(np.asarray(p.v_max_index)[-1]) + 1:, :] = np.inf
    return np.where(np.isfinite(tc), np.minimum(tc, big), big).astype(dtype)
