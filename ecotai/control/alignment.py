"""The short-term time grid aligned to the fastest drive: one offset per boundary.

The sweep interpolates the cost-to-go in time between two nodes and needs both to be
feasible, so next to an infeasible node (after a green's end) a stage that ends between
nodes is infeasible: at a green's end each stage rounds its arrival up to the next node.
With 10 m stages and a 1 s grid every stage above 10 m/s costs a whole node there, and a
plan 4.1 s from a green line that stays green for 4.4 s had none (the ego, green reachable at
its speed, fell back to the emergency rule).

Aligning moves boundary k's nodes to ``t_grid + shift[k]`` with ``shift[k]`` the fastest
drive's arrival at k modulo the grid step: that drive then ends every stage on a node, so the
sweep keeps it exactly and every green it makes stays in the plan (the rollout checks the true
windows at the exact times). Drives off it still round up next to an infeasible node. Which
drive: the one through the highest grid speed at every boundary that the comfort bounds, the
speed limits and the horizon's end admit (it arrives first everywhere) — at a green's end the
plans that barely make it are the fastest ones.

In the shifted frames a stage's time is its travel time plus ``shift[k] - shift[k+1]``, a
window at k is its true window less ``shift[k]``, and the gap constraint reads the lead at the
node's true time (``kernels.problems.ShortTermProblem.time_shift_s``).
"""

from __future__ import annotations

import numpy as np

from ecotai.kernels.tables import blend, node_weights


def fastest_arrivals(stage_cost: np.ndarray, stage_dt: np.ndarray, profile: np.ndarray,
                     v_max_index: np.ndarray, i0: int, offset_min: int,
                     terminal_cost: np.ndarray) -> np.ndarray | None:
    """Arrival times [s] (horizon time, shape (N+1,)) at every boundary of the drive through
    the highest grid speed at each boundary from which the horizon's end can still be reached
    by feasible moves (a finite stage cost at some BSG level, within ``v_max_index``, a
    finite terminal cost); None when no move sequence reaches the end from ``i0``.

    ``stage_cost`` [P, nv, no, nu], ``stage_dt`` [P, nv, no], ``profile`` [N]: the problem's
    tables; move (i, o) at stage k goes to ``j = i + offset_min + o``."""
    prof = np.asarray(profile, np.int64)
    n = prof.size
    _, nv, no, _ = stage_cost.shape
    vmax = np.asarray(v_max_index, np.int64)
    movable = np.isfinite(stage_cost).any(axis=3)  # (P, nv, no)
    i = np.arange(nv)[:, None]
    j = i + offset_min + np.arange(no)[None, :]  # (nv, no)
    jc = np.clip(j, 0, nv - 1)
    # ends[k, i]: from velocity i at boundary k some feasible move sequence reaches the end
    ends = np.zeros((n + 1, nv), bool)
    ends[n] = np.isfinite(terminal_cost).any(axis=1) & (np.arange(nv) <= vmax[n])
    for k in range(n - 1, -1, -1):
        ok = movable[prof[k]] & (j >= 0) & (j < nv) & (j <= vmax[k + 1]) & ends[k + 1][jc]
        ends[k] = ok.any(axis=1) & (np.arange(nv) <= vmax[k])
    if not ends[0, i0]:
        return None
    t = np.zeros(n + 1)
    cur = int(i0)
    for k in range(n):
        ok = movable[prof[k], cur] & (j[cur] >= 0) & (j[cur] < nv) & (j[cur] <= vmax[k + 1]) & ends[k + 1][jc[cur]]
        o = int(np.nonzero(ok)[0].max())
        t[k + 1] = t[k] + float(stage_dt[prof[k], cur, o])
        cur = int(j[cur, o])
    return t


def grid_shifts(arrivals_s: np.ndarray, dt_grid_s: float) -> np.ndarray:
    """Each arrival modulo the time grid's step, in [0, dt_grid_s) [s]."""
    a = np.asarray(arrivals_s, np.float64)
    r = a - dt_grid_s * np.floor(a / dt_grid_s + 1e-9)
    return np.clip(r, 0.0, dt_grid_s * (1 - 1e-12))


