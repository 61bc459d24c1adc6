"""How far the short-term horizon reaches on the route grid: its nominal end, and where it is cut.

Indices are global boundaries of the long-term route grid. ``k_first`` is the first
boundary ahead of the ego; the plan starts on it (``at_boundary``: the first stage was
too short to plan and was snapped) or at the ego's position, one partial stage before
it. An end must leave at least one stage: ``k_first + 1`` when the plan starts on a
boundary, ``k_first`` otherwise.

The rules, in the order they apply:

1. **Nominal length**: ``stages`` stages, the partial first one included, and never past
   the route's last boundary.
2. **No nominal end on a signal's line**: a green window constrains the *departure* from
   its signal's set-back boundary, and the horizon's last boundary has none (J_LT knows no
   signals), so a plan ending on a line could arrive there at speed in the red. The
   horizon takes one stage more, unless the route ends there or the next boundary is a
   line or a served stop as well.
3. **The lead's reach**: the horizon ends at the last boundary at or before the point the
   caller computes behind a predicted lead that stops (``Planner.build``).
4. **No end on a served stop sign**: J_LT at a stop line admits only v = 0, so a served
   stop (one the ego has already stood at) as the end would plan a second stop; the end
   moves one boundary back if a stage is left.
5. **No end cut short onto a line**: an end cut by rule 3 or 4 onto a signal's line moves
   one boundary back (as for a signal beyond the horizon), unless that leaves no stage.
6. An end that leaves no stage is None: the caller plans a kinematic stop.
"""

from __future__ import annotations

from collections.abc import Collection


def least_end(k_first: int, at_boundary: bool) -> int:
    """The nearest end that leaves one stage to plan [global boundary index]."""
    return k_first + (1 if at_boundary else 0)


def nominal_end(k_first: int, at_boundary: bool, stages: int, k_last: int,
                lines: Collection[int], served: Collection[int]) -> int:
    """The horizon's end before the lead is considered (rules 1 and 2).

    Args:
        k_first: the first boundary ahead of the ego.
        at_boundary: the plan starts on ``k_first`` (a snapped first stage).
        stages: the horizon's length in stages (``PlannerSettings.horizon_stages``).
        k_last: the route's last boundary.
        lines: the set-back boundaries of the signals in range.
        served: the stop-sign boundaries already served.
    """
    k = min(k_first + stages - (0 if at_boundary else 1), k_last)
    if k in lines and k < k_last and k + 1 not in lines and k + 1 not in served:
        k += 1
    return k


def cut_end(k_nominal: int, k_first: int, at_boundary: bool, lines: Collection[int],
            served: Collection[int], k_reach: int | None = None) -> int | None:
    """The horizon's end after the lead's reach, a served stop and the lines (rules 3 to 6);
    None when no stage is left.

    Args:
        k_nominal: ``nominal_end``'s result.
        k_first, at_boundary, lines, served: as for ``nominal_end``.
        k_reach: the last boundary at or before the lead's reach (None: no lead).
    """
    k = k_nominal if k_reach is None else min(k_nominal, k_reach)
    if k in served and k > k_first:
        k -= 1
    if k in lines and k - 1 >= least_end(k_first, at_boundary):
        k -= 1
    if k < least_end(k_first, at_boundary):
        return None
    return k
