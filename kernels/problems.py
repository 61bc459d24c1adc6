"""Problem and solution containers of the DP kernels, with input validation.

The problems hold the arrays of the kernel array contract (docs/INTERFACES.md,
"Kernel array contract"). They are frozen dataclasses of NumPy arrays; the
kernels never mutate them. ``validate()`` checks every array and raises
``ecotai.errors.ConfigError`` (an ``EcotaiError``) naming the bad argument.

Index conventions:

- velocity index ``i`` on ``v_grid`` (uniform, ascending, ``v_grid[0] == 0``),
- SoC index ``s`` on ``soc_grid`` (uniform, ascending),
- time index ``t`` on ``t_grid`` (uniform, ascending; short-term only),
- control = next-velocity offset ``o`` (``j = i + offset_min + o``) x BSG level ``u``,
  flattened in the policy as ``o * nu + u``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from ecotai.errors import ConfigError

#: Largest number of states (nv * ns [* nt]) per stage: the kernels index them with int32.
MAX_STATES = 2**31 - 1

#: Policy code of an infeasible state.
POLICY_INFEASIBLE = -1
#: Policy code of "wait one time step at v = 0" (short-term only).
POLICY_WAIT = -2


def _arr(x, dtype=None) -> np.ndarray | None:
    if x is None:
        return None
    return np.asarray(x, dtype=dtype)


def _check_grid(src: str, name: str, g: np.ndarray, *, from_zero: bool = False) -> None:
    if g.ndim != 1 or g.size == 0:
        raise ConfigError(src, name, f"must be a non-empty 1-D array, got shape {g.shape}")
    if g.size < 2:
        raise ConfigError(src, name, f"needs at least 2 points, got {g.size}")
    if not np.all(np.isfinite(g)):
        raise ConfigError(src, name, "contains NaN or inf")
    d = np.diff(g)
    if np.any(d <= 0):
        k = int(np.argmax(d <= 0))
        raise ConfigError(src, name, f"is not strictly increasing at index {k + 1}")
    if np.max(np.abs(d - d[0])) > 1e-6 * abs(d[0]) + 1e-12 * np.max(np.abs(g)):
        raise ConfigError(src, name, "is not uniform", f"constant step, got steps {d.min():g}..{d.max():g}")
    if from_zero and abs(g[0]) > 1e-9 * max(1.0, abs(d[0])):
        raise ConfigError(src, name, f"must start at 0, got {g[0]:g}")


def _check_shape(src: str, name: str, a: np.ndarray, shape: tuple, what: str) -> None:
    if a.shape != tuple(shape):
        raise ConfigError(src, name, f"shape {a.shape} does not match {what} = {tuple(shape)}")


def _check_no_nan(src: str, name: str, a: np.ndarray) -> None:
    if np.any(np.isnan(a)):
        idx = tuple(int(x) for x in np.argwhere(np.isnan(a))[0])
        raise ConfigError(src, name, f"contains NaN (first at index {idx})", "finite or +inf")


def _check_int_array(src: str, name: str, a: np.ndarray, shape: tuple, low: int, high: int) -> None:
    if a.shape != tuple(shape):
        raise ConfigError(src, name, f"shape {a.shape} does not match {tuple(shape)}")
    if a.dtype.kind not in "iu":
        raise ConfigError(src, name, f"must be an integer array, got dtype {a.dtype}")
    if a.size and (a.min() < low or a.max() > high):
        raise ConfigError(src, name, f"values {a.min()}..{a.max()} out of range", f"{low}..{high}")


class _StagedArrays:
    """Shared by both problems: list/tuple fields become arrays; the stage count."""

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, (list, tuple)):
                object.__setattr__(self, f.name, np.asarray(v))

    @property
    def n_stages(self) -> int:
        """Number of spatial stages N."""
        return int(np.asarray(self.stage_profile).shape[0])


@dataclass(frozen=True, eq=False)
class LongTermProblem(_StagedArrays):
    """Long-term (v, SoC) problem over N spatial stages (contract arrays).

    J[k, i, s] = min over (o, u) of stage_cost + J[k+1, j, s + dsoc] (linear in SoC).
    """

    v_grid: np.ndarray
    """Velocity grid [m/s], shape (nv,), uniform ascending from 0."""
    soc_grid: np.ndarray
    """SoC grid [-], shape (ns,), uniform ascending."""
    offset_min: int
    """Next-velocity offset of o = 0 [grid steps]: j = i + offset_min + o."""
    stage_cost: np.ndarray
    """Stage cost per (profile, i, o, u), shape (P, nv, no, nu); +inf = infeasible."""
    stage_dsoc: np.ndarray
    """SoC change over the stage per (profile, i, o, u) [-], shape (P, nv, no, nu)."""
    stage_profile: np.ndarray
    """Profile index of each stage, shape (N,), int."""
    v_max_index: np.ndarray
    """Highest admissible velocity index at each boundary, shape (N+1,), int (0 = stop line)."""
    terminal_cost: np.ndarray
    """Cost at the last boundary per (i, s), shape (nv, ns); +inf = infeasible."""
    stage_dt: np.ndarray | None = None
    """Optional travel time per (profile, i, o) [s], shape (P, nv, no): rollout reports time."""
    boundary_position_m: np.ndarray | None = None
    """Optional route position of each boundary [m], shape (N+1,)."""

    @property
    def shape(self) -> tuple[int, int]:
        """State grid shape (nv, ns)."""
        return (len(self.v_grid), len(self.soc_grid))

    def validate(self) -> LongTermProblem:
        """Check every array; raise ``ConfigError`` naming the bad argument. Returns self."""
        _validate_common(self, type(self).__name__, nt=1)
        return self


@dataclass(frozen=True, eq=False)
class ShortTermProblem(_StagedArrays):
    """Short-term (v, SoC, t) problem over N spatial stages (contract arrays).

    Adds to the long-term problem: a time grid, signal windows per boundary,
    waiting at v = 0 and the gap constraint to a predicted lead car.
    """

    v_grid: np.ndarray
    """Velocity grid [m/s], shape (nv,), uniform ascending from 0."""
    soc_grid: np.ndarray
    """SoC grid [-], shape (ns,), uniform ascending."""
    t_grid: np.ndarray
    """Time grid [s] (horizon time), shape (nt,), uniform ascending."""
    offset_min: int
    """Next-velocity offset of o = 0 [grid steps]: j = i + offset_min + o."""
    stage_cost: np.ndarray
    """Stage cost per (profile, i, o, u), shape (P, nv, no, nu); +inf = infeasible."""
    stage_dsoc: np.ndarray
    """SoC change over the stage per (profile, i, o, u) [-], shape (P, nv, no, nu)."""
    stage_dt: np.ndarray
    """Travel time over the stage per (profile, i, o) [s], shape (P, nv, no)."""
    stage_profile: np.ndarray
    """Profile index of each stage, shape (N,), int."""
    v_max_index: np.ndarray
    """Highest admissible velocity index at each boundary, shape (N+1,), int (0 = stop line)."""
    terminal_cost: np.ndarray
    """Cost at the last boundary per (i, s), shape (nv, ns); no time dependence."""
    boundary_position_m: np.ndarray
    """Route position of each boundary [m], shape (N+1,), non-decreasing."""
    window_start: np.ndarray
    """Start of the move windows per boundary [s], shape (N+1, W); -inf for no signal."""
    window_end: np.ndarray
    """End of the move windows per boundary [s], shape (N+1, W); +inf for no signal."""
    wait_cost: float | np.ndarray = math.inf
    """Cost of waiting one time step at v = 0 [cost units]; +inf disables waiting. A number
    (every boundary) or shape (N+1,): per boundary, +inf where the plan may not stand."""
    wait_dsoc: float = 0.0
    """SoC change of waiting one time step at v = 0 [-]."""
    has_lead: bool = False
    """Whether the gap constraint to a lead car applies."""
    lead_t0_s: float = 0.0
    """Time of the first lead sample [s] (horizon time)."""
    lead_dt_s: float = 0.1
    """Lead sample period [s]."""
    lead_position_m: np.ndarray | None = None
    """Predicted lead rear-bumper position [m], shape (nl,), same frame as boundary_position_m."""
    lead_speed_mps: np.ndarray | None = None
    """Predicted lead speed [m/s], shape (nl,)."""
    d0_m: float = 0.0
    """Standstill gap d0 [m]."""
    t_gap_s: float = 0.0
    """Time gap T_gap [s]."""
    a_max_mps2: float = 1.0
    """Acceleration bound a_max in the braking-distance term [m/s^2]."""
    b_max_mps2: float = 1.0
    """Deceleration bound b_max in the braking-distance term [m/s^2] (positive)."""
    gap_max_m: float = math.inf
    """Largest admissible gap (radar range) [m]."""
    time_shift_s: np.ndarray | None = None
    """Offset of each boundary's time grid [s], shape (N+1,), each in [0, dt) of the grid's
    step; None = all 0. Boundary k's node n sits at horizon time ``t_grid[n] + time_shift_s[k]``:
    ``window_start``/``window_end`` at k and the wait steps are in that frame, and a stage's
    ``stage_dt`` is its travel time plus ``time_shift_s[k] - time_shift_s[k+1]``; the gap
    constraint reads the lead at the true time (``tables.lead_ok_mask``). Why: the sweep's
    time interpolation needs both neighbour nodes feasible, so at a green's end each stage that
    ends between nodes rounds its arrival up to the next node; shifting every boundary's grid
    onto one drive's arrivals (``ecotai.control.alignment``) keeps that drive exact."""

    @property
    def shape(self) -> tuple[int, int, int]:
        """State grid shape (nv, ns, nt)."""
        return (len(self.v_grid), len(self.soc_grid), len(self.t_grid))

    def wait_cost_at(self, k: int) -> float:
        """Cost of one wait step at boundary ``k`` [cost units] (+inf: no waiting there)."""
        wc = np.asarray(self.wait_cost, float)
        return float(wc) if wc.ndim == 0 else float(wc[k])

    def validate(self) -> ShortTermProblem:
        """Check every array; raise ``ConfigError`` naming the bad argument. Returns self."""
        src = type(self).__name__
        t = _arr(self.t_grid, float)
        _check_grid(src, "t_grid", t)
        _validate_common(self, src, nt=t.size)
        n = self.n_stages
        nv = len(self.v_grid)
        p_, _, no, _ = np.shape(self.stage_cost)
        dt = _arr(self.stage_dt, float)
        _check_shape(src, "stage_dt", dt, (p_, nv, no), "(P, nv, no)")
        _check_no_nan(src, "stage_dt", dt)
        finite_move = np.isfinite(np.asarray(self.stage_cost, float)).any(axis=3)
        if np.any(finite_move & ~(np.isfinite(dt) & (dt >= 0))):
            idx = tuple(int(x) for x in np.argwhere(finite_move & ~(np.isfinite(dt) & (dt >= 0)))[0])
            raise ConfigError(src, "stage_dt", f"must be finite and >= 0 where a move is feasible (index {idx})")
        bp = _arr(self.boundary_position_m, float)
        _check_shape(src, "boundary_position_m", bp, (n + 1,), "(N+1,)")
        if not np.all(np.isfinite(bp)) or np.any(np.diff(bp) < 0):
            raise ConfigError(src, "boundary_position_m", "must be finite and non-decreasing")
        ws, we = _arr(self.window_start, float), _arr(self.window_end, float)
        if ws.ndim != 2 or ws.shape[0] != n + 1 or ws.shape[1] < 1:
            raise ConfigError(src, "window_start", f"shape {ws.shape} does not match (N+1={n + 1}, W>=1)")
        _check_shape(src, "window_end", we, ws.shape, "window_start's shape")
        _check_no_nan(src, "window_start", ws)
        _check_no_nan(src, "window_end", we)
        if np.any(we < ws):
            raise ConfigError(src, "window_end", "is before window_start in some window")
        wc = np.asarray(self.wait_cost, float)
        if wc.ndim == 1:
            _check_shape(src, "wait_cost", wc, (n + 1,), "(N+1,) or a number")
            _check_no_nan(src, "wait_cost", wc)
            if np.any(wc == -math.inf):
                raise ConfigError(src, "wait_cost", "must be > -inf")
        elif wc.ndim != 0:
            raise ConfigError(src, "wait_cost", f"must be a number or shape (N+1,), got shape {wc.shape}")
        elif math.isnan(float(wc)):
            raise ConfigError(src, "wait_cost", "is NaN")
        for name in ("wait_dsoc", "lead_t0_s", "lead_dt_s", "d0_m", "t_gap_s",
                     "a_max_mps2", "b_max_mps2", "gap_max_m"):
            val = getattr(self, name)
            try:
                val = float(val)
            except (TypeError, ValueError):
                raise ConfigError(src, name, f"must be a number, got {val!r}") from None
            if math.isnan(val):
                raise ConfigError(src, name, "is NaN")
        if self.time_shift_s is not None:
            sh = _arr(self.time_shift_s, float)
            _check_shape(src, "time_shift_s", sh, (n + 1,), "(N+1,)")
            if not np.all(np.isfinite(sh)):
                raise ConfigError(src, "time_shift_s", "must be finite")
            step = float(t[1] - t[0])
            if np.any(sh < 0.0) or np.any(sh >= step):
                k = int(np.argmax((sh < 0.0) | (sh >= step)))
                raise ConfigError(src, "time_shift_s", f"boundary {k}: {sh[k]:g} s is outside the time grid's step",
                                  f"0 <= shift < {step:g} s")
        if np.any(wc == -math.inf) or not math.isfinite(float(self.wait_dsoc)):
            raise ConfigError(src, "wait_cost/wait_dsoc", "wait_cost must be > -inf and wait_dsoc finite")
        if self.has_lead:
            lp, lv = _arr(self.lead_position_m, float), _arr(self.lead_speed_mps, float)
            if lp is None or lv is None:
                raise ConfigError(src, "lead_position_m", "has_lead is True but the lead arrays are missing")
            if lp.ndim != 1 or lp.size == 0:
                raise ConfigError(src, "lead_position_m", f"must be a non-empty 1-D array, got shape {lp.shape}")
            _check_shape(src, "lead_speed_mps", lv, lp.shape, "lead_position_m's shape")
            if not (np.all(np.isfinite(lp)) and np.all(np.isfinite(lv))):
                raise ConfigError(src, "lead_position_m", "lead arrays contain NaN or inf")
            if not float(self.lead_dt_s) > 0:
                raise ConfigError(src, "lead_dt_s", f"must be > 0, got {self.lead_dt_s}")
            if not (float(self.a_max_mps2) > 0 and float(self.b_max_mps2) > 0):
                raise ConfigError(src, "a_max_mps2/b_max_mps2", "must both be > 0")
            if float(self.d0_m) < 0 or float(self.t_gap_s) < 0:
                raise ConfigError(src, "d0_m/t_gap_s", "must be >= 0")
            if not float(self.gap_max_m) > 0:
                raise ConfigError(src, "gap_max_m", f"must be > 0, got {self.gap_max_m}")
        return self


