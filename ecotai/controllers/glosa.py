"""GLOSA peer: SUMO's green-light optimal speed advisory device on the ego, with the baseline ECM.

The ego is driven by SUMO with the scenario's driver model (no speed
fluctuation: the advisory sets the speed factor) and ``device.glosa``, which
within V2I range slows the car to arrive at the next green (or speeds it up to
``max_speed_factor`` to catch the current one).
"""

from __future__ import annotations

from ecotai.controllers.base import Command, Observation, SumoDriver
from ecotai.drivers import ego_human_driver


class GlosaController:
    """SUMO's ``device.glosa`` on a SUMO-driven ego."""

    name = "glosa"
    predictor: str | None = None
    uses_sumo_driver = True

    def __init__(self, min_speed_mps: float = 5.0, max_speed_factor: float = 1.0, range_m: float | None = None):
        self.min_speed_mps = float(min_speed_mps)
        self.max_speed_factor = float(max_speed_factor)
        self.range_m = range_m
        self.sumo_driver: SumoDriver | None = None

    def reset(self, scenario, departure_index: int) -> None:
        """GLOSA's range defaults to the scenario's V2I range."""
        self.sumo_driver = SumoDriver(
            driver=ego_human_driver(scenario), speed_noise=False, glosa=True,
            glosa_range_m=scenario.v2i_range_m if self.range_m is None else float(self.range_m),
            glosa_min_speed_mps=self.min_speed_mps, glosa_max_speed_factor=self.max_speed_factor)

    def command(self, obs: Observation) -> Command:
        """SUMO drives: report the current speed as the target."""
        return Command(target_speed_mps=obs.speed_mps)
