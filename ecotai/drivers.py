"""Human-driver models of the lead car and the baseline ego.

A scenario names one in ``[lead] human_model`` (``ecotai simulate --driver``);
:func:`human_driver` turns it and the scenario's seed into the SUMO
:class:`~ecotai.scenario.DriverModel` that the lead and the baseline ego drive.
Every random draw comes from NumPy streams seeded by the scenario's seed (in a
study: the trip's seed, derived from its coordinates), never from SUMO:

- ``idm``: the scenario's ``lead.driver`` as given (route19: SUMO's IDM,
  a 1.6 m/s^2, b 2.5 m/s^2, T 1.4 s, s0 2.5 m, 0.5 s action step, with a 4 %
  Ornstein-Uhlenbeck fluctuation of the desired speed, 12 s correlation time).
- ``idm-noise``: the same plus an additive Ornstein-Uhlenbeck acceleration noise
  (IDM with acceleration noise, as in Treiber & Kesting, "The Intelligent Driver
  Model with stochasticity", Transportation Research Procedia 23, 2017). Its
  strength is the median acceleration residual of the IDM calibrated on the
  302 NGSIM I-80 pairs (``ecotai/data/idm_ngsim_i80.csv``, made by
  ``scripts/calibrate_idm_ngsim.py``): std 0.44 m/s^2, correlation time 1.2 s.
- ``idm-sampled``: the IDM with (a, b, T, s0) of one NGSIM I-80 driver, drawn
  per seed from the same per-pair calibration (spacing-RMSE fit, the objective
  recommended by Punzo, Montanino & Ciuffo for trajectory calibration); the
  desired speed stays the speed limit with the scenario's fluctuation (the
  freeway jam's v0 does not transfer to an arterial).
- ``krauss``: SUMO's default human, the Krauss model with the passenger-car
  defaults (accel 2.6 m/s^2, decel 4.5 m/s^2, emergency decel 9 m/s^2, tau 1 s,
  minGap 2.5 m, sigma 0.5, action step = the 0.1 s simulation step) and a speed
  factor drawn per seed from SUMO's default normc(1, 0.1, 0.2, 2), clipped to
  0.8 .. 1.2. The dawdling is drawn from the trip's own stream
  (:class:`ecotai.sim.sumo.DriverNoise`).

The lead and the baseline ego share the resolved parameters (the same human
behind both wheels); their noise streams differ.
"""

from __future__ import annotations

import csv
import dataclasses
from functools import lru_cache
from importlib import resources

import numpy as np

from ecotai.errors import ConfigError
from ecotai.scenario import HUMAN_MODELS, DriverModel, Scenario

IDM_NOISE_STD_MPS2 = 0.44
"""Acceleration-noise std of ``idm-noise`` [m/s^2]: median NGSIM I-80 residual of the calibrated IDM."""
IDM_NOISE_TAU_S = 1.2
"""Acceleration-noise correlation time of ``idm-noise`` [s] (median of the same residuals)."""
KRAUSS = DriverModel(model="Krauss", accel_mps2=2.6, decel_mps2=4.5, emergency_decel_mps2=9.0, tau_s=1.0,
                     min_gap_m=2.5, sigma=0.5, action_step_s=0.1, speed_noise_std=0.0)
"""SUMO's default passenger-car Krauss driver (length and speed factor set per scenario / seed)."""
KRAUSS_SPEED_DEV = 0.1
"""Std of the per-driver speed factor of SUMO's default vehicle type [-]."""
STREAM_SAMPLED = 3
STREAM_SPEED_FACTOR = 4


@lru_cache(maxsize=1)
def ngsim_idm_table() -> dict[str, np.ndarray]:
    """The per-pair IDM calibration on NGSIM I-80 (columns of ``idm_ngsim_i80.csv`` as arrays)."""
    ref = resources.files("ecotai") / "data" / "idm_ngsim_i80.csv"
    with ref.open() as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0] if k != "pair"}


def human_driver(scenario: Scenario, base: DriverModel | None = None) -> DriverModel:
    """The resolved driver model of ``scenario.lead.human_model`` for ``scenario.seed``.

    ``base`` is the driver the model is applied to: the lead's (``scenario.lead.driver``, the
    default) or the baseline ego's (``scenario.human_driver_model()``, see
    :func:`ego_human_driver`); ``idm-sampled`` and ``krauss`` replace its parameters by the same
    seeded draw for both.
    """
    name = scenario.lead.human_model
    base = scenario.lead.driver if base is None else base
    if name == "idm":
        return base
    if name == "idm-noise":
        return dataclasses.replace(base, accel_noise_std_mps2=IDM_NOISE_STD_MPS2, accel_noise_tau_s=IDM_NOISE_TAU_S)
    if name == "idm-sampled":
        tab = ngsim_idm_table()
        k = int(np.random.default_rng([scenario.seed, STREAM_SAMPLED]).integers(len(tab["a_mps2"])))
        return dataclasses.replace(base, model="IDM", accel_mps2=float(tab["a_mps2"][k]),
                                   decel_mps2=float(tab["b_mps2"][k]), tau_s=float(tab["tau_s"][k]),
                                   min_gap_m=float(tab["s0_m"][k]), delta=4.0, sigma=0.0)
    if name == "krauss":
        z = float(np.random.default_rng([scenario.seed, STREAM_SPEED_FACTOR]).standard_normal())
        factor = float(np.clip(1.0 + KRAUSS_SPEED_DEV * z, 0.8, 1.2))
        return dataclasses.replace(KRAUSS, length_m=base.length_m, speed_factor=factor)
    raise ConfigError(scenario.source or scenario.name, "lead.human_model", f"{name!r} is unknown",
                      "one of " + ", ".join(HUMAN_MODELS))


def ego_human_driver(scenario: Scenario) -> DriverModel:
    """The resolved human driver of the baseline (and GLOSA) ego: ``human_model`` applied to
    ``scenario.human_driver_model()`` (the scenario's ``[human_driver]``, else the lead's model)."""
    return human_driver(scenario, scenario.human_driver_model())


def check_human_model(name: str, source: str = "--driver") -> None:
    """Raise ``ConfigError`` naming ``driver`` unless ``name`` is one of ``HUMAN_MODELS``."""
    if name not in HUMAN_MODELS:
        raise ConfigError(source, "driver", f"{name!r} is not a human-driver model", "one of " + ", ".join(HUMAN_MODELS))


def with_human_model(scenario: Scenario, name: str, source: str = "--driver") -> Scenario:
    """``scenario`` with ``lead.human_model = name`` (an unknown name raises ``ConfigError``)."""
    check_human_model(name, source)
    return dataclasses.replace(scenario, lead=dataclasses.replace(scenario.lead, human_model=name))
