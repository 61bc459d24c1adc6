"""SUMO co-simulation: the only package that imports libsumo and sumolib.

``build_network`` turns a scenario into a SUMO network (netconvert, cached);
``run_simulation`` runs one closed-loop trip of the ego behind the lead car;
``lead_trajectory`` is the lead's true motion for the oracle predictor.
Submodules import libsumo only inside functions, so importing this package is cheap.
"""

from __future__ import annotations

from ecotai.sim.network import RouteMap, build_network, find_binary

__all__ = ["RouteMap", "build_network", "find_binary", "run_simulation", "lead_trajectory", "SimResult"]


def __getattr__(name: str):
    if name in ("run_simulation", "lead_trajectory", "SimResult"):
        from ecotai.sim import cosim

        return getattr(cosim, name)
    raise AttributeError(name)
