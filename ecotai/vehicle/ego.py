"""The ego vehicle: PI driver -> ECM torque split -> forward plant."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ecotai.vehicle import road_load
from ecotai.vehicle.driver import PiDriver
from ecotai.vehicle.ecm import BaselineEcm
from ecotai.vehicle.params import VehicleParams
from ecotai.vehicle.plant import ForwardPlant, PlantState
from ecotai.vehicle.quasistatic import max_traction_force_n

#: Longest plant integration step; longer ``step`` calls are split (target interpolated) [s].
MAX_PLANT_STEP_S = 0.1


class EgoVehicle:
    """Driver, ECM and forward plant of the automated car.

    ``step(target_speed_mps, dt_s, grade, bsg_torque_nm)`` tracks the target
    speed (the speed wanted at the end of the step); ``bsg_torque_nm`` (crank,
    + assist / - generating), when given, replaces the ECM's split and is
    clipped to the BSG and battery limits. Steps longer than 0.1 s are integrated
    in equal sub-steps of at most 0.1 s with the target interpolated linearly.
    """

    def __init__(self, params: VehicleParams, ecm=None):
        self.params = params
        self.ecm = BaselineEcm() if ecm is None else ecm
        self.driver = PiDriver(params.driver)
        self.plant = ForwardPlant(params)
        self.reset()

    def reset(self, speed_mps: float = 0.0, soc: float | None = None, position_m: float = 0.0) -> PlantState:
        """Initial state (SoC defaults to the battery's ``soc_initial``)."""
        self.driver.reset()
        return self.plant.reset(speed_mps, soc, position_m)

    @property
    def state(self) -> PlantState:
        """The latest plant state."""
        return self.plant.state

    def step(self, target_speed_mps: float, dt_s: float, grade: float = 0.0,
             bsg_torque_nm: float | None = None, sail: bool = False, roll: bool = False) -> PlantState:
        """Advance ``dt_s`` seconds toward ``target_speed_mps``; ``sail``: the controller's
        command to sail (``ForwardPlant.step``); ``roll``: the driver keeps both pedals released
        over this step (no wheel force: the car coasts; the PI integral is not updated), as a
        driver lets a sailing car roll while its speed stays close enough to the target. At every
        sub-step the plant sails the driver forgets its integral (``PiDriver.release``): with the
        driveline open no pedal offset holds the car."""
        if not dt_s > 0:
            raise ValueError("dt_s must be positive")
        n = max(1, math.ceil(dt_s / MAX_PLANT_STEP_S - 1e-9))
        h = dt_s / n
        prev = self.driver.prev_target_mps
        start = self.plant.speed_mps if prev is None else prev
        target = float(target_speed_mps)
        miss = False
        for k in range(1, n + 1):
            if roll:  # pedals released: the command that asks the wheels for no force
                a_cmd = float(road_load.acceleration_mps2(self.params.body, 0.0, self.plant.speed_mps, grade))
            else:
                tk = target if n == 1 else start + (target - start) * k / n
                a_cmd = self.driver.command(tk, self.plant.speed_mps, h)
            st = self.plant.step(a_cmd, h, grade, self.ecm, bsg_torque_nm, sail=sail)
            if st.sailing:
                self.driver.release()  # the driveline is open: no pedal offset to learn
            elif not roll:
                self.driver.feedback(saturated=st.trace_miss)
            miss |= st.trace_miss
        if roll:
            self.driver.prev_target_mps = target
        if miss and not st.trace_miss:
            st = dataclasses.replace(st, trace_miss=True)
            self.plant.state = st
        return st

    def max_accel_mps2(self, speed_mps, grade: float = 0.0) -> np.ndarray:
        """Largest acceleration the powertrain can give at ``speed_mps`` (all gears, BSG assist) [m/s^2]."""
        p = self.params
        f = max_traction_force_n(p, speed_mps)
        m_eff = p.body.mass_kg * p.body.rotating_inertia_factor
        return (f - road_load.road_load_force_n(p.body, speed_mps, grade)) / m_eff

    @property
    def comfort_accel_mps2(self) -> float:
        """Comfort acceleration limit [m/s^2]."""
        return self.params.driver.comfort_accel_mps2

    @property
    def comfort_decel_mps2(self) -> float:
        """Comfort deceleration limit (positive) [m/s^2]."""
        return self.params.driver.comfort_decel_mps2
