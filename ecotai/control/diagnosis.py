"""Why a step has no plan, for the supervisor's ``no_plan`` event."""

from __future__ import annotations

from ecotai.control.built import BuiltProblem
from ecotai.control.forecast import LeadForecast, SignalInfo


def why_infeasible(planner, now_s: float, x_m: float, v_mps: float, soc: float,
                    signals: list[SignalInfo], lead: LeadForecast | None,
                    served_stops: tuple[int, ...], sailing: bool) -> str:
    """What leaves no plan, for the ``no_plan`` event: the same problem solved again without
    the lead's forecast, then without each signal in range (nearest first), names the first
    whose removal gives a plan; else the route itself (limits, stop lines, the end). Costs up
    to 1 + len(signals) more sweeps, only on a step that has no plan. Why: "no feasible
    plan" did not say whether the lead, the signal timing or the route was the cause."""
    def solvable(sigs: list[SignalInfo], ld: LeadForecast | None) -> bool:
        b = planner.build(now_s, x_m, v_mps, soc, sigs, ld, served_stops, floor=False, sailing=sailing)
        return not isinstance(b, BuiltProblem) or bool(planner.solve_built(b)[2].feasible[-1])

    ego = f"ego {v_mps:.1f} m/s at {x_m:.0f} m"
    if lead is not None and solvable(signals, None):
        return (f"no plan keeps the safe gap to the lead's forecast (lead {lead.position_m - x_m:.0f} m "
                f"ahead at {lead.speed_mps:.1f} m/s; {ego})")
    for n, sig in enumerate(signals):
        if solvable(signals[:n] + signals[n + 1:], lead):
            nxt = next(((a, b) for a, b in sig.green_windows if b > now_s), None)
            when = "no green ahead" if nxt is None else \
                f"next green {max(nxt[0] - now_s, 0.0):.1f}-{nxt[1] - now_s:.1f} s from now"
            return (f"no plan crosses the signal {sig.position_m - x_m:.0f} m ahead in a green window "
                    f"within the comfort bounds ({'green' if sig.green_at(now_s) else 'closed'} now, "
                    f"{when}; {ego})")
    return f"no plan within the comfort bounds, speed limits and stop lines of the route ({ego}, SoC {soc:.4f})"
