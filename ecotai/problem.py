"""Problem builder: vehicle + route + signal timing + lead prediction -> kernel arrays.

The DP kernels (``ecotai.kernels``) know nothing of cars. This module turns
plain data — a stage model of the powertrain (``quasi_static``/``standstill``
of ``ecotai.vehicle``), the route (length, speed-limit/grade segments, stop
signs, signal positions), green windows and a lead-car prediction — into the
arrays of the *kernel array contract* (docs/INTERFACES.md):

- grids ``v_grid`` [m/s] (uniform from 0), ``soc_grid`` [-] (uniform), BSG
  torque levels [N m] spanning the BSG's generating..motoring limits;
- profile-indexed ``stage_cost[P, nv, no, nu] = γ·fuel_g + (1−γ)·dt_s``
  (+inf = infeasible: torque limits, comfort acceleration bounds, 0→0 moves),
  ``stage_dsoc[P, nv, no, nu]``, ``stage_dt[P, nv, no]`` [s];
- ``stage_profile[N]``, ``v_max_index[N+1]`` (speed limits, 0 at stop lines);
- short-term extras (signal windows, waiting, lead arrays, terminal cost) are
  assembled in :mod:`ecotai.control.planner` from the pieces here; every DP's stage
  cost is :func:`stage_cost`.

Spatial boundaries of the whole route (``RouteGrid``) are a uniform Δd grid
with the exact positions of stop lines, signals and segment changes inserted,
so that a stop line is always a boundary and no stage straddles a grade or
speed-limit change. The short-term horizon reuses these boundaries, so its
last boundary coincides with a long-term boundary and J_LT needs no spatial
interpolation.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ecotai.config import param
from ecotai.errors import ConfigError, EcotaiError

#: (v0 [m/s], v1 [m/s], dd [m], grade [-], bsg_torque [N m]) arrays ->
#: (fuel_g, dt_s, dsoc, feasible) arrays of the broadcast shape.
StageModel = Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
#: duration [s] -> (fuel_g, dsoc) at standstill (engine off, auxiliary load).
StandstillModel = Callable[[float], tuple[float, float]]


@dataclass(frozen=True)
class ProblemSettings:
    """Grids, cost weight and comfort bounds of the eco-driving DP."""

    gamma: float = param(0.8, "-", low=0.0, high=1.0)
    """Weight of fuel against time: stage cost = γ·fuel_g + (1−γ)·dt_s; higher saves fuel at
    the price of travel time (docs/controller.md has the measured trade-off) [-]."""
    dv_mps: float = param(0.5, "m/s", low=0.05, high=5.0)
    """Velocity grid spacing [m/s]; the grid runs from 0 to the route's top speed limit."""
    ns: int = param(11, "-", low=2, high=401)
    """Number of SoC grid points [-]."""
    soc_halfspan: float = param(0.06, "-", low=0.005, high=0.5)
    """SoC grid half-width around the trip's start SoC, clipped to the battery window [-]."""
    nu: int = param(5, "-", low=1, high=41)
    """Number of BSG torque levels, from the generating to the motoring limit [-]."""
    bsg_relative: bool = param(True)
    """BSG level u is a fraction (−1..1) of the limit at the stage's engine speed (True) or a
    fixed crank torque between the peak limits (False) [-]."""
    bsg_limit_use: float = param(0.95, "-", low=0.1, high=1.0)
    """Share of the speed-dependent BSG limit the extreme relative levels use [-]."""
    dd_m: float = param(10.0, "m", low=1.0, high=100.0)
    """Nominal stage length Δd [m]."""
    min_stage_m: float = param(3.0, "m", low=0.1, high=50.0)
    """Grid points closer than this to an inserted event position are dropped [m]."""
    accel_max_mps2: float = param(1.5, "m/s^2", low=0.1, high=5.0)
    """Comfort acceleration bound [m/s^2]."""
    decel_max_mps2: float = param(2.0, "m/s^2", low=0.1, high=8.0)
    """Comfort deceleration bound (positive number) [m/s^2]."""
    accel_cell_fraction: float = param(0.0, "-", low=0.0, high=1.0)
    """A speed-up to grid speed v1 is within the comfort acceleration bound when the bound
    reaches v1 less this fraction of a grid step (``reach_accel``; 0 = tested at v1 itself).
    Tested at v1, a Δd stage adds one ``dv_mps`` step wherever two would exceed the bound, so
    from about 7.5 m/s up a plan accelerates at about v·dv/Δd, below the bound (0.76 m/s² at
    15 m/s against 1.5), and its launch from standstill to 22 m/s takes 230 m against the
    bound's 161 m: the plan expects to arrive later than the car (whose tracker rises at the
    bound) does. At 0.5 the plan's launch follows the continuous bound (160 m), single stages
    up to half a step beyond it, the tracker's rate limit keeping the car inside the bound.
    Off by default: in closed loop, plans that count on the quicker launch spend more fuel
    than the time they gain (docs/controller.md, "Seventeenth session"). Braking is always
    tested at v1: the tracker follows a planned stop's own rate where it is faster than the
    bound (``TrackerSettings.rate_down_factor``), so a stage braking beyond it would reach the
    car [-]."""
    accel_weight: float = param(0.05, "1/(m/s^2)^2/s", low=0.0, high=10.0)
    """Smoothness term added to the stage cost: accel_weight·a²·dt; breaks near-ties between
    neighbouring grid speeds so that successive plans do not flip [cost/((m/s²)² s)]."""
    speed_margin_mps: float = param(0.0, "m/s", low=0.0, high=5.0)
    """Planned speeds stay this far below the speed limit [m/s]."""
    stop_setback_m: float = param(2.0, "m", low=0.0, high=10.0)
    """Stop-line boundaries sit this far before the painted line (tracking margin) [m]."""
    sail: bool = param(False)
    """Sailing (engine-off coasting, issue 16) as one more control of every move: a move may be
    driven with the engine off and the driveline open where it decelerates at least at the
    sailing coast-down (``quasi_static(..., sail=True)``, the friction brakes taking the rest)
    inside the vehicle's sail speed and grade windows; no fuel, the auxiliary load from the
    battery, plus a share of the restart cost (``sail_restart_amortise_s``). Off: the
    tables, plans and commands of the car before the sail decision [-]."""
    sail_restart_amortise_s: float = param(10.0, "s", low=0.1, high=600.0)
    """The cost of leaving a sail (a BSG restart and idle fuel over the re-engagement delay) is
    charged on every sail stage, the share dt_s / this (at most one whole restart per stage):
    the tables hold no mode state, so a sail is assumed to last this long; a shorter sail pays
    less than its restart, a longer one more [s]."""
    sail_end_tolerance_mps: float = param(0.25, "m/s", low=0.0, high=2.0)
    """A sail move is feasible where its end speed is at most this above the end speed the
    sailing coast-down reaches (0 = strictly at or below it, the friction brakes taking the
    rest). The velocity grid cannot hold a glide: at 15 m/s and Δd = 10 m one grid step down is
    a 0.74 m/s² deceleration, five times the coast-down (≈ 0.14 m/s²), so strictly every sail
    move brakes and the overrun (no fuel, regeneration) is always cheaper — the DP never sails
    (measured, docs/vehicle.md). Within the tolerance (default half a grid step) the kinetic energy the
    glide loses below the move's end speed is charged as fuel (``sail_deficit_g_per_kj``), so
    a sail move ends on the grid without pretending the car keeps its speed for free; the
    re-plan from the measured speed corrects the rest every control period [m/s]."""
    sail_deficit_g_per_kj: float = param(0.1, "g/kJ", low=0.0, high=1.0)
    """Fuel charged per kJ of kinetic energy a sail move within ``sail_end_tolerance_mps`` loses
    below its end speed: the energy the engine would have to put back, at 360 g/kWh at the
    wheels. The engine's best is 241 g/kWh (270 through a ~90 % gearbox, 0.075 g/kJ), but it
    rarely puts the energy back at its best point; at 0.075 the plans sail more, in shorter
    sails (docs/vehicle.md) [g/kJ]."""
    soc_deficit_price: float = param(50.0, "-", low=0.0, high=1000.0)
    """A plan that ends the route below the start SoC pays this many times the fuel the deficit
    is worth (``ecotai.cycles.soc_fuel_value_g``, the SoC correction the results are scored
    with), weighted by γ; 0 = the hard charge-sustaining terminal (+inf below the start). Why
    priced: the plant's SoC lies between the grid's nodes and the sweep interpolates, so a car
    a few joules below the start near the route's end read the node below it, which can no
    longer climb a whole grid step in the stages left: no plan, and the emergency fallback
    drove the last metres. Why so high: far above what recharging costs (about 1), the plans
    recharge wherever they can, as under the hard terminal; a price near 1 lets them end just
    below the start, which changes every plan's use of the battery (docs/controller.md) [-]."""
    soc_surplus_credit: float = param(0.0, "-", low=0.0, high=1.0)
    """A plan that ends the route above the start SoC is credited this share of the fuel the
    surplus is worth (``ecotai.cycles.soc_fuel_value_g``), weighted by γ (0 = a surplus is worth
    nothing to the plan). Why: without it, energy banked above the start SoC (regeneration
    downhill, at a stop) is worth nothing to the plan, so it spends it on the 12 V load while
    sailing or brakes it away by friction, while the SoC-corrected fuel the trip is scored with
    credits it. Why a share, not the whole value: the value assumes an engine at 30 %, and at its
    best points the engine charges for less, so the whole credit let the plan buy SoC with fuel
    (it charged by engine); at half the value banking pays only where the energy is free. Off
    in the eco controller: at 0.5 the fuel saving moved by less than the spread between trips,
    up on some studies and down on others (docs/controller.md) [-]."""
    exit_length_m: float = param(200.0, "m", low=0.0, high=5000.0)
    """The road goes on past the route's end: the long-term terminal cost is the cost-to-go over
    an exit this long (the last segment's limit and grade) that ends within one velocity step
    of that limit, charge-sustaining. 0 = any admissible end speed is free — the plan then
    coasts out of the route and banks kinetic energy no trip is charged for [m]."""

    def validate(self, source: str) -> None:
        if self.min_stage_m >= self.dd_m:
            raise ConfigError(source, "min_stage_m", f"{self.min_stage_m:g} m must be below dd_m = {self.dd_m:g} m",
                              f"< {self.dd_m:g} m")


