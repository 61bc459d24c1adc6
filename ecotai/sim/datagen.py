"""Simulated human car-following on signalized arterials: training data for GRU-ED.

``generate_pairs(out_dir, DatagenConfig(...))`` builds a few random arterials
(one lane, 4-7 fixed-time signals, cross streets; built by
:func:`ecotai.sim.network.build_network` from a generated scenario, never the
route19 evaluation route), fills them with human drivers whose models and
parameters vary car by car — Krauss with dawdling ``sigma`` and IDM, random
acceleration, deceleration, headway, reaction (action step) and desired-speed
factor, plus a slow Ornstein-Uhlenbeck drift of the desired speed — and
records every car at 0.1 s.

On a one-lane road the car ahead of car ``k`` is car ``k - 1``; disjoint pairs
(1, 0), (3, 2), ... are written as CSVs in the NGSIM I-80 pairs format (US
units: ft, ft/s, ft/s^2) over the time both are on the route, plus
``dist_signal_follower`` and ``dist_signal_leader`` [ft]: the distance to the
next stop line when it is within V2I range, else 500 m (the predictor's "no
signal" value). ``ecotai predictor train --data`` and ``evaluate --data`` read
them like the NGSIM files.
"""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ecotai.config import param
from ecotai.errors import EcotaiError
from ecotai.scenario import MPH, Network, Scenario, Segment, Signal

FT_M = 0.3048
"""One foot [m]."""
NO_SIGNAL_DIST_M = 500.0
"""Distance to the next signal written when none is within V2I range [m]."""
DT_S = 0.1
"""Simulation step and sample period [s]."""


@dataclass(frozen=True)
class DatagenConfig:
    """Settings of one data-generation run."""

    hours: float = param(6.0, "h", low=0.01, high=100.0)
    """Target amount of recorded tracks (leader + follower) [h]."""
    seed: int = param(0, "-", low=0, high=2**31 - 1)
    """Seed of the networks, the drivers and the demand."""
    n_networks: int = param(4, "-", low=1, high=50)
    """Number of random arterials to spread the data over."""
    mean_headway_s: float = param(7.0, "s", low=1.5, high=60.0)
    """Mean time between departures on the arterial [s] (exponential)."""
    krauss_share: float = param(0.5, "-", low=0.0, high=1.0)
    """Share of Krauss drivers; the rest drive IDM [-]."""
    v2i_range_m: float = param(300.0, "m", low=0.0, high=2000.0)
    """Signals further than this are reported as 500 m away [m]."""
    min_pair_s: float = param(45.0, "s", low=5.0, high=3600.0)
    """Shortest pair (common time on the route) written [s]."""
    cross_flow_vph: float = param(120.0, "veh/h", low=0.0, high=1800.0)
    """Cross-street demand per direction and intersection [veh/h]."""


def random_arterial(rng: np.random.Generator, index: int, seed: int, cross_flow_vph: float = 120.0) -> Scenario:
    """A random signalized arterial scenario (2.5-4.5 km, 4-7 signals, 30-50 mph)."""
    length = float(rng.uniform(2500.0, 4500.0))
    n_seg = int(rng.integers(2, 5))
    cuts = np.sort(rng.uniform(0.15, 0.85, n_seg - 1)) * length
    bounds = [0.0, *[float(c) for c in cuts], length]
    segs = tuple(Segment(start_m=a, end_m=b, speed_limit_mps=float(rng.choice([30, 35, 40, 45, 50])) * MPH,
                         grade=float(rng.uniform(-0.02, 0.02))) for a, b in zip(bounds, bounds[1:], strict=False))
    n_sig = int(rng.integers(4, 8))
    while True:
        pos = np.sort(rng.uniform(300.0, length - 300.0, n_sig))
        if np.all(np.diff(pos) > 200.0):
            break
    sigs = []
    for k, p in enumerate(pos):
        cycle = float(rng.choice([60.0, 75.0, 90.0, 100.0, 120.0]))
        green = float(np.round(cycle * rng.uniform(0.35, 0.6)))
        sigs.append(Signal(id=f"s{k}", position_m=float(p), cycle_s=cycle, green_s=green, yellow_s=4.0,
                           offset_s=float(np.round(rng.uniform(0.0, cycle))), cross_flow_vph=cross_flow_vph))
    scen = Scenario(name=f"datagen_a{index}_s{seed}", length_m=length, segments=segs, signals=tuple(sigs),
                    departures_s=(0.0,), network=Network(exit_length_m=300.0),
                    description="random signalized arterial for predictor training data")
    scen.validate(scen.name)
    return scen