def used_profiles(p):
    """(problem with only the stage profiles its stages use, the kept profile indices).

    The same problem for every sweep (the tables are indexed through ``stage_profile``);
    the derived tables are then built for the used profiles only.
    """
    prof = np.asarray(p.stage_profile)
    keep, remap = np.unique(prof, return_inverse=True)
    if keep.size == np.shape(p.stage_cost)[0]:
        return p, keep
    kw = dict(stage_cost=np.asarray(p.stage_cost)[keep], stage_dsoc=np.asarray(p.stage_dsoc)[keep],
              stage_profile=remap.astype(np.int32).reshape(prof.shape))
    if p.stage_dt is not None:
        kw["stage_dt"] = np.asarray(p.stage_dt)[keep]
    return replace(p, **kw), keep


def _validate_common(p, src: str, nt: int) -> None:
    v = _arr(p.v_grid, float)
    s = _arr(p.soc_grid, float)
    _check_grid(src, "v_grid", v, from_zero=True)
    _check_grid(src, "soc_grid", s)
    nv, ns = v.size, s.size
    if nv * ns * nt > MAX_STATES:
        raise ConfigError(src, "v_grid/soc_grid" + ("/t_grid" if nt > 1 else ""),
                          f"{nv} x {ns}" + (f" x {nt}" if nt > 1 else "") + f" = {nv * ns * nt} states per stage",
                          f"< 2^31 = {MAX_STATES + 1}")
    try:
        om = int(p.offset_min)
    except (TypeError, ValueError):
        raise ConfigError(src, "offset_min", f"must be an integer, got {p.offset_min!r}") from None
    if om != p.offset_min:
        raise ConfigError(src, "offset_min", f"must be an integer, got {p.offset_min!r}")
    c = _arr(p.stage_cost, float)
    if c.ndim != 4 or min(c.shape) == 0:
        raise ConfigError(src, "stage_cost", f"must be a non-empty 4-D array (P, nv, no, nu), got shape {c.shape}")
    if c.shape[1] != nv:
        raise ConfigError(src, "stage_cost", f"shape {c.shape} does not match (P, nv={nv}, no, nu)")
    _check_no_nan(src, "stage_cost", c)
    if np.any(c == -np.inf):
        raise ConfigError(src, "stage_cost", "contains -inf", "finite or +inf")
    d = _arr(p.stage_dsoc, float)
    _check_shape(src, "stage_dsoc", d, c.shape, "stage_cost's shape (P, nv, no, nu)")
    bad = np.isfinite(c) & ~np.isfinite(d)
    if np.any(bad):
        idx = tuple(int(x) for x in np.argwhere(bad)[0])
        raise ConfigError(src, "stage_dsoc", f"NaN or inf where stage_cost is finite (index {idx})")
    n = np.asarray(p.stage_profile).shape[0] if np.ndim(p.stage_profile) == 1 else -1
    if n < 1:
        raise ConfigError(src, "stage_profile", f"must be a non-empty 1-D int array, got shape {np.shape(p.stage_profile)}")
    _check_int_array(src, "stage_profile", np.asarray(p.stage_profile), (n,), 0, c.shape[0] - 1)
    _check_int_array(src, "v_max_index", np.asarray(p.v_max_index), (n + 1,), 0, nv - 1)
    tc = _arr(p.terminal_cost, float)
    _check_shape(src, "terminal_cost", tc, (nv, ns), "(nv, ns)")
    _check_no_nan(src, "terminal_cost", tc)
    if isinstance(p, LongTermProblem):
        if p.stage_dt is not None:
            dt = _arr(p.stage_dt, float)
            _check_shape(src, "stage_dt", dt, c.shape[:3], "(P, nv, no)")
            _check_no_nan(src, "stage_dt", dt)
        if p.boundary_position_m is not None:
            _check_shape(src, "boundary_position_m", _arr(p.boundary_position_m, float), (n + 1,), "(N+1,)")