@dataclass(frozen=True)
class RouteData:
    """The route as plain data (route positions in metres from the start)."""

    length_m: float
    """Route length [m]."""
    segments: tuple[tuple[float, float, float, float], ...]
    """(start_m, end_m, speed_limit_mps, grade) covering [0, length_m]."""
    stop_signs_m: tuple[float, ...] = ()
    """Stop-line positions of stop signs [m]."""
    signals_m: tuple[float, ...] = ()
    """Stop-line positions of signalized intersections [m]."""

    def speed_limit_at(self, x_m: float) -> float:
        """Speed limit of the segment containing x_m [m/s]."""
        for a, b, lim, _ in self.segments:
            if a <= x_m < b:
                return lim
        return self.segments[-1][2]

    def grade_at(self, x_m: float) -> float:
        """Grade (rise over run) of the segment containing x_m [-]."""
        for a, b, _, g in self.segments:
            if a <= x_m < b:
                return g
        return self.segments[-1][3]

    def validate(self, source: str = "scenario") -> None:
        """Reject settings no plan can satisfy (before any simulation starts)."""
        if not (self.length_m > 0 and math.isfinite(self.length_m)):
            raise ConfigError(source, "length_m", f"{self.length_m!r} is not a positive length", "> 0")
        if not self.segments:
            raise ConfigError(source, "segments", "no segments")
        for n, (a, b, lim, g) in enumerate(self.segments):
            if not (lim > 0 and math.isfinite(lim)):
                raise ConfigError(
                    source, f"segments[{n}].speed_limit_mps",
                    f"{lim!r}: a speed limit of 0 leaves no feasible plan", "> 0")
            if b <= a:
                raise ConfigError(source, f"segments[{n}]", f"end {b} <= start {a}")
            if not abs(g) < 0.3:
                raise ConfigError(source, f"segments[{n}].grade", f"{g!r} is out of range", "-0.3 < grade < 0.3")
        for name, xs in (("stop_signs", self.stop_signs_m), ("signals", self.signals_m)):
            for n, x in enumerate(xs):
                if not 0.0 <= x <= self.length_m:
                    raise ConfigError(source, f"{name}[{n}].position_m", f"{x} is off the route",
                                      f"0 <= position_m <= {self.length_m:g}")


