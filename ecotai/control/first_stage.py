"""The short-term problem's first stage: moves from the ego's actual (off-grid) speed.

The route's stage tables start every move from a grid speed. The first stage
starts from the measured speed v0 instead and is added to the problem as an
extra profile whose row ``i0`` (the grid index nearest v0) holds the moves from
v0 to every grid speed, evaluated with the same powertrain model and the same
stage cost (``ecotai.problem.stage_cost``); its comfort bounds are widened by
``PlannerSettings.first_stage_slack`` (passed in ``settings``). The sail control
(``ProblemSettings.sail``) is evaluated from the grid speed at or above v0: a sail at a grid
speed stands for a glide below it (``ProblemSettings.sail_end_tolerance_mps``), and from the
exact speed a plan that sails at a grid speed could not go on sailing there; from the grid
speed above, a glide goes on until it has lost a whole grid step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ecotai.problem import (
    SAIL_NM,
    Grids,
    ProblemSettings,
    StageModel,
    bsg_torques,
    reach_accel,
    sail_moves,
    stage_cost,
)


@dataclass(frozen=True, eq=False)
class FirstStageRow:
    """Moves from v0 to every grid speed j and BSG level u."""

    cost: np.ndarray
    """[nv, nu] stage cost, +inf infeasible [-]."""
    dsoc: np.ndarray
    """[nv, nu] SoC change [-]."""
    dt_s: np.ndarray
    """[nv] kinematic travel time [s] (+inf for 0 → 0)."""
    fuel_g: np.ndarray
    """[nv, nu] fuel [g] (+inf infeasible)."""
    bsg_nm: np.ndarray
    """[nv, nu] BSG crank torque [N m] (``SAIL_NM`` for the sail control)."""


class FirstStage:
    """First-stage rows, cached by (length, grade, v0) rounded."""

    def __init__(self, grids: Grids, model: StageModel, settings: ProblemSettings):
        self.grids = grids
        self.model = model
        self.settings = settings
        self._cache: dict = {}

    def row(self, length_m: float, grade: float, v0: float) -> FirstStageRow:
        """Stage-table row of the first stage from the actual (off-grid) speed v0."""
        key = (round(length_m, 1), round(grade, 6), round(v0, 2))
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        g, fs = self.grids, self.settings
        v = g.v_grid
        v1 = v[None, :, None]
        dd = np.full((1, 1, 1), key[0])
        gr = np.full((1, 1, 1), grade)
        v0a = np.full((1, 1, 1), max(v0, 0.0))
        accel = (v1**2 - v0a**2) / (2 * dd)
        v1e = np.where((v0a < 1e-6) & (v1 == 0), 0.1, v1)
        u = bsg_torques(self.model, g, v0a[..., 0], v1e[..., 0], dd[..., 0], gr[..., 0])
        shape = np.broadcast_shapes(v1.shape, u.shape)
        fuel, dt, dsoc, feas = self.model(np.broadcast_to(v0a, shape), np.broadcast_to(v1e, shape),
                                          np.broadcast_to(dd, shape), np.broadcast_to(gr, shape),
                                          np.broadcast_to(u, shape))
        u = np.broadcast_to(u, shape)
        if g.sail:  # the sail control last (ecotai.problem.stage_tables), from the nearest grid speed
            v0g = np.full((1, 1, 1), v[int(np.clip(np.ceil(max(v0, 0.0) / g.dv - 1e-6), 0, len(v) - 1))])
            sf, sdt, sds, sok = sail_moves(self.model, fs, v0g, v1e, dd, gr)
            fuel, dt, dsoc = (np.concatenate([np.asarray(a, float), b], axis=-1)
                              for a, b in ((fuel, sf), (dt, sdt), (dsoc, sds)))
            feas = np.concatenate([np.asarray(feas, bool), sok], axis=-1)
            u = np.concatenate([u, np.full(shape[:2] + (1,), SAIL_NM)], axis=-1)
            shape = u.shape
        ok = (np.asarray(feas, bool) & (reach_accel(fs, g.dv, v0a, v1, dd) <= fs.accel_max_mps2 + 1e-9)
              & (accel >= -fs.decel_max_mps2 - 1e-9) & ~((v0a < 1e-6) & (v1 == 0)))
        ok &= np.isfinite(fuel) & np.isfinite(dsoc)
        cost = np.where(ok, stage_cost(fs, np.asarray(fuel), np.asarray(dt), accel), np.inf)[0]
        dt_kin = 2 * key[0] / np.maximum(v0a[0, 0, 0] + v, 1e-12)
        dt_kin = np.where((v0a[0, 0, 0] < 1e-6) & (v == 0), np.inf, dt_kin)
        out = FirstStageRow(cost=cost, dsoc=np.where(ok, dsoc, 0.0)[0], dt_s=dt_kin,
                            fuel_g=np.where(ok, fuel, np.inf)[0],
                            bsg_nm=np.where(ok, u, 0.0)[0])
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[key] = out
        return out

    def as_profile(self, i0: int, cost_row: np.ndarray, row: FirstStageRow):
        """The row as one extra profile [1, nv, no, nu] (cost, dsoc, bsg) / [1, nv, no] (dt):
        row ``i0`` holds the moves from v0 by velocity offset, every other row is infeasible."""
        g = self.grids
        nv, no, nu = len(g.v_grid), g.no, g.n_controls
        j = i0 + g.offset_min + np.arange(no)
        jin = (j >= 0) & (j < nv)
        jc = np.clip(j, 0, nv - 1)
        c0 = np.full((1, nv, no, nu), np.inf)
        d0 = np.zeros((1, nv, no, nu))
        dt0 = np.full((1, nv, no), np.inf)
        b0 = np.zeros((1, nv, no, nu))
        c0[0, i0] = np.where(jin[:, None], cost_row[jc], np.inf)
        d0[0, i0] = np.where(jin[:, None], row.dsoc[jc], 0.0)
        dt0[0, i0] = np.where(jin, row.dt_s[jc], np.inf)
        b0[0, i0] = np.where(jin[:, None], row.bsg_nm[jc], 0.0)
        return c0, d0, dt0, b0
