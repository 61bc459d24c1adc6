"""The default viewer layout stored in every ecotai ``.rrd`` (so the viewer opens on it).

Entity paths used by :class:`ecotai.record.steplog.SimLogger` (and ``ecotai cycle
--record``):

- ``ego/*``: ``speed_mps, target_speed_mps, accel_mps2, position_m, soc, fuel_rate_gps,
  fuel_g, engine_torque_nm, bsg_torque_nm, engine_speed_rpm, gear``
- ``lead/*``: ``speed_mps, position_m``; ``gap/*``: ``gap_m, d_safe_m``
- ``signals/<id>/state`` (0 green, 1 yellow, 2 red), ``signals/<id>/red_m`` (the
  signal's position, logged only while red: the red bars of the time-space view)
- ``plan/speed/*`` and ``plan/position/*``: line strips in (time [s], −value)
  coordinates — Rerun's 2-D y axis points down, so values are negated to draw upward
- ``powertrain/*`` (``ecotai cycle --record``: fuel, engine/BSG torque, gear, battery power)
- ``solver/solve_ms``, ``dp/cost_to_go`` (tensor, with ``--log-dp``), ``events``
  (text log), ``run/settings`` and ``run/summary`` (static JSON text)
"""

from __future__ import annotations

import rerun.blueprint as rrb


def _series(name: str, *paths: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(name=name, origin="/", contents=list(paths))


def default_blueprint() -> rrb.Blueprint:
    """Speed/gap/SoC/fuel/torque plots on the left; time-space, plan, events and summary on the right."""
    left = rrb.Vertical(
        _series("speed", "/ego/speed_mps", "/lead/speed_mps", "/ego/target_speed_mps"),
        _series("gap", "/gap/**"),
        rrb.Tabs(
            _series("SoC", "/ego/soc"),
            _series("fuel", "/ego/fuel_rate_gps", "/ego/fuel_g"),
            _series("torque", "/ego/engine_torque_nm", "/ego/bsg_torque_nm"),
            _series("gear / engine speed", "/ego/gear", "/ego/engine_speed_rpm"),
            _series("solver", "/solver/**"),
            _series("powertrain", "/powertrain/**"),
        ),
    )
    right = rrb.Vertical(
        _series("time-space", "/ego/position_m", "/lead/position_m", "/signals/*/red_m"),
        rrb.Tabs(
            rrb.Spatial2DView(name="plan: speed (y = −speed)", origin="/plan/speed"),
            rrb.Spatial2DView(name="plan: position (y = −position)", origin="/plan/position"),
            rrb.TensorView(name="cost-to-go", origin="/dp"),
        ),
        rrb.Tabs(
            rrb.TextLogView(name="events", origin="/events"),
            rrb.TextDocumentView(name="summary", origin="/run/summary"),
            rrb.TextDocumentView(name="settings", origin="/run/settings"),
        ),
    )
    return rrb.Blueprint(rrb.Horizontal(left, right, column_shares=[3, 2]), collapse_panels=True)