def route_from_scenario(scenario) -> RouteData:
    """Plain route data from an ``ecotai.scenario.Scenario``."""
    segs = []
    for s in scenario.segments:
        if isinstance(s, tuple):
            a, b, lim, g = s
        else:
            a, b, lim, g = s.start_m, s.end_m, s.speed_limit_mps, s.grade
        segs.append((float(a), float(b), float(lim), float(g)))
    stops = []
    for s in scenario.stop_signs:
        stops.append(float(s if isinstance(s, (int, float)) else s.position_m))
    return RouteData(
        length_m=float(scenario.length_m),
        segments=tuple(segs),
        stop_signs_m=tuple(sorted(stops)),
        signals_m=tuple(sorted(float(s.position_m) for s in scenario.signals)),
    )


@dataclass(frozen=True)
class Grids:
    """State and control grids shared by the long- and short-term problems."""

    v_grid: np.ndarray
    """Velocity grid, uniform ascending from 0 [m/s]."""
    soc_grid: np.ndarray
    """SoC grid, uniform [-]."""
    bsg_levels_nm: np.ndarray
    """BSG crankshaft torque of each level u at the peak limits (+ motoring, − generating) [N m]."""
    bsg_fractions: np.ndarray | None = None
    """With relative levels: fraction of the speed-dependent limit of each level u (−1..1)."""
    offset_min: int = 0
    """Next-velocity offset of o = 0: j = i + offset_min + o."""
    no: int = 1
    """Number of next-velocity offsets."""
    sail: bool = False
    """One more control after the BSG levels: sailing (``ProblemSettings.sail``)."""

    @property
    def dv(self) -> float:
        return float(self.v_grid[1] - self.v_grid[0])

    @property
    def n_controls(self) -> int:
        """Controls per move: the BSG levels, plus the sail level when ``sail`` [-]."""
        return len(self.bsg_levels_nm) + int(self.sail)

    @property
    def sail_level(self) -> int | None:
        """Index u of the sail control (the last), None without it."""
        return len(self.bsg_levels_nm) if self.sail else None


