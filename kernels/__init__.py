"""Taichi DP kernels: backward cost-to-go sweeps, forward rollout, backend choice.

Knows nothing of cars: it takes plain arrays (grids, stage-cost tables,
constraint masks) and returns plain arrays. NumPy reference versions of every
sweep live beside the Taichi ones. Imports only numpy and taichi; taichi is
imported lazily so that ``import ecotai.kernels`` starts no runtime.
"""
