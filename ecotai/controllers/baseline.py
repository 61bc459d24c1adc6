"""Baseline ego: a human-like SUMO driver (the lead's model family) with the baseline ECM.

SUMO moves the ego with the scenario's human-driver model
(``ecotai.drivers.ego_human_driver``: ``lead.human_model`` applied to ``[human_driver]``,
else to the lead's model; car following, stopping at red lights and stop signs) plus its own
desired-speed fluctuation (a separate noise stream). The forward plant follows SUMO's speed with the
baseline ECM (``ecotai.vehicle.BaselineEcm``) to give fuel and SoC.
"""

from __future__ import annotations

from ecotai.controllers.base import Command, Observation, SumoDriver
from ecotai.drivers import ego_human_driver


class BaselineController:
    """Human-like SUMO driver; ``command`` only mirrors the observed speed (for logging)."""

    name = "baseline"
    predictor: str | None = None
    uses_sumo_driver = True

    def __init__(self, speed_noise: bool = True):
        self.speed_noise = bool(speed_noise)
        self.sumo_driver: SumoDriver | None = None

    def reset(self, scenario, departure_index: int) -> None:
        """Take the scenario's human driver model."""
        self.sumo_driver = SumoDriver(driver=ego_human_driver(scenario), speed_noise=self.speed_noise)

    def command(self, obs: Observation) -> Command:
        """SUMO drives: report the current speed as the target."""
        return Command(target_speed_mps=obs.speed_mps)