#: ``stage_bsg_nm`` / ``Trajectory.bsg_torque_nm`` of a sail control: not a torque, the
#: command to sail (engine off, driveline open) [-].
SAIL_NM = float("nan")


def is_sail(bsg_torque_nm) -> bool:
    """A BSG command that means sailing (``SAIL_NM``) [-]."""
    return bsg_torque_nm is not None and math.isnan(bsg_torque_nm)


def make_grids(settings: ProblemSettings, v_top_mps: float, soc_start: float,
               soc_bounds: tuple[float, float], bsg_limits_nm: tuple[float, float],
               max_stage_m: float) -> Grids:
    """Grids for a trip.

    v_top_mps: highest speed any boundary admits [m/s]; soc_start: the trip's
    start SoC, placed on a grid node (so the charge-sustaining terminal
    constraint SoC >= start is exact); soc_bounds: battery SoC window;
    bsg_limits_nm: (generating limit < 0, motoring limit > 0) at the crank;
    max_stage_m: longest stage, which sets the reachable velocity offsets.
    """
    if not v_top_mps > 0:
        raise EcotaiError(f"top speed {v_top_mps} m/s: no speed can be planned (allowed: > 0)")
    dv = settings.dv_mps
    nv = int(math.ceil(v_top_mps / dv - 1e-9)) + 1
    v_grid = np.arange(nv) * dv
    lo, hi = soc_bounds
    if not lo < soc_start < hi:
        soc_start = min(max(soc_start, lo), hi)
    ds = 2 * settings.soc_halfspan / (settings.ns - 1)
    k_lo = min(int(math.floor((soc_start - lo) / ds + 1e-9)), (settings.ns - 1) // 2)
    soc_grid = soc_start + (np.arange(settings.ns) - k_lo) * ds
    gen, mot = bsg_limits_nm
    if settings.nu == 1 or (gen == 0 and mot == 0):
        levels = np.zeros(1)
    else:
        levels = np.linspace(gen, mot, settings.nu)
        # keep an exact zero-torque level (pure engine) when the span crosses 0
        k0 = int(np.argmin(np.abs(levels)))
        levels[k0] = 0.0
    up = math.sqrt(2 * settings.accel_max_mps2 * max_stage_m) + settings.accel_cell_fraction * dv
    down = math.sqrt(2 * settings.decel_max_mps2 * max_stage_m)
    off_max = min(int(math.ceil(up / dv)), nv - 1)
    off_min = -min(int(math.ceil(down / dv)), nv - 1)
    fr = None
    if settings.bsg_relative and len(levels) > 1:
        fr = np.where(levels < 0, levels / min(gen, -1e-9), levels / max(mot, 1e-9))
        fr = np.where(levels < 0, -np.abs(fr), np.abs(fr)) * settings.bsg_limit_use
    return Grids(v_grid=v_grid, soc_grid=soc_grid, bsg_levels_nm=levels, bsg_fractions=fr,
                 offset_min=off_min, no=off_max - off_min + 1, sail=settings.sail)


def reach_accel(settings: ProblemSettings, dv_mps: float, v0, v1, dd_m):
    """The acceleration the comfort bounds are tested on for the move v0 -> v1 over ``dd_m``
    [m/s^2]: a speed-up to the low edge of v1's grid cell (v1 less ``accel_cell_fraction`` of
    ``dv_mps``, not below v0), the move's own (v1² − v0²) / (2·dd) otherwise."""
    v0 = np.asarray(v0, float)
    v1 = np.asarray(v1, float)
    accel = (v1**2 - v0**2) / (2 * dd_m)
    low = np.maximum(v1 - settings.accel_cell_fraction * dv_mps, v0)
    return np.where(v1 > v0, (low**2 - v0**2) / (2 * dd_m), accel)


def bsg_torques(model: StageModel, grids: Grids, v0, v1, dd, grade) -> np.ndarray:
    """Crank BSG torque of every level for the moves (v0, v1, dd, grade) [..., nu] [N m].

    Fixed levels, or with relative levels the fraction times the generating /
    motoring limit at the move's engine speed (``model.bsg_limits``).
    """
    shape = np.broadcast_shapes(np.shape(v0), np.shape(v1), np.shape(dd), np.shape(grade))
    if grids.bsg_fractions is None or not hasattr(model, "bsg_limits"):
        return np.broadcast_to(grids.bsg_levels_nm, shape + (len(grids.bsg_levels_nm),))
    gen, mot = model.bsg_limits(*(np.broadcast_to(a, shape) for a in (v0, v1, dd, grade)))
    f = grids.bsg_fractions
    return np.where(f < 0, -f * np.asarray(gen)[..., None], f * np.asarray(mot)[..., None])


def sail_moves(model: StageModel, settings: ProblemSettings, v0, v1, dd, grade):
    """The sail control of the moves (v0, v1, dd, grade): ``(fuel_g, dt_s, dsoc, feasible)`` of the
    broadcast shape. Fuel and dsoc hold the restart's share ``dt_s / sail_restart_amortise_s``
    (at most one restart) on top of the sail itself (no fuel, the auxiliary load); infeasible
    everywhere when the model cannot sail (no ``model.sail``)."""
    shape = np.broadcast_shapes(*(np.shape(a) for a in (v0, v1, dd, grade)))
    sail = getattr(model, "sail", None)
    if sail is None:
        return np.full(shape, np.inf), np.full(shape, np.inf), np.zeros(shape), np.zeros(shape, bool)
    args = [np.broadcast_to(a, shape) for a in (v0, v1, dd, grade)]
    fuel, dt, dsoc, feas = (np.asarray(a) for a in sail(*args))
    feas = np.asarray(feas, bool)
    if settings.sail_end_tolerance_mps > 0 and hasattr(model, "sail_coast_end"):
        # within the tolerance above the coast-down's end speed: feasible, the kinetic energy
        # below the end speed charged as fuel
        v1c, m_eff = model.sail_coast_end(args[0], args[2], args[3])
        short = (args[1] - v1c > 1e-9) & (args[1] - v1c <= settings.sail_end_tolerance_mps) & (v1c > 0)
        coast_ok = np.asarray(sail(args[0], np.maximum(v1c - 1e-3, 1e-3), args[2], args[3])[3], bool)
        tol = short & coast_ok & ~feas & np.isfinite(dt)
        e_kj = 0.5 * m_eff * np.maximum(args[1] ** 2 - v1c**2, 0.0) / 1e3
        fuel = np.where(tol, fuel + settings.sail_deficit_g_per_kj * e_kj, fuel)
        feas = feas | tol
    r_fuel, r_dsoc = model.sail_restart()
    share = np.minimum(np.where(np.isfinite(dt), dt, 0.0) / settings.sail_restart_amortise_s, 1.0)
    return fuel + share * r_fuel, dt, dsoc + share * r_dsoc, np.asarray(feas, bool)


def stage_cost(settings: ProblemSettings, fuel_g, dt_s, accel_mps2=None, time_weight: float = 1.0):
    """The stage cost of every DP — long-term tables, short-term first stage, a stop behind a
    standing lead: γ·fuel_g + (1−γ)·time_weight·dt_s, plus the smoothness term
    ``accel_weight``·a²·dt_s when ``accel_mps2`` is given (non-finite dt adds no smoothness) [-].

    time_weight < 1 discounts time where arriving sooner saves no trip time.
    """
    g = settings.gamma
    cost = g * fuel_g + (1 - g) * time_weight * dt_s
    if accel_mps2 is not None:
        cost = cost + settings.accel_weight * accel_mps2**2 * np.where(np.isfinite(dt_s), dt_s, 0.0)
    return cost


@dataclass
class ProfileTables:
    """Stage tables for a list of (length, grade) profiles."""

    stage_cost: np.ndarray
    """[P, nv, no, nu] γ·fuel_g + (1−γ)·dt_s, +inf infeasible."""
    stage_dsoc: np.ndarray
    """[P, nv, no, nu] SoC change over the stage [-]."""
    stage_dt: np.ndarray
    """[P, nv, no] travel time over the stage [s] (+inf for 0→0)."""
    stage_fuel_g: np.ndarray
    """[P, nv, no, nu] fuel over the stage [g] (for reporting plans)."""
    stage_bsg_nm: np.ndarray
    """[P, nv, no, nu] BSG crank torque of each level [N m] (what the plan commands); the sail
    control (``Grids.sail_level``) holds ``SAIL_NM``."""


def stage_tables(model: StageModel, grids: Grids, settings: ProblemSettings,
                 lengths_m: Sequence[float], grades: Sequence[float]) -> ProfileTables:
    """Evaluate the stage model for every (profile, v, offset, BSG level).

    Infeasible (+inf cost): next velocity off the grid, a 0→0 move, an
    acceleration outside [−decel_max, accel_max], or what the powertrain
    model marks infeasible (torque, speed, battery limits).
    """
    v = grids.v_grid
    nv, no = len(v), grids.no
    dd = np.asarray(lengths_m, float)[:, None, None, None]
    gr = np.asarray(grades, float)[:, None, None, None]
    i = np.arange(nv)[:, None]
    j = i + grids.offset_min + np.arange(no)[None, :]
    in_grid = (j >= 0) & (j < nv)
    jc = np.clip(j, 0, nv - 1)
    v0 = v[i][None, :, :, None] * np.ones((1, 1, no, 1))
    v1 = v[jc][None, :, :, None]
    v1_eval = np.where((v0 == 0) & (v1 == 0), 0.1, v1)
    u = bsg_torques(model, grids, v0[..., 0], v1_eval[..., 0], dd[..., 0], gr[..., 0])
    accel = (v1**2 - v0**2) / (2 * dd)
    ok = (in_grid[None, :, :, None]
          & ~((v0 == 0) & (v1 == 0))
          & (reach_accel(settings, grids.dv, v0, v1, dd) <= settings.accel_max_mps2 + 1e-9)
          & (accel >= -settings.decel_max_mps2 - 1e-9))
    # evaluate the model only at moving, finite combinations (0->0 gives dt = inf)
    shape = np.broadcast_shapes(dd.shape, v0.shape, v1.shape, u.shape)
    fuel, dt, dsoc, feas = model(np.broadcast_to(v0, shape), np.broadcast_to(v1_eval, shape),
                                 np.broadcast_to(dd, shape), np.broadcast_to(gr, shape),
                                 np.broadcast_to(u, shape))
    fuel = np.asarray(fuel, float)
    dt = np.asarray(dt, float)
    dsoc = np.asarray(dsoc, float)
    u = np.broadcast_to(u, shape)
    if grids.sail:  # one more control: sailing (its BSG entry is SAIL_NM)
        sf, sdt, sds, sok = sail_moves(model, settings, v0, v1_eval, dd, gr)
        fuel, dt, dsoc = (np.concatenate([a, np.broadcast_to(b, shape[:3] + (1,))], axis=-1)
                          for a, b in ((fuel, sf), (dt, sdt), (dsoc, sds)))
        feas = np.concatenate([np.asarray(feas, bool), np.broadcast_to(sok, shape[:3] + (1,))], axis=-1)
        u = np.concatenate([u, np.full(shape[:3] + (1,), SAIL_NM)], axis=-1)
        shape = u.shape
    ok = ok & np.asarray(feas, bool) & np.isfinite(fuel) & np.isfinite(dt) & np.isfinite(dsoc)
    cost = np.where(ok, stage_cost(settings, fuel, dt, accel), np.inf)
    dsoc = np.where(ok, dsoc, 0.0)
    # travel time does not depend on the BSG level: take it from the first level
    dt_kin = 2 * dd[..., 0] / np.maximum(v0[..., 0] + v1[..., 0], 1e-12)
    dt_out = np.where(in_grid[None] & ~((v0[..., 0] == 0) & (v1[..., 0] == 0)),
                      np.broadcast_to(dt_kin, ok.shape[:3]), np.inf)
    return ProfileTables(stage_cost=cost, stage_dsoc=dsoc, stage_dt=dt_out,
                         stage_fuel_g=np.where(ok, fuel, np.inf),
                         stage_bsg_nm=np.where(ok, u, 0.0))


@dataclass
class RouteGrid:
    """Spatial boundaries of the whole route with per-stage profiles and speed caps."""

    boundary_position_m: np.ndarray
    """[N+1] boundary positions, 0 .. length [m]."""
    stage_length_m: np.ndarray
    """[N] stage lengths [m]."""
    stage_grade: np.ndarray
    """[N] grade of each stage [-]."""
    stage_profile: np.ndarray
    """[N] int32 profile index of each stage."""
    profile_length_m: np.ndarray
    """[P] length of each profile [m]."""
    profile_grade: np.ndarray
    """[P] grade of each profile [-]."""
    speed_cap_mps: np.ndarray
    """[N+1] highest admissible speed at each boundary [m/s] (0 at stop lines)."""
    limit_cap_mps: np.ndarray
    """[N+1] the same from speed limits alone (a stop sign already served) [m/s]."""
    stop_boundaries: tuple[int, ...] = ()
    """Boundary indices of stop-sign stop lines."""
    signal_boundaries: tuple[int, ...] = ()
    """Boundary indices of signal stop lines (same order as RouteData.signals_m)."""
    index_of: dict = field(default_factory=dict)
    """Exact event position [m] -> boundary index."""

    def v_max_index(self, grids: Grids, k_from: int = 0, k_to: int | None = None,
                    served: tuple[int, ...] = ()) -> np.ndarray:
        """int32 grid index cap per boundary (k_from..k_to inclusive); stop boundaries in
        ``served`` (stop signs already stopped at) are capped by the speed limit only."""
        caps = self.speed_cap_mps.copy()
        for k in served:
            caps[k] = self.limit_cap_mps[k]
        caps = caps[k_from:(None if k_to is None else k_to + 1)]
        idx = np.floor(caps / grids.dv + 1e-6).astype(np.int32)
        return np.minimum(idx, len(grids.v_grid) - 1).astype(np.int32)


def build_route_grid(route: RouteData, settings: ProblemSettings) -> RouteGrid:
    """Boundaries: a Δd grid plus exact stop-line, signal and segment-change positions."""
    route.validate()
    L = route.length_m
    back = settings.stop_setback_m
    stop_at = [max(0.0, x - back) for x in route.stop_signs_m]
    sig_at = [max(0.0, x - back) for x in route.signals_m]
    events = {0.0, L}
    events.update(stop_at)
    events.update(sig_at)
    for a, b, _, _ in route.segments:
        if 0 < a < L:
            events.add(a)
        if 0 < b < L:
            events.add(b)
    ev = np.array(sorted(events))
    grid = np.arange(0.0, L, settings.dd_m)
    keep = [x for x in grid if np.min(np.abs(ev - x)) >= settings.min_stage_m]
    pos = np.array(sorted(set(keep) | set(ev.tolist())))
    # two events closer than min_stage_m remain (both are needed exactly)
    length = np.diff(pos)
    mid = 0.5 * (pos[:-1] + pos[1:])
    grade = np.array([route.grade_at(x) for x in mid])
    keys = [(round(float(a), 3), round(float(g), 6)) for a, g in zip(length, grade, strict=True)]
    uniq = sorted(set(keys))
    pidx = {k: n for n, k in enumerate(uniq)}
    prof = np.array([pidx[k] for k in keys], dtype=np.int32)
    lim = np.array([route.speed_limit_at(x) for x in mid]) - settings.speed_margin_mps
    cap = np.empty(len(pos))
    cap[0] = lim[0]
    cap[-1] = lim[-1]
    cap[1:-1] = np.minimum(lim[:-1], lim[1:])
    limit_cap = cap.copy()
    index_of = {float(x): int(np.argmin(np.abs(pos - x))) for x in ev}
    stops = tuple(index_of[float(x)] for x in stop_at)
    for k in stops:
        cap[k] = 0.0
    sig = tuple(index_of[float(x)] for x in sig_at)
    return RouteGrid(boundary_position_m=pos, stage_length_m=length, stage_grade=grade,
                     stage_profile=prof, profile_length_m=np.array([k[0] for k in uniq]),
                     profile_grade=np.array([k[1] for k in uniq]), speed_cap_mps=cap,
                     limit_cap_mps=limit_cap, stop_boundaries=stops, signal_boundaries=sig,
                     index_of=index_of)


# ---------------------------------------------------------------- vehicle adapters

def vehicle_stage_model(params) -> StageModel:
    """The stage model of ``ecotai.vehicle``'s ``quasi_static`` for ``params``."""
    from ecotai.vehicle.bsg import crank_torque_limits_nm
    from ecotai.vehicle.quasistatic import quasi_static

    def model(v0, v1, dd, grade, bsg):
        r = quasi_static(params, v0, v1, dd, grade, bsg, blend=True)  # as the plant applies it
        return r.fuel_g, r.dt_s, r.dsoc, r.feasible

    def bsg_limits(v0, v1, dd, grade):
        """(generating < 0, motoring > 0) crank limits at the move's engine speed [N m]."""
        r = quasi_static(params, v0, v1, dd, grade, 0.0)
        mot, gen = crank_torque_limits_nm(params.bsg, r.engine_speed_rpm)
        return -np.asarray(gen), np.asarray(mot)

    def sail(v0, v1, dd, grade):
        """The moves sailing: ``(fuel_g, dt_s, dsoc, feasible)``; feasible where the car can sail
        (coast-down or harder, the brakes taking the rest) and both ends and the grade lie in
        the sail windows of ``params.sail``."""
        r = quasi_static(params, v0, v1, dd, grade, 0.0, sail=True)
        s = params.sail
        inside = ((np.minimum(v0, v1) >= s.min_speed_mps - 1e-9) & (np.maximum(v0, v1) <= s.max_speed_mps + 1e-9)
                  & (grade >= s.min_grade - 1e-9) & (grade <= s.max_grade + 1e-9))
        return r.fuel_g, r.dt_s, r.dsoc, r.feasible & inside

    def sail_restart():
        """``(fuel_g, dsoc)`` of leaving a sail: the BSG restart plus the engine idling over the
        re-engagement delay (``plant``)."""
        from ecotai.vehicle.powertrain import open_driveline, restart_cost

        f, d = restart_cost(params, params.ecm.soc_target)
        idle = float(np.asarray(open_driveline(params, 0.0, params.engine.idle_rpm).fuel_rate_gps))
        return float(f) + idle * params.sail.reengage_delay_s, float(np.asarray(d))

    def sail_coast_end(v0, dd, grade):
        """(end speed [m/s] of sailing ``dd`` from ``v0`` with no brakes, effective mass [kg]): the
        road load at the segment's mean speed, two fixed-point passes."""
        from ecotai.vehicle import road_load

        b = params.body
        m_eff = b.mass_kg * b.rotating_inertia_factor
        v1 = np.asarray(v0, float)
        for _ in range(3):
            vm = 0.5 * (v0 + v1)
            v2m = (v0 * v0 + v0 * v1 + v1 * v1) / 3.0
            f = road_load.tractive_force_n(b, vm, 0.0, grade, v2m)
            v1 = np.sqrt(np.maximum(v0 * v0 - 2.0 * f / m_eff * dd, 0.0))
        return v1, m_eff

    model.bsg_limits = bsg_limits
    model.sail = sail
    model.sail_coast_end = sail_coast_end
    model.sail_restart = sail_restart
    return model


def vehicle_standstill_model(params) -> StandstillModel:
    """Standstill fuel and SoC drain of ``ecotai.vehicle``'s ``standstill`` for ``params``."""
    from ecotai.vehicle.quasistatic import standstill

    def model(duration_s: float) -> tuple[float, float]:
        f, d = standstill(params, duration_s)
        return float(np.asarray(f)), float(np.asarray(d))

    return model


def vehicle_bsg_limits_nm(params) -> tuple[float, float]:
    """(generating < 0, motoring > 0) peak BSG torque at the crankshaft [N m].

    The speed-dependent power limits are left to the powertrain model, which
    marks the levels beyond them infeasible.
    """
    from ecotai.vehicle.bsg import peak_crank_torque_nm

    mot, gen = peak_crank_torque_nm(params.bsg)
    return (-float(gen), float(mot))


def vehicle_soc_bounds(params) -> tuple[float, float]:
    """Battery SoC window (min, max) [-]."""
    return float(params.battery.soc_min), float(params.battery.soc_max)


def vehicle_soc_value_g(params, soc: float) -> float:
    """The fuel one unit of SoC near ``soc`` is worth [g] (the SoC correction's valuation,
    ``ecotai.cycles.soc_fuel_value_g``, over a 0.01 step below it)."""
    from ecotai.cycles import soc_fuel_value_g

    return soc_fuel_value_g(params, soc, soc - 0.01) / 0.01
