"""Write random signalized corridors and a study over them: scenarios no setting was tuned on.

Each ``OUT/rc_N.toml`` is a 1.5-3.5 km route of 1-3 segments (25-50 mph, grades of 0, ±2, ±4
or ±5 %) with junctions at least 180 m apart and 150 m from the ends: mostly fixed-time
signals (cycles of 60-180 s, greens of 20-60 % of the cycle and at least 12 s, yellows of
3-5 s, random offsets), sometimes one or two all-way stops with 100-300 cross cars an
hour, and a lead that is normal, aggressive (2.2-3.2 m/s² starts, 0.8-1.1 s headway), slow
(70-85 % of the limit, ~1 m/s² starts) or noisy (speed noise 0.06-0.12 of the limit); behind
an unusual lead the baseline ego drives the normal human model. ``OUT/study.toml`` runs the
baseline and eco + GRU-ED on every corridor, departures 0 and 1, one seed, the IDM driver:

    python scripts/random_corridors.py /tmp/rc --count 14 --seed 7007
    ecotai study /tmp/rc/study.toml --jobs 2 --out /tmp/rc/out --json

The same ``--seed`` and ``--count`` write the same files.
"""

from __future__ import annotations

import argparse
import random
from pathlib import Path

from ecotai.study.spec import baseline_eco_study_toml

#: The baseline ego's driver behind an unusual lead (route19's lead model).
HUMAN = ['[human_driver]', 'model = "IDM"', "accel_mps2 = 1.6", "decel_mps2 = 2.5", "tau_s = 1.4",
         "min_gap_m = 2.5", "speed_factor = 1.0", "speed_noise_std = 0.04", "speed_noise_tau_s = 12.0", ""]


def _lead(rng: random.Random, kind: str) -> list[str]:
    """The ``[lead.driver]`` and ``[human_driver]`` tables of an unusual lead (none for a normal one)."""
    if kind == "normal":
        return []
    if kind == "aggressive":
        d = dict(accel_mps2=rng.uniform(2.2, 3.2), decel_mps2=rng.uniform(3.0, 4.5), tau_s=rng.uniform(0.8, 1.1),
                 speed_factor=rng.uniform(1.0, 1.1))
    elif kind == "slow":
        d = dict(accel_mps2=rng.uniform(0.8, 1.2), speed_factor=rng.uniform(0.7, 0.85))
    else:
        d = dict(speed_noise_std=rng.uniform(0.06, 0.12), speed_noise_tau_s=rng.uniform(3, 8))
    return ['[lead.driver]', 'model = "IDM"'] + [f"{k} = {v:.3f}" for k, v in d.items()] + [""] + HUMAN


def corridor(rng: random.Random, name: str, seed: int) -> str:
    """One random corridor's scenario text (see the module docstring; ``seed``: the draw's, for
    the description)."""
    L = rng.choice([1500, 2000, 2500, 3000, 3500])
    nseg = rng.randint(1, 3)
    bounds = [0] + sorted(rng.sample(range(300, L - 300, 100), nseg - 1)) + [L]
    lines = [f'name = "{name}"', f'description = "random corridor (scripts/random_corridors.py --seed {seed})"', f"length_m = {L:.1f}",
             f"seed = {rng.randint(1, 99999)}", f"departures_s = [0.0, {rng.randint(20, 70)}.0]",
             f"max_trip_s = {int(L / 4 + 400)}.0", ""]
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        lines += ["[[segments]]", f"start_m = {a:.1f}", f"end_m = {b:.1f}",
                  f"speed_limit_mph = {rng.choice([25, 30, 35, 40, 45, 50])}",
                  f"grade = {rng.choice([0.0, 0.0, 0.02, -0.02, 0.04, -0.04, 0.05, -0.05])}", ""]
    pos: list[int] = []
    want = rng.randint(1, max(1, L // 450))
    for _ in range(200):
        if len(pos) >= want:
            break
        p = rng.randrange(150, L - 150, 5)
        if all(abs(p - q) >= 180 for q in pos):
            pos.append(p)
    pos.sort()
    nstop = rng.choice([0, 0, 0, 1, 1, 2])
    stops = set(rng.sample(pos, min(nstop, len(pos) - 1))) if len(pos) > 1 else set()
    for j, p in enumerate(pos):
        if p in stops:
            lines += ["[[stop_signs]]", f'id = "st{j}"', f"position_m = {p:.1f}",
                      f"cross_flow_vph = {rng.choice([100, 200, 300])}.0", ""]
        else:
            cyc = rng.choice([60, 70, 80, 90, 100, 120, 150, 180])
            green = max(12, round(cyc * rng.uniform(0.2, 0.6)))
            lines += ["[[signals]]", f'id = "s{j}"', f"position_m = {p:.1f}", f"cycle_s = {cyc:.1f}",
                      f"green_s = {green:.1f}", f"yellow_s = {rng.choice([3.0, 4.0, 5.0])}",
                      f"offset_s = {rng.uniform(0, cyc):.1f}", ""]
    kind = rng.choice(["normal", "normal", "aggressive", "slow", "noisy"])
    lines += _lead(rng, kind)
    lines += ["[network]", "cross_street_length_m = 150.0", "exit_length_m = 200.0", ""]
    return f"# random corridor: {kind} lead, {len(pos)} junctions\n" + "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path, help="folder for the corridors and study.toml")
    ap.add_argument("--count", type=int, default=14, help="corridors to write [default: 14]")
    ap.add_argument("--seed", type=int, default=7007, help="draw of the corridors [default: 7007]")
    args = ap.parse_args()
    if args.count < 1:
        ap.error(f"--count {args.count}: allowed >= 1")
    rng = random.Random(args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    files = []
    for i in range(args.count):
        dest = args.out / f"rc_{i}.toml"
        dest.write_text(corridor(rng, f"rc_{i}", args.seed))
        files.append(str(dest.resolve()))
    (args.out / "study.toml").write_text(baseline_eco_study_toml("random-corridors", files))
    print(f"{len(files)} corridors and study.toml in {args.out}")


if __name__ == "__main__":
    main()