@dataclass(frozen=True, eq=False)
class LongTermSolution:
    """Result of ``solve_longterm``."""

    J: np.ndarray
    """Cost-to-go, shape (N+1, nv, ns); +inf = infeasible."""
    policy: np.ndarray
    """Argmin control o * nu + u, shape (N, nv, ns), int32; -1 = infeasible."""
    backend: str = "numpy"
    """Backend that computed it (e.g. ``x64``, ``cuda``, ``numpy``)."""
    solve_s: float = 0.0
    """Wall time of the solve [s] (including transfers)."""


@dataclass(frozen=True, eq=False)
class ShortTermSolution:
    """Result of ``solve_shortterm``."""

    J: np.ndarray
    """Cost-to-go, shape (N+1, nv, ns, nt); +inf = infeasible."""
    policy: np.ndarray
    """Argmin control o * nu + u, shape (N, nv, ns, nt), int32; -1 infeasible, -2 wait."""
    backend: str = "numpy"
    """Backend that computed it (e.g. ``x64``, ``cuda``, ``numpy``)."""
    solve_s: float = 0.0
    """Wall time of the solve [s] (including transfers)."""
    reach: object = None
    """The ``ecotai.kernels.reach.ReachSet`` swept when solved from a start state (J is exact
    on its nodes and +inf elsewhere); None for a full sweep."""

    @property
    def states_swept(self) -> int:
        """(i, s, t) states the sweep evaluated (all N x nv x ns x nt for a full sweep)."""
        if self.reach is not None:
            return self.reach.states_swept
        n, nv, ns, nt = self.policy.shape
        return n * nv * ns * nt
