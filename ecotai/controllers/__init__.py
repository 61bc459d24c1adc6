"""Ego controllers behind one interface (see ``ecotai.controllers.base``).

``make_controller(name, **options)`` builds one by name. Names map to
``"module:Class"`` strings in :data:`CONTROLLERS` (imported on use), so a new
controller registers with one line, e.g. ``"eco": "ecotai.controllers.eco:EcoController"``.
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any

from ecotai.controllers.base import Command, Controller, LeadObs, Observation, SignalObs, SumoDriver
from ecotai.errors import ConfigError

#: controller name -> "module:Class"
CONTROLLERS: dict[str, str] = {
    "baseline": "ecotai.controllers.baseline:BaselineController",
    "glosa": "ecotai.controllers.glosa:GlosaController",
    "eco": "ecotai.controllers.eco:EcoController",
}

__all__ = ["CONTROLLERS", "Command", "Controller", "LeadObs", "Observation", "SignalObs", "SumoDriver",
           "make_controller"]


def make_controller(name: str, **options: Any) -> Controller:
    """Build the controller ``name`` with keyword ``options`` (unknown ones raise ``ConfigError``)."""
    if name not in CONTROLLERS:
        raise ConfigError("--controller", "name", f"{name!r} is not a controller", "one of " + ", ".join(CONTROLLERS))
    module, attr = CONTROLLERS[name].split(":")
    cls = getattr(importlib.import_module(module), attr)
    params = inspect.signature(cls).parameters
    if not any(p.kind is p.VAR_KEYWORD for p in params.values()):
        unknown = sorted(set(options) - set(params))
        if unknown:
            raise ConfigError(f"controller {name}", unknown[0], "unknown option",
                              "one of " + (", ".join(params) or "(none)"))
    return cls(**options)