def _driver_vtype(rng: np.random.Generator, vid: str, krauss_share: float) -> str:
    """One vType element with randomly drawn human-driver parameters."""
    common = (f'accel="{rng.uniform(1.2, 3.0):.2f}" decel="{rng.uniform(2.5, 4.5):.2f}" '
              f'emergencyDecel="9.0" tau="{rng.uniform(0.8, 2.2):.2f}" minGap="{rng.uniform(1.5, 3.5):.2f}" '
              f'length="{rng.uniform(4.0, 5.2):.2f}" speedFactor="{rng.normal(1.0, 0.08):.3f}" speedDev="0" '
              f'actionStepLength="{rng.choice([0.1, 0.2, 0.3, 0.5, 0.8, 1.0]):.1f}"')
    if rng.random() < krauss_share:
        return f'  <vType id="t{vid}" carFollowModel="Krauss" sigma="{rng.uniform(0.1, 0.7):.2f}" {common}/>'
    return (f'  <vType id="t{vid}" carFollowModel="IDM" delta="{rng.uniform(3.0, 5.0):.2f}" '
            f'stepping="0.25" {common}/>')


def _routes_xml(rm, rng: np.random.Generator, cfg: DatagenConfig, sim_s: float) -> tuple[str, list[str]]:
    lines = ["<routes>", f'  <route id="main" edges="{" ".join(rm.lead_edges)}"/>']
    for rid, edges, _vph in rm.cross_routes:
        lines.append(f'  <route id="{rid}" edges="{" ".join(edges)}"/>')
    t, k, vids, body = 0.0, 0, [], []
    while t < sim_s:
        vid = str(k)
        lines.append(_driver_vtype(rng, vid, cfg.krauss_share))
        body.append((t, f'  <vehicle id="{vid}" type="t{vid}" route="main" depart="{t:.1f}" departLane="0" '
                        f'departSpeed="desired" departPos="base"/>'))
        vids.append(vid)
        k += 1
        t += max(1.0, float(rng.exponential(cfg.mean_headway_s)))
    if cfg.cross_flow_vph > 0:
        for rid, _edges, _vph in rm.cross_routes:
            body.append((0.0, f'  <flow id="x_{rid}" route="{rid}" begin="0" end="{sim_s:.0f}" '
                              f'vehsPerHour="{cfg.cross_flow_vph:.0f}" departSpeed="desired"/>'))
    body.sort(key=lambda b: b[0])
    lines += [b for _t, b in body]
    lines.append("</routes>")
    return "\n".join(lines) + "\n", vids


def _simulate(rm, routes_file: Path, vids: list[str], sim_s: float, seed: int,
              rng: np.random.Generator) -> dict[str, dict[str, np.ndarray]]:
    """Run SUMO and record (t, route position, speed, accel, length) of every main-road car."""
    with contextlib.redirect_stdout(sys.stderr):  # libsumo prints a pyarrow warning on import
        import libsumo

    from ecotai.sim.network import find_binary

    cmd = [find_binary("sumo"), "-n", rm.net_file, "-a", rm.tls_file, "-r", str(routes_file),
           "--step-length", f"{DT_S}", "--seed", str(seed), "--no-step-log", "true", "--no-warnings", "true",
           "--collision.action", "warn", "--time-to-teleport", "-1", "--end", f"{sim_s + 900:.0f}"]
    libsumo.start(cmd)
    try:
        for sig_id, tls in rm.tls_ids.items():
            del sig_id
            libsumo.trafficlight.setProgram(tls, "ecotai")
        main = set(vids)
        rec: dict[str, list[tuple[float, float, float, float]]] = {}
        length: dict[str, float] = {}
        drift: dict[str, tuple[float, float]] = {}  # vid -> (base speed factor, OU state)
        step = 0
        while libsumo.simulation.getMinExpectedNumber() > 0:
            libsumo.simulationStep()
            step += 1
            t = step * DT_S
            for vid in libsumo.vehicle.getIDList():
                if vid not in main:
                    continue
                pos = rm.route_position(libsumo.vehicle.getLaneID(vid), libsumo.vehicle.getLanePosition(vid))
                if pos is None or pos > rm.route_length_m:
                    continue
                if vid not in length:
                    length[vid] = libsumo.vehicle.getLength(vid)
                    drift[vid] = (libsumo.vehicle.getSpeedFactor(vid), 0.0)
                if step % 10 == 0:  # desired-speed drift: OU with 10 s correlation, 4 % std
                    base, x = drift[vid]
                    x = x * np.exp(-0.1) + 0.04 * np.sqrt(1 - np.exp(-0.2)) * rng.standard_normal()
                    drift[vid] = (base, x)
                    libsumo.vehicle.setSpeedFactor(vid, max(0.6, base * (1.0 + x)))
                rec.setdefault(vid, []).append(
                    (t, pos, libsumo.vehicle.getSpeed(vid), libsumo.vehicle.getAcceleration(vid)))
            if t > sim_s + 900:
                break
    finally:
        libsumo.close()
    out = {}
    for vid, rows in rec.items():
        a = np.asarray(rows)
        out[vid] = {"t": a[:, 0], "x": a[:, 1], "v": a[:, 2], "a": a[:, 3], "length": length[vid]}
    return out


