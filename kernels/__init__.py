"""Taichi DP kernels: backward cost-to-go sweeps, forward rollout, backend choice.

Knows nothing of cars: it takes plain arrays (grids, stage-cost tables,
constraint masks) and returns plain arrays. NumPy reference versions of every
sweep live beside the Taichi ones (``ecotai.kernels.reference``). Imports only
numpy and taichi; taichi is imported lazily so that ``import ecotai.kernels``
starts no runtime.

Typical use::

    from ecotai.kernels import init_backend, solve_shortterm, rollout
    init_backend("auto")                # probes GPUs in a subprocess; returns the arch
    sol = solve_shortterm(problem)      # ShortTermProblem -> ShortTermSolution(J, policy)
    plan = rollout(problem, sol, v0_mps=8.3, soc0=0.55, t0_s=0.0)
    # only the nodes reachable from that start (same plan; ``ecotai.kernels.reach``):
    sol = solve_shortterm(problem, start=(8.3, 0.55, 0.0))
"""

from __future__ import annotations

from .problems import (
    MAX_STATES,
    POLICY_INFEASIBLE,
    POLICY_WAIT,
    LongTermProblem,
    LongTermSolution,
    ShortTermProblem,
    ShortTermSolution,
)
from .rollout import Plan, rollout

__all__ = [
    "MAX_STATES", "POLICY_INFEASIBLE", "POLICY_WAIT", "LongTermProblem", "LongTermSolution",
    "ShortTermProblem", "ShortTermSolution", "Plan", "rollout", "init_backend", "solve_longterm",
    "solve_shortterm",
]


def init_backend(name: str = "auto", precision: str = "f32", kernel_profiler: bool = False) -> str:
    """Initialise Taichi on ``name`` (auto|cpu|cuda|vulkan|metal) in ``precision`` (f32|f64).

    Returns the chosen arch (``x64``, ``cuda``, ...). See ``ecotai.kernels.backend``
    (``kernel_profiler``: Taichi's per-task timing, for benchmarks).
    """
    from .backend import init_backend as _init

    return _init(name, precision, kernel_profiler)


def solve_longterm(problem: LongTermProblem, **kw) -> LongTermSolution:
    """Long-term (v, SoC) backward sweep on the Taichi backend; see ``ecotai.kernels.longterm``."""
    from .longterm import solve_longterm as _solve

    return _solve(problem, **kw)


def solve_shortterm(problem: ShortTermProblem, **kw) -> ShortTermSolution:
    """Short-term (v, SoC, t) backward sweep on the Taichi backend; see ``ecotai.kernels.shortterm``."""
    from .shortterm import solve_shortterm as _solve

    return _solve(problem, **kw)
