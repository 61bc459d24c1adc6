"""Write re-timed copies of the scenario suite and a study over them: scenarios the controller
was not judged on while it was built.

Each copy of ``ecotai/data/scenarios/suite/NAME.toml`` becomes ``OUT/NAME_fz.toml`` with every
signal's ``offset_s`` (on a real network, whose programs are fixed: every departure) shifted by
one of ``--shifts`` seconds (drawn per scenario from ``--seed``) and the scenario's ``seed`` changed, so the green windows meet the ego at other
times and the lead, the cross traffic and the noise differ. ``OUT/study.toml`` runs the
baseline and eco + GRU-ED on every copy, departures 0 and 1, one seed, the IDM driver:

    python scripts/shift_suite_offsets.py /tmp/shifted
    ecotai study /tmp/shifted/study.toml --jobs 2 --out /tmp/shifted/out --json

Only text substitutions on the shipped files: everything else (segments, grades, stop signs,
the lead's driver) is the suite scenario's.
"""

from __future__ import annotations

import argparse
import random
import re
from pathlib import Path

from ecotai.study.spec import baseline_eco_study_toml

SUITE = Path(__file__).resolve().parents[1] / "ecotai" / "data" / "scenarios" / "suite"


def is_real_network(text: str) -> bool:
    """The scenario drives an existing network (``[network] net_file``), whose programs are fixed."""
    return re.search(r"^net_file\s*=", text, flags=re.M) is not None


def shifted(text: str, shift_s: float, seed_step: int) -> str:
    """The scenario text with every ``offset_s`` moved by ``shift_s``, ``_fz`` added to its
    name and ``seed_step`` added to its seed. A real-network scenario (``[network] net_file``)
    runs the network's own programs, whose offsets the scenario may not change, so there the
    departures move by ``shift_s`` instead: the cars meet the lights as many seconds later."""
    if is_real_network(text):
        text = re.sub(r"^(departures_s\s*=\s*)\[([^\]]*)\]",
                      lambda m: m.group(1) + "[" + ", ".join(f"{float(d) + shift_s:.1f}" for d in m.group(2).split(",")) + "]",
                      text, flags=re.M)
    else:
        text = re.sub(r"^(offset_s\s*=\s*)([0-9.]+)", lambda m: f"{m.group(1)}{float(m.group(2)) + shift_s:.1f}",
                      text, flags=re.M)
    text = re.sub(r'^(name\s*=\s*)"([^"]+)"', lambda m: f'{m.group(1)}"{m.group(2)}_fz"', text, flags=re.M)
    return re.sub(r"^(seed\s*=\s*)(\d+)", lambda m: f"{m.group(1)}{int(m.group(2)) + seed_step}", text, flags=re.M)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path, help="folder for the copies and study.toml")
    ap.add_argument("--seed", type=int, default=20261216, help="draw of the shifts [default: 20261216]")
    ap.add_argument("--shifts", default="17,29,41,53", help="offset shifts to draw from [s] [default: 17,29,41,53]")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    rng_real = random.Random(args.seed + 1)  # its own stream: the drawn scenarios keep their shifts
    shifts = [float(s) for s in args.shifts.split(",")]
    args.out.mkdir(parents=True, exist_ok=True)
    files = []
    for f in sorted(SUITE.glob("*.toml")):
        dest = args.out / f"{f.stem}_fz.toml"
        text = f.read_text()
        dest.write_text(shifted(text, (rng_real if is_real_network(text) else rng).choice(shifts), 7))
        files.append(str(dest.resolve()))
    (args.out / "study.toml").write_text(baseline_eco_study_toml("suite-shifted", files))
    print(f"{len(files)} scenarios and study.toml in {args.out}")


if __name__ == "__main__":
    main()
