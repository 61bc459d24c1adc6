"""48 V P0 mild-hybrid vehicle and powertrain model.

Two views of the same physics: ``quasi_static`` / ``standstill`` (vectorized,
for DP tables) and ``EgoVehicle`` (driver + ECM + forward plant, time-stepped).
"""

from ecotai.vehicle.bsg import crank_torque_limits_nm, peak_crank_torque_nm
from ecotai.vehicle.ecm import BaselineEcm, clip_bsg_torque
from ecotai.vehicle.ego import EgoVehicle
from ecotai.vehicle.params import VehicleParams, default_vehicle_path, load_vehicle
from ecotai.vehicle.plant import PlantState
from ecotai.vehicle.quasistatic import QuasiStaticResult, quasi_static, quasi_static_ecm, standstill

__all__ = [
    "BaselineEcm",
    "EgoVehicle",
    "PlantState",
    "QuasiStaticResult",
    "VehicleParams",
    "clip_bsg_torque",
    "crank_torque_limits_nm",
    "default_vehicle_path",
    "load_vehicle",
    "peak_crank_torque_nm",
    "quasi_static",
    "quasi_static_ecm",
    "standstill",
]
