"""An independent, deliberately plain NumPy DP of the kernel array contract.

Written by the problem-builder side (issue 6) from docs/INTERFACES.md alone,
to check the kernels and the builder against each other on small problems.
Not used by the package.
"""

from __future__ import annotations

import numpy as np

INF = np.inf


def interp_soc(Jrow: np.ndarray, soc_grid: np.ndarray, soc: np.ndarray) -> np.ndarray:
    """Linear interpolation of Jrow[..., ns] at soc (same leading shape); +inf outside the
    grid or next to an infeasible node."""
    s0, ds, ns = soc_grid[0], soc_grid[1] - soc_grid[0], len(soc_grid)
    x = (soc - s0) / ds
    lo = np.floor(x + 1e-9).astype(int)
    w = x - lo
    w = np.where(np.abs(w) < 1e-6, 0.0, w)
    ok = (lo >= 0) & ((lo < ns - 1) | ((lo == ns - 1) & (w == 0)))
    lo_c = np.clip(lo, 0, ns - 1)
    hi_c = np.clip(lo + 1, 0, ns - 1)
    a = np.take_along_axis(Jrow, lo_c[..., None], axis=-1)[..., 0]
    b = np.take_along_axis(Jrow, hi_c[..., None], axis=-1)[..., 0]
    out = np.where(w == 0, a, np.where(np.isfinite(a) & np.isfinite(b), (1 - w) * a + w * b, INF))
    return np.where(ok, out, INF)


def solve_longterm(v_grid, soc_grid, stage_cost, stage_dsoc, stage_profile, v_max_index,
                   terminal_cost, offset_min):
    """J[N+1, nv, ns] and policy[N, nv, ns] (o*nu+u, -1 infeasible)."""
    N = len(stage_profile)
    nv, ns = len(v_grid), len(soc_grid)
    _, _, no, nu = stage_cost.shape
    J = np.full((N + 1, nv, ns), INF)
    pol = np.full((N, nv, ns), -1, dtype=np.int32)
    J[N] = terminal_cost
    J[N, v_max_index[N] + 1:] = INF
    for k in range(N - 1, -1, -1):
        p = stage_profile[k]
        best = np.full((nv, ns), INF)
        arg = np.full((nv, ns), -1, dtype=np.int32)
        for o in range(no):
            for u in range(nu):
                for i in range(min(v_max_index[k], nv - 1) + 1):
                    j = i + offset_min + o
                    c = stage_cost[p, i, o, u]
                    if j < 0 or j >= nv or j > v_max_index[k + 1] or not np.isfinite(c):
                        continue
                    val = c + interp_soc(np.broadcast_to(J[k + 1, j], (ns, ns)), soc_grid,
                                         soc_grid + stage_dsoc[p, i, o, u])
                    better = val < best[i]
                    best[i] = np.where(better, val, best[i])
                    arg[i] = np.where(better, o * nu + u, arg[i])
        J[k] = best
        pol[k] = arg
    return J, pol
