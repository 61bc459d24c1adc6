"""The co-simulation's recording hook: every call into ``ecotai.record`` goes through here.

:class:`RunLog` wraps ``ecotai.record.SimLogger`` (which imports rerun) and is
a no-op without a recorder, so a run without ``--record`` never imports rerun.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from ecotai import spat
from ecotai.config import changed_fields


class RunLog:
    """Start / control step / event / finish / abort of one run's recording."""

    def __init__(self, logger: Any = None):
        self.logger = logger

    @classmethod
    def open(cls, recorder: Any) -> RunLog:
        """None -> no recording; a path -> a new .rrd; a ``Recorder`` or ``SimLogger`` -> used as is."""
        if recorder is None:
            return cls(None)
        if hasattr(recorder, "step") and hasattr(recorder, "finish"):
            return cls(recorder)
        from ecotai.record import SimLogger

        if isinstance(recorder, (str, Path)):
            Path(recorder).parent.mkdir(parents=True, exist_ok=True)
        return cls(SimLogger(recorder))

    @property
    def path(self) -> Path | None:
        """The recording's file (None without a recording)."""
        return getattr(self.logger, "path", None) if self.logger is not None else None

    def start(self, scenario, controller, departure_index: int, rm) -> None:
        if self.logger is None:
            return
        settings = {
            "scenario": scenario.name, "scenario_hash": scenario.content_hash()[:16],
            "controller": controller.name, "predictor": getattr(controller, "predictor", None),
            "departure": departure_index, "depart_time_s": scenario.departures_s[departure_index],
            "seed": scenario.seed, "control_period_s": scenario.control_period_s,
            "v2i_range_m": scenario.v2i_range_m, "radar_range_m": scenario.radar_range_m,
            "length_m": scenario.length_m, "network": rm.cache_key,
            "stop_signs": [{"id": s.id, "position_m": s.position_m} for s in scenario.stop_signs],
        }
        ctrl_settings = getattr(controller, "settings", None)
        if dataclasses.is_dataclass(ctrl_settings) and not isinstance(ctrl_settings, type):
            # which settings this run changed (``--settings``), as group.field -> value
            settings["settings_overrides"] = changed_fields(ctrl_settings)
        # d_safe in the recording follows the controller's own safe-gap rule when it has one
        gap_rule = getattr(ctrl_settings, "gap", None)
        if gap_rule is not None and not hasattr(gap_rule, "safe_gap_m"):
            gap_rule = None
        self.logger.start(settings, signals=scenario.signals, safe_gap=gap_rule)

    def control_step(self, t_s: float, step: int, plant, obs, command, scenario, rm) -> None:
        if self.logger is None:
            return
        states = {sig.id: spat.signal_state(sig, t_s) for sig in scenario.signals}
        self.logger.step(t_s, step, plant=plant, obs=obs, command=command, signal_states=states)

    def event(self, event) -> None:
        if self.logger is not None:
            level = "INFO" if event.kind in ("radar_target", "cross_yield") else "ERROR"
            self.logger.event(f"t={event.time_s:.1f} s, {event.position_m:.1f} m: {event.detail}", level)

    def override(self, t_s: float, position_m: float, rule: str, reason: str | None) -> None:
        """A supervisor rule took over the command (logged once when it becomes active)."""
        if self.logger is not None:
            self.logger.event(f"t={t_s:.1f} s, {position_m:.1f} m: supervisor rule {rule}: {reason or 'no reason given'}",
                              "WARN")

    def finish(self, summary: dict, events) -> None:
        if self.logger is not None:
            self.logger.finish(summary)

    def abort(self, exc: BaseException) -> None:
        """Log why the run stopped and close (flush) the recording."""
        if self.logger is None:
            return
        try:
            self.logger.event(f"run aborted: {type(exc).__name__}: {exc}", "ERROR")
        finally:
            self.logger.close()
