"""Signal phase and timing (SPaT) of fixed-time signals.

A :class:`~ecotai.scenario.Signal` cycles green -> yellow -> red for the
route's direction, with green starting at ``offset_s`` (mod ``cycle_s``).
All times are absolute simulation times [s]. In SUMO the state reported at
time t governs the vehicles' motion during the step [t, t + dt): the
co-simulation programs the traffic lights so that SUMO's state during that
step equals ``signal_state(signal, t)`` and checks it every step.
"""

from __future__ import annotations

import math

from ecotai.scenario import Signal

_EPS = 1e-9


def cycle_position(signal: Signal, t_s: float) -> float:
    """Time since the start of the current cycle (its green onset) [s]."""
    c = (t_s - signal.offset_s) % signal.cycle_s
    if signal.cycle_s - c < _EPS:  # float noise just below a cycle boundary
        c = 0.0
    return c


def signal_state(signal: Signal, t_s: float) -> str:
    """State for the route's direction at time ``t_s``: ``"G"``, ``"Y"`` or ``"R"``."""
    c = cycle_position(signal, t_s) + _EPS
    if c < signal.green_s:
        return "G"
    if c < signal.green_s + signal.yellow_s:
        return "Y"
    return "R"


def time_to_switch(signal: Signal, t_s: float) -> float:
    """Time until the state for the route's direction next changes [s] (> 0)."""
    c = cycle_position(signal, t_s)
    for edge in (signal.green_s, signal.green_s + signal.yellow_s, signal.cycle_s):
        if c + _EPS < edge:
            return edge - c
    return signal.cycle_s - c  # pragma: no cover - unreachable (c < cycle_s)


def green_windows(
    signal: Signal, t_from_s: float, t_to_s: float, include_yellow: bool = False
) -> list[tuple[float, float]]:
    """Green intervals ``(start_s, end_s)`` overlapping [t_from_s, t_to_s], clipped to it.

    Absolute simulation times, ascending. A window that is open at ``t_from_s``
    starts at ``t_from_s``. With ``include_yellow`` the yellow time counts as
    green (crossing on yellow is legal).
    """
    if t_to_s <= t_from_s:
        return []
    length = signal.green_s + (signal.yellow_s if include_yellow else 0.0)
    k = math.floor((t_from_s - signal.offset_s) / signal.cycle_s) - 1
    out: list[tuple[float, float]] = []
    while True:
        start = signal.offset_s + k * signal.cycle_s
        if start >= t_to_s - _EPS:
            break
        end = start + length
        if end > t_from_s + _EPS:
            out.append((max(start, t_from_s), min(end, t_to_s)))
        k += 1
    return out
