"""The controller interface: an observation in, a command out, every control period.

The co-simulation (``ecotai.sim``) builds an :class:`Observation` from the
ego's sensors every ``scenario.control_period_s`` and asks the controller for
a :class:`Command`. Route positions are metres from the route's start; times
are absolute simulation times [s].

Two kinds of controllers plug into the same loop:

- *plant-driven* (``uses_sumo_driver = False``, e.g. the eco MPC): the command's
  target speed (and optional BSG torque) drives the forward plant
  ``ecotai.vehicle.EgoVehicle`` every 0.1 s step; the plant's motion is pushed
  into SUMO.
- *SUMO-driven* (``uses_sumo_driver = True``: baseline, GLOSA): SUMO's driver
  model moves the ego as described by ``sumo_driver`` (a :class:`SumoDriver`);
  the plant follows SUMO's speed to compute fuel and SoC with its ECM.
  ``command`` is still called (for logging); its target speed is ignored.

``reset(scenario, departure_index)`` is called before SUMO starts. A controller
with ``needs_lead_truth`` True (the eco controller with the oracle predictor) is
first given the lead's true future by the simulation:
``set_lead_truth(time_s, speed_mps)`` (controllers never import ``ecotai.sim``).
A plant-driven controller may have an ``insert_gap_m`` attribute [m]: SUMO then
inserts the ego only once the gap to the lead is at least that (the ego must not
start inside its own safe gap).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable


@dataclass(frozen=True)
class LeadObs:
    """Radar measurement of the lead car (only when it is within radar range)."""

    gap_m: float
    """Ego front bumper to lead rear bumper [m]."""
    speed_mps: float
    """Lead speed [m/s]."""
    accel_mps2: float
    """Lead acceleration [m/s^2]."""
    position_m: float
    """Route position of the lead's rear bumper [m]."""
    vehicle_id: str | None = None
    """SUMO id of the radar target (the nearest vehicle ahead in the ego's lane); a change means a
    different car (one turned off or merged in): its feature history starts anew."""


@dataclass(frozen=True)
class SignalObs:
    """SPaT of one signal received over V2I (within range, ahead of the ego)."""

    id: str
    """Signal id."""
    position_m: float
    """Route position of its stop line [m]."""
    state: str
    """Current state for the route's direction: "G", "Y" or "R"."""
    time_to_switch_s: float
    """Time until the state changes [s]."""
    green_windows: tuple[tuple[float, float], ...]
    """Green intervals (start_s, end_s) in absolute time, from now to now + green_window_horizon_s."""
    legal_windows: tuple[tuple[float, float], ...] = ()
    """Intervals in which entering the junction is legal — green or yellow — over the same span
    (() when the SPaT does not report the yellow)."""


@dataclass(frozen=True)
class Observation:
    """What the ego's sensors know at one control step."""

    time_s: float
    """Simulation time [s]."""
    position_m: float
    """Route position of the ego's front bumper [m]."""
    speed_mps: float
    """Ego speed [m/s]."""
    accel_mps2: float
    """Ego acceleration [m/s^2]."""
    soc: float
    """Battery state of charge [-]."""
    lead: LeadObs | None
    """Radar: the lead car, or None when out of range / absent."""
    signals: tuple[SignalObs, ...]
    """Signals ahead within V2I range, nearest first."""
    next_stop_sign_m: float | None
    """Route position of the next stop line ahead at which the ego has not yet stopped (None: none)."""
    speed_limit_mps: float
    """Speed limit at the ego's position [m/s]."""
    grade: float
    """Road grade at the ego's position [-]."""
    stop_cross_traffic: bool | None = None
    """Near the next stop line (within the scenario's stop zone): True while a cross-street
    vehicle has the right of way at that all-way stop (``ecotai.sim.allway``: inside the
    junction, arrived at its own line before the ego stopped at its own, or able to reach the
    junction before the ego could clear it), False when the ego may go; None when not observed
    (far from a stop line, or a loop without cross traffic)."""
    stop_cross_imminent: bool | None = None
    """With ``stop_cross_traffic``: that cross car is inside the junction or about to run into it,
    so even an ego that was granted the junction and has moved off stops for it while short of
    its line (None when not observed)."""
    stop_cross_reason: str | None = None
    """Why (which car, how far, how soon), for the supervisor's override reason."""
    yield_line_m: float | None = None
    """Route position of the stop line ahead where the ego's movement must yield — a light's
    permissive green (SUMO's ``g``) or the minor road of a priority junction (``m``) — while a
    priority vehicle of another approach could reach the junction before the ego has cleared
    it (``ecotai.sim.permissive``); None otherwise (none within the watch distance, the way is
    clear, or not observed)."""
    yield_reason: str | None = None
    """Why, with ``yield_line_m`` (which car, how far, how soon)."""


@dataclass(frozen=True)
class Command:
    """A controller's decision for the next control period."""

    target_speed_mps: float
    """Speed the plant's driver tracks [m/s]."""
    bsg_torque_nm: float | None = None
    """BSG crank torque overriding the ECM's split (+ assist, - generating) [N m]; None = ECM."""
    sail: bool = False
    """Sail over the next period (engine off, driveline open: the plan's sail control, issue 16);
    the plant sails where the car can (``ForwardPlant.step``'s ``sail``) [-]."""
    fallback: bool = False
    """True when the controller fell back to a simpler policy this step."""
    solve_ms: float | None = None
    """Solver wall time [ms]."""
    plan: dict | None = None
    """Arrays for logging: planned position_m, time_s, speed_mps, soc; lead prediction."""
    override: str | None = None
    """Name of the supervisor rule that changed this command (``ecotai.control.supervisor``:
    safe_gap, no_plan, stop_dwell, stop_approach); None when the tracked plan went through."""
    override_reason: str | None = None
    """Why the rule applied (the measured gap, the stop line, ...); None without an override."""


@dataclass(frozen=True)
class SumoDriver:
    """How SUMO drives a SUMO-driven ego (baseline, GLOSA)."""

    driver: Any
    """A ``ecotai.scenario.DriverModel`` (car-following model and parameters)."""
    speed_noise: bool = True
    """Apply the driver model's desired-speed fluctuation (human-like)."""
    glosa: bool = False
    """Equip SUMO's GLOSA device (``device.glosa``)."""
    glosa_range_m: float = 300.0
    """GLOSA's look-ahead range [m] (the V2I range)."""
    glosa_min_speed_mps: float = 5.0
    """Slowest speed GLOSA advises [m/s]."""
    glosa_max_speed_factor: float = 1.0
    """Largest speed factor GLOSA may use to catch a green (1 = never above the limit)."""


@runtime_checkable
class Controller(Protocol):
    """What the co-simulation needs from a controller."""

    name: str
    predictor: str | None
    uses_sumo_driver: bool

    def reset(self, scenario: Any, departure_index: int) -> None:
        """Prepare for a trip (called before SUMO starts)."""

    def command(self, obs: Observation) -> Command:
        """Decide the next control period's command."""
