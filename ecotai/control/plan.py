"""What the planner hands to the tracker: a ``PlanResult`` with a ``PlanMode``.

- ``DP``: the short-term DP's plan, rolled out from the exact start state.
- ``KINEMATIC_STOP``: a standing lead or a closed line leaves no stage to drive;
  the plan stands still or brakes at a constant rate to the stop point
  (``ecotai.control.stops``); the BSG split is left to the ECM (regenerative
  braking), ``Trajectory.bsg_torque_nm`` is None.
- ``INFEASIBLE``: no plan within the comfort bounds; the supervisor falls back.
  ``trajectory`` is None.
- ``END``: the route's end is reached; nothing to plan.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np


class PlanMode(enum.Enum):
    """How the planner's result is to be read."""

    DP = "dp"
    KINEMATIC_STOP = "kinematic_stop"
    INFEASIBLE = "infeasible"
    END = "end"


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A planned trajectory per boundary: absolute times, speeds, SoC, BSG torque."""

    position_m: np.ndarray
    """Route position of each boundary [m]."""
    time_s: np.ndarray
    """Absolute arrival time at each boundary [s]."""
    depart_s: np.ndarray
    """Absolute departure time from each boundary (after any wait at v = 0) [s]."""
    speed_mps: np.ndarray
    """Speed at each boundary [m/s]."""
    soc: np.ndarray
    """SoC on arrival at each boundary [-]."""
    bsg_torque_nm: np.ndarray | None
    """BSG torque of the stage leaving each boundary [N m] (last entry repeats); NaN
    (``ecotai.problem.SAIL_NM``) = the stage sails; None = the ECM splits the torque (a
    kinematic stop)."""

    def _knots(self) -> tuple[np.ndarray, np.ndarray]:
        """(time, speed) knots of the piecewise-linear speed profile: arrival and departure at
        every boundary (equal unless the plan waits there)."""
        return np.column_stack([self.time_s, self.depart_s]).reshape(-1), np.repeat(self.speed_mps, 2)

    def speed_at(self, t_abs_s: float) -> float:
        """Planned speed at absolute time t (linear in time within a stage: constant accel)."""
        tk, vk = self._knots()
        return float(np.interp(t_abs_s, tk, vk))

    def mean_speed(self, t0_abs_s: float, t1_abs_s: float) -> float:
        """Time mean of the planned speed over [t0, t1] (exact for the piecewise-linear
        profile; before the plan's start its first speed, after its end its last) [m/s]."""
        if not t1_abs_s > t0_abs_s:
            return self.speed_at(t0_abs_s)
        tk, vk = self._knots()
        ts = np.concatenate([[t0_abs_s], tk[(tk > t0_abs_s) & (tk < t1_abs_s)], [t1_abs_s]])
        vs = np.interp(ts, tk, vk)
        return float(np.sum(0.5 * (vs[1:] + vs[:-1]) * np.diff(ts)) / (t1_abs_s - t0_abs_s))

    def bsg_at(self, t_abs_s: float) -> float | None:
        """BSG torque of the stage being driven at absolute time t [N m]; None while the plan
        stands at a boundary (the ECM's start-stop keeps the engine off) or leaves the split
        to the ECM."""
        if self.bsg_torque_nm is None:
            return None
        ka = int(np.searchsorted(self.time_s, t_abs_s, side="right") - 1)
        if 0 <= ka < len(self.depart_s) and t_abs_s < self.depart_s[ka] and self.speed_mps[ka] == 0:
            return None
        k = int(np.searchsorted(self.depart_s, t_abs_s, side="right") - 1)
        return float(self.bsg_torque_nm[min(max(k, 0), len(self.bsg_torque_nm) - 1)])


    def sail_end_s(self, t_abs_s: float) -> float:
        """Absolute time at which the plan's run of sail stages (``bsg_torque_nm`` NaN) that is
        driven at t ends; t itself when the stage at t does not sail [s]."""
        tq = self.bsg_torque_nm
        if tq is None:
            return t_abs_s
        n = len(self.time_s) - 1  # stages (the last entry of tq repeats)
        k = min(max(int(np.searchsorted(self.depart_s, t_abs_s, side="right") - 1), 0), n)
        if k >= n or not np.isnan(tq[k]):
            return t_abs_s
        while k < n and np.isnan(tq[k]):
            k += 1
        return float(self.time_s[k])


@dataclass(frozen=True, eq=False)
class PlanResult:
    """One planner call: the mode, the trajectory (DP, KINEMATIC_STOP) and its diagnostics."""

    mode: PlanMode
    """How to read the result."""
    trajectory: Trajectory | None = None
    """The plan to track (None for INFEASIBLE and END)."""
    solve_ms: float = 0.0
    """Kernel sweep wall time [ms] (0 when no DP was solved)."""
    build_ms: float = 0.0
    """Problem build wall time [ms]."""
    cost: float = float("inf")
    """Rolled-out plan cost (γ·fuel + (1−γ)·time; +inf when no DP plan) [-]."""
    waits: int = 0
    """Time steps the DP plan waits at v = 0 [-]."""
    lead_time_s: np.ndarray | None = None
    """Absolute times of the lead prediction the plan respected [s]."""
    lead_position_m: np.ndarray | None = None
    """Predicted lead rear-bumper positions at ``lead_time_s`` [m]."""
    cost_to_go: np.ndarray | None = None
    """Cost-to-go slice J[boundary, velocity] at the start SoC and horizon time 0 (NaN where
    infeasible), for ``ecotai simulate --log-dp``."""
    reason: str | None = None
    """Why the plan is INFEASIBLE or a KINEMATIC_STOP (for the supervisor's event), or why a DP
    plan was made against a bound instead of the lead's forecast (None otherwise)."""
    aligned: bool = False
    """The DP plan came from the time grid aligned to the fastest drive
    (``PlannerSettings.time_alignment``)."""

    @property
    def drivable(self) -> bool:
        """A trajectory the tracker can follow (DP or a kinematic stop)."""
        return self.mode in (PlanMode.DP, PlanMode.KINEMATIC_STOP)
