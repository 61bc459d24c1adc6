"""ecotai: eco-driving of an automated 48 V mild-hybrid car behind a human driver.

The core package holds the vehicle and powertrain model, routes, signal timing,
problem tables, the long-term plan, the MPC, the simulation loop and metrics.
Subpackages mapped from the repository root: ``ecotai.kernels`` (Taichi DP
sweeps), ``ecotai.predictor`` (lead-speed predictors) and ``ecotai.cli``.

No import-time side effects: importing ecotai reads no file and starts no
Taichi runtime.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