def _dist_to_signal(x: np.ndarray, stop_lines: np.ndarray, v2i_range_m: float) -> np.ndarray:
    """Distance to the next stop line ahead, 500 m when beyond V2I range or none left [m]."""
    idx = np.searchsorted(stop_lines, x, side="left")
    d = np.full(x.shape, NO_SIGNAL_DIST_M)
    has = idx < stop_lines.size
    d[has] = stop_lines[idx[has]] - x[has]
    d[d > v2i_range_m] = NO_SIGNAL_DIST_M
    return np.minimum(d, NO_SIGNAL_DIST_M)


def _write_pair(path: Path, fol: dict, lead: dict, stop_lines: np.ndarray, v2i: float) -> float:
    """Write one pair over the common time on the route; returns the pair length [s] (0 = not written)."""
    t0, t1 = max(fol["t"][0], lead["t"][0]), min(fol["t"][-1], lead["t"][-1])
    if t1 <= t0:
        return 0.0
    fi = (fol["t"] >= t0 - 1e-6) & (fol["t"] <= t1 + 1e-6)
    li = (lead["t"] >= t0 - 1e-6) & (lead["t"] <= t1 + 1e-6)
    if fi.sum() != li.sum() or fi.sum() < 2:
        return 0.0
    t = np.round(fol["t"][fi], 1)
    if np.any(np.abs(np.diff(t) - DT_S) > 1e-6):
        return 0.0  # a gap in the recording (left and re-entered): skip
    xf, vf, af = fol["x"][fi], fol["v"][fi], fol["a"][fi]
    xl, vl, al = lead["x"][li], lead["v"][li], lead["a"][li]
    df = _dist_to_signal(xf, stop_lines, v2i)
    dl = _dist_to_signal(xl, stop_lines, v2i)
    cols = [t, xf / FT_M, vf / FT_M, af / FT_M, xl / FT_M, vl / FT_M, al / FT_M,
            np.full_like(t, lead["length"] / FT_M), (xl - xf) / FT_M, (vf - vl) / FT_M, df / FT_M, dl / FT_M]
    header = ("t,x_follower,v_follower,a_follower,x_leader,v_leader,a_leader,leader_length,spacing,dv,"
              "dist_signal_follower,dist_signal_leader")
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=header, comments="", fmt="%.6f")
    return float(t.size * DT_S)


def generate_pairs(out_dir: Path, cfg: DatagenConfig = DatagenConfig(),
                   progress: Callable[[float], None] | None = None) -> dict:
    """Simulate and write pair CSVs into ``out_dir``; returns a summary dict.

    ``progress(seconds)`` is called with each new amount of recorded track time [s].
    """
    from ecotai.sim.network import build_network

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(cfg.seed)
    target_s = cfg.hours * 3600.0
    per_net_s = target_s / cfg.n_networks
    total_s, n_files, nets = 0.0, 0, []
    for k in range(cfg.n_networks):
        scen = random_arterial(rng, k, cfg.seed, cfg.cross_flow_vph)
        rm = build_network(scen)
        stop_lines = np.sort(np.asarray([rm.stop_lines[s.id] for s in scen.signals]))
        # A car spends about length / 9 m/s on the route; a pair gives two tracks.
        trip_s = scen.length_m / 9.0
        n_cars = int(np.ceil(per_net_s / trip_s * 1.4)) + 2
        sim_s = n_cars * cfg.mean_headway_s
        routes, vids = _routes_xml(rm, rng, cfg, sim_s)
        routes_file = out_dir / f".{scen.name}.rou.xml"
        routes_file.write_text(routes)
        try:
            tracks = _simulate(rm, routes_file, vids, sim_s, cfg.seed + k, rng)
        finally:
            routes_file.unlink(missing_ok=True)
        net_s = 0.0
        for i in range(1, len(vids), 2):
            fol, lead = tracks.get(vids[i]), tracks.get(vids[i - 1])
            if fol is None or lead is None or net_s >= per_net_s:
                continue
            path = out_dir / f"sumo_a{k}_s{cfg.seed}_f{vids[i]}_l{vids[i - 1]}.csv"
            dur = _write_pair(path, fol, lead, stop_lines, cfg.v2i_range_m)
            if dur < cfg.min_pair_s:
                path.unlink(missing_ok=True)
                continue
            n_files += 1
            net_s += 2 * dur
            if progress is not None:
                progress(2 * dur)
        total_s += net_s
        nets.append({"name": scen.name, "length_m": round(scen.length_m, 1),
                     "signals": [asdict(s) for s in scen.signals], "track_hours": round(net_s / 3600, 3)})
    if n_files == 0:
        raise EcotaiError(f"{out_dir}: the simulation produced no pair of at least {cfg.min_pair_s:g} s")
    summary = {"out_dir": str(out_dir), "n_files": n_files, "hours": total_s / 3600.0, "config": asdict(cfg),
               "networks": nets}
    (out_dir / "datagen.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary
