"""Forward pass of a solved short-term problem from the exact (off-grid) start state.

At each boundary every control is evaluated from the current continuous state
(SoC and time off-grid, J interpolated as in the sweep); windows are checked
at the exact departure time and a wait at v = 0 is taken while it is strictly
cheaper than the best move. Unlike ``ecotai.kernels.rollout`` it reads the BSG
torque each chosen control commands (the builder's relative BSG levels) and
reports arrival and departure times per boundary for the target-speed profile.
"""

from __future__ import annotations

import numpy as np

from ecotai.kernels.problems import ShortTermProblem
from ecotai.kernels.tables import blend, node_weights


def _interp_st(Jk: np.ndarray, j, soc_grid, t_grid, soc, t) -> np.ndarray:
    """Bilinear J[k][j, ns, nt] at (soc, t) arrays (``j`` the velocity index of each point,
    broadcast); +inf outside, next to an infeasible node or at the kernels' sentinel (>= 1e20).

    Reads the four neighbour nodes only (no copy of J).
    """
    out = [node_weights((np.asarray(q, float) - grid[0]) / (grid[1] - grid[0]), len(grid))
           for q, grid in ((soc, soc_grid), (t, t_grid))]
    (s1, s2, ws, oks), (t1, t2, wt, okt) = out

    def at(a, b):
        v = np.asarray(Jk[j, a, b], float)
        return np.where(v >= 1e20, np.inf, v)

    val = blend(blend(at(s1, t1), at(s1, t2), wt), blend(at(s2, t1), at(s2, t2), wt), ws)
    val = np.where(np.isnan(val), np.inf, val)
    return np.where(oks & okt, val, np.inf)


def rollout(prob: ShortTermProblem, J: np.ndarray, i0: int, soc0: float, t0: float,
            stage_bsg_nm: np.ndarray) -> dict:
    """Forward pass from (i0, soc0, t0) re-minimizing one step against J at the exact state.

    SoC and time stay off-grid (J interpolated as in the sweep); windows are
    checked at the exact departure time. Returns per boundary ``speed_mps,
    soc, time_s`` (arrival), ``depart_s`` (after any wait), ``bsg_nm`` of the stage
    leaving it, and ``feasible``, ``cost``, ``waits``.
    """
    v, sg, tg = prob.v_grid, prob.soc_grid, prob.t_grid
    nv = len(v)
    _, _, no, nu = prob.stage_cost.shape
    N = prob.n_stages
    i, soc, t = int(i0), float(soc0), float(t0)
    rows: list[tuple[float, float, float, float, float]] = []  # v, soc, arrive, depart, bsg
    cost, waits, feasible = 0.0, 0, bool(np.isfinite(
        _interp_st(J[0], i, sg, tg, np.array([soc]), np.array([t]))[0]))
    dtg = tg[1] - tg[0]
    for k in range(N):
        p = int(prob.stage_profile[k])
        t_arr = t
        while True:
            move_ok = bool(np.any((t >= prob.window_start[k]) & (t <= prob.window_end[k])))
            j = i + prob.offset_min + np.arange(no)
            jok = (j >= 0) & (j <= min(int(prob.v_max_index[k + 1]), nv - 1))
            jc = np.clip(j, 0, nv - 1)
            c = prob.stage_cost[p, i]  # [no, nu]
            s1 = soc + prob.stage_dsoc[p, i]
            t1 = t + prob.stage_dt[p, i][:, None] * np.ones((1, nu))
            val = c + _interp_st(J[k + 1], jc[:, None], sg, tg, s1, t1)  # [no, nu]
            val = np.where(jok[:, None] & np.isfinite(c) & move_ok, val, np.inf)
            best = float(np.min(val))
            wait = np.inf
            if i == 0 and np.isfinite(prob.wait_cost) and t + dtg <= tg[-1] + 1e-9:
                wait = prob.wait_cost + float(_interp_st(J[k], 0, sg, tg, np.array([soc + prob.wait_dsoc]),
                                                         np.array([t + dtg]))[0])
            if wait < best and waits < 10 * len(tg):
                cost += prob.wait_cost
                soc += prob.wait_dsoc
                t += dtg
                waits += 1
                continue
            break
        if not np.isfinite(best):
            feasible = False
            # keep a plan shape: hold speed (the caller falls back)
            rows.append((v[i], soc, t_arr, t, 0.0))
            break
        o, u = np.unravel_index(int(np.argmin(val)), val.shape)
        rows.append((v[i], soc, t_arr, t, float(stage_bsg_nm[p, i, o, u])))
        cost += float(c[o, u])
        soc = float(s1[o, u])
        t = float(t1[o, u])
        i = int(j[o])
    if feasible:
        rows.append((v[i], soc, t, t, rows[-1][4] if rows else 0.0))
    a = np.array(rows, float).reshape(-1, 5)
    return dict(speed_mps=a[:, 0], soc=a[:, 1], time_s=a[:, 2], depart_s=a[:, 3], bsg_nm=a[:, 4],
                feasible=feasible, cost=cost, waits=waits)