def per_stage(profile: np.ndarray, *tables: np.ndarray) -> tuple[np.ndarray, ...]:
    """The profile tables indexed by stage (one profile per stage, profile k for stage k)."""
    prof = np.asarray(profile, np.int64)
    return tuple(np.asarray(t)[prof] for t in tables)


def shifted_stage_dt(stage_dt: np.ndarray, shift_s: np.ndarray) -> np.ndarray:
    """Per-stage travel times [N, nv, no] in the shifted frames: + shift[k] - shift[k+1] [s].
    A move faster than the aligned drive may come out below 0 there; it is held at 0 (such a
    move arrives at the next boundary's node 0 or later, never earlier than the start)."""
    d = np.asarray(stage_dt, np.float64) + (shift_s[:-1] - shift_s[1:])[:, None, None]
    return np.where(np.isfinite(d), np.maximum(d, 0.0), d)


def shifted_windows(window: np.ndarray, shift_s: np.ndarray) -> np.ndarray:
    """Window starts or ends [N+1, W] in each boundary's shifted frame (±inf kept) [s]."""
    w = np.asarray(window, np.float64)
    return np.where(np.isfinite(w), w - shift_s[:, None], w)


def fastest_of(built) -> np.ndarray | None:
    """``fastest_arrivals`` of a built problem (``planner.BuiltProblem``), in true horizon time
    also when it is aligned (along the fastest drive the shifted stage times are whole steps,
    never held at 0, so its true arrival is its shifted one plus the boundary's shift) [s]."""
    p = built.problem
    t = fastest_arrivals(np.asarray(p.stage_cost), np.asarray(p.stage_dt), p.stage_profile, p.v_max_index,
                         built.i0, int(p.offset_min), np.asarray(p.terminal_cost))
    if t is None or built.time_shift_s is None:
        return t
    return t + np.asarray(built.time_shift_s, float)


def gives_up_green(window_start: np.ndarray, window_end: np.ndarray, depart_s: np.ndarray,
                   fastest) -> bool:
    """A plan leaving boundary k at ``depart_s[k]`` (horizon time) leaves a signal's set-back
    boundary after the end of the green window that the fastest drive arrives in there (true
    windows [N+1, W], less the crossing margins): the rounding may have cost it that green.
    ``fastest``: () -> the fastest drive's arrivals [N+1] or None; called only when the plan
    leaves some signal boundary after its first window still open (the condition's necessary
    part), since it costs a pass over the horizon."""
    ws, we = np.asarray(window_start, float), np.asarray(window_end, float)
    depart = np.asarray(depart_s, float)
    open_end = np.where(np.isfinite(we) & (we >= 0), we, np.inf).min(axis=1)  # [N+1]
    if not np.any(depart > open_end + 1e-9):
        return False
    arrive = fastest()
    if arrive is None:
        return False
    for k, t in enumerate(arrive):
        inside = np.isfinite(we[k]) & (ws[k] <= t + 1e-9) & (t <= we[k] + 1e-9)
        if inside.any() and depart[k] > we[k][inside].max() + 1e-9:
            return True
    return False


def plan_cost(problem, ro) -> float:
    """A rollout's true cost: its stage and wait costs plus the terminal cost at its end state
    (linear in SoC between the grid's nodes, the kernels' rule); +inf without a plan [cost units]."""
    if not ro.feasible[-1]:
        return float("inf")
    term = np.asarray(problem.terminal_cost, float)[int(ro.velocity_index[-1])]
    sg = np.asarray(problem.soc_grid, float)
    x = np.clip((ro.soc[-1] - sg[0]) / (sg[1] - sg[0]), 0.0, sg.size - 1)
    lo, hi, w, _ = node_weights(np.asarray(x), sg.size)
    return float(ro.cost) + float(blend(term[lo], term[hi], w))
