"""Signal phase and timing (SPaT) of fixed-time signals.

A :class:`~ecotai.scenario.Signal` cycles green -> yellow -> red for the
route's direction, with green starting at ``offset_s`` (mod ``cycle_s``);
a signal with ``phases`` (a network's own multi-phase program) runs through
them from ``offset_s`` and may have any number of green windows per cycle.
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
    # within _EPS of the next cycle's start counts as reached (as every boundary here); the
    # modulo's own rounding (a few ulp of cycle_s) must not move a time exactly _EPS early out
    if signal.cycle_s - c <= _EPS + 64 * math.ulp(signal.cycle_s):
        c = 0.0
    return c


def _runs(signal: Signal) -> list[tuple[float, float, str]]:
    """The program as (start_s, end_s, state) in cycle time, equal neighbours merged; a
    fixed-time signal is the program green -> yellow -> red."""
    if not signal.phases:
        g, y = signal.green_s, signal.green_s + signal.yellow_s
        return [(0.0, g, "G"), (g, y, "Y"), (y, signal.cycle_s, "R")]
    out: list[tuple[float, float, str]] = []
    t = 0.0
    for p in signal.phases:
        if out and out[-1][2] == p.state:
            out[-1] = (out[-1][0], t + p.duration_s, p.state)
        else:
            out.append((t, t + p.duration_s, p.state))
        t += p.duration_s
    return out


def _phase_state(signal: Signal, c: float) -> str:
    runs = _runs(signal)
    for _a, b, state in runs:
        if c < b:
            return state
    return runs[-1][2]


def _phase_switch(signal: Signal, c: float) -> float:
    runs = _runs(signal)
    if len(runs) == 1:
        return math.inf
    for k, (_a, b, state) in enumerate(runs):
        if c + _EPS < b:
            if k == len(runs) - 1 and runs[0][2] == state:  # the state wraps into the next cycle
                return b - c + runs[0][1] - runs[0][0]
            return b - c
    return signal.cycle_s - c  # pragma: no cover - unreachable (c < cycle_s)


def signal_state(signal: Signal, t_s: float) -> str:
    """State for the route's direction at time ``t_s``: ``"G"``, ``"Y"`` or ``"R"``."""
    return _phase_state(signal, cycle_position(signal, t_s) + _EPS)


def time_to_switch(signal: Signal, t_s: float) -> float:
    """Time until the state for the route's direction next changes [s] (> 0; inf when it never does)."""
    return _phase_switch(signal, cycle_position(signal, t_s))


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
    return _phase_windows(signal, t_from_s, t_to_s, include_yellow)


def _phase_windows(signal: Signal, t_from_s: float, t_to_s: float, include_yellow: bool) -> list[tuple[float, float]]:
    """``green_windows`` of the program: every green (or green + yellow) run of every cycle."""
    ok = ("G", "Y") if include_yellow else ("G",)
    rel: list[list[float]] = []
    for a, b, state in _runs(signal):
        if state in ok:
            if rel and abs(rel[-1][1] - a) < _EPS:
                rel[-1][1] = b
            else:
                rel.append([a, b])
    k = math.floor((t_from_s - signal.offset_s) / signal.cycle_s) - 1
    out: list[tuple[float, float]] = []
    while True:
        base = signal.offset_s + k * signal.cycle_s
        if base >= t_to_s - _EPS:
            break
        for a, b in rel:
            start, end = base + a, base + b
            if end > t_from_s + _EPS and start < t_to_s - _EPS:
                s0, s1 = max(start, t_from_s), min(end, t_to_s)
                if out and abs(out[-1][1] - s0) < _EPS:  # a window across the cycle boundary
                    out[-1] = (out[-1][0], s1)
                else:
                    out.append((s0, s1))
        k += 1
    return out
