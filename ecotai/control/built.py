"""A built short-term problem and how its horizon maps onto the route and absolute time
(what ``Planner.build`` returns and ``Planner.plan`` solves)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ecotai.kernels.problems import ShortTermProblem


@dataclass(frozen=True)
class BuildOptions:
    """The ``Planner.build`` options a problem was built with, so that a retry in another
    time frame (``PlannerSettings.time_alignment``) rebuilds the same problem."""

    floor: bool = True
    """``PlannerSettings.free_min_speed_mps`` applied on the free boundaries."""
    trust_forecast: bool = True
    """The boundaries the lead's forecast keeps clear are free as well."""
    sailing: bool = False
    """The ego sails now (the first stage's restart transition)."""

    def as_kwargs(self) -> dict[str, bool]:
        """The options as ``Planner.build`` keywords."""
        return dataclasses.asdict(self)


@dataclass(frozen=True, eq=False)
class BuiltProblem:
    """A short-term problem and how its horizon maps onto the route and absolute time."""

    problem: ShortTermProblem
    stage_bsg_nm: np.ndarray
    """[P, nv, no, nu] BSG crank torque of every control (the first stage's profile last) [N m]."""
    k_global: np.ndarray
    """Route-grid boundary of each horizon boundary (−1: the off-grid start) [-]."""
    t_offset_s: float
    """Time from now to horizon time 0 (the ego snapped onto the boundary ahead) [s]."""
    t0_abs_s: float
    """Absolute time of horizon time 0 [s]."""
    i0: int
    """Start velocity index [-]."""
    soc0: float
    """Start SoC, clipped into the grid [-]."""
    blocked: bool
    """A standing lead ends the horizon early (time discounted)."""
    lead_time_s: np.ndarray | None = None
    lead_position_m: np.ndarray | None = None
    exact_window_end: np.ndarray | None = None
    """[N+1, W] the true green ends when ``problem``'s are moved later by the rounding
    compensation (``PlannerSettings.compensate_time_rounding``); None when they are not."""
    floored: bool = False
    """Moves into a stop or a crawl are removed on some free boundaries
    (``PlannerSettings.free_min_speed_mps``)."""
    forecast_freed: bool = False
    """Some of those boundaries are free only because the lead's forecast keeps it ahead of a
    drive at the floor (``StandingRules.free_boundaries``' ``forecast_s``)."""
    time_shift_s: np.ndarray | None = None
    """Offset of each boundary's time grid, the problem's times being in those frames
    (``PlannerSettings.time_alignment``; None: not aligned) [s]."""
    options: BuildOptions = BuildOptions()
    """The ``build`` options it was built with."""

    def true_window_end(self) -> np.ndarray:
        """The true window ends [N+1, W] in horizon time of an unaligned problem [s]."""
        return np.asarray(self.exact_problem().window_end, float)

    def exact_problem(self) -> ShortTermProblem:
        """The problem with the true green ends."""
        if self.exact_window_end is None:
            return self.problem
        return dataclasses.replace(self.problem, window_end=self.exact_window_end)

    def partly_compensated(self, share: float) -> BuiltProblem:
        """The problem with its green ends moved later by ``share`` (0..1) of the rounding
        compensation (the true ends kept for the rollout)."""
        exact = np.asarray(self.exact_window_end, float)
        comp = np.asarray(self.problem.window_end, float)
        moved = np.isfinite(exact) & np.isfinite(comp)
        slack = np.subtract(comp, exact, out=np.zeros_like(comp), where=moved)
        return dataclasses.replace(self, problem=dataclasses.replace(
            self.problem, window_end=np.where(moved, exact + share * slack, comp)))
