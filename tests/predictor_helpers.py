"""Small synthetic pair CSVs in the NGSIM pairs format (US units) for the predictor tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

FT = 0.3048
HEADER = "t,x_follower,v_follower,a_follower,x_leader,v_leader,a_leader,leader_length,spacing,dv"


def speed_profile(n: int, rng: np.random.Generator, base: float = 10.0) -> np.ndarray:
    """A smooth stop-and-go speed trace [m/s] of ``n`` samples at 0.1 s."""
    t = np.arange(n) * 0.1
    v = base + 4.0 * np.sin(2 * np.pi * t / rng.uniform(20, 40) + rng.uniform(0, 6)) + rng.normal(0, 0.02, n).cumsum() * 0.1
    return np.clip(v, 0.0, None)


def write_pair(path: Path, n: int = 400, seed: int = 0, extra_cols: dict | None = None,
               drop: tuple[str, ...] = ()) -> Path:
    """Write a leader/follower pair of ``n`` rows; speeds in m/s are converted to ft/s."""
    rng = np.random.default_rng(seed)
    vl = speed_profile(n, rng)
    vf = np.concatenate([np.full(10, vl[0]), vl[:-10]])
    al, af = np.gradient(vl, 0.1), np.gradient(vf, 0.1)
    xl = 30.0 + np.cumsum(vl) * 0.1
    xf = np.cumsum(vf) * 0.1
    cols = {"t": np.arange(n) * 0.1 + 5.0, "x_follower": xf / FT, "v_follower": vf / FT, "a_follower": af / FT,
            "x_leader": xl / FT, "v_leader": vl / FT, "a_leader": al / FT, "leader_length": np.full(n, 15.0),
            "spacing": (xl - xf) / FT, "dv": (vf - vl) / FT}
    cols.update(extra_cols or {})
    names = [c for c in cols if c not in drop]
    np.savetxt(path, np.column_stack([cols[c] for c in names]), delimiter=",", header=",".join(names),
               comments="", fmt="%.6f")
    return path
