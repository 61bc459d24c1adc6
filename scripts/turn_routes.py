"""Import nine routes that turn through signalized junctions, and write a study over them:
grids and small networks where a block is 60-100 m long and every junction is a turn
through an internal lane at 6.5 m/s or less, or a left turn on a permissive green.

Four networks SUMO ships (``tools/game/``: grid6, square, kuehne; RiLSA example 2, a double
junction whose second half yields to the cross street on an uncontrolled link) and five of
``scripts/generated_networks.py`` (g5tl, g4inc, spider, rand, g5act, built here with the same
netgenerate options). The routes were drawn at random (seed 11, 1.2-2.5 km and at least three
lights on the generated ones, the longest with the most lights on SUMO's) in the fifteenth
session, when the controller was judged on them first, and several are drivable only thanks to
the importer's lane route (``lanes.lane_route``): their shortest path needs a lane change. The
RiLSA route (the only em -> ms left turn of that network) came from a random draw over SUMO's
other networks in the sixteenth session.
``OUT/study.toml`` runs the baseline and eco + GRU-ED on each, departures 0 and 1, one seed,
the IDM driver:

    python scripts/turn_routes.py /tmp/turns
    ecotai study /tmp/turns/study.toml --jobs 2 --out /tmp/turns/out --no-plots --json

The import's warnings go to ``OUT/NAME.import.err``. Needs SUMO's ``netgenerate``.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from generated_networks import build as build_generated  # noqa: E402
from generated_networks import import_route, study_cli  # noqa: E402

from ecotai.paths import sumo_file  # noqa: E402

#: name -> (network: a SUMO_HOME-relative file, or a name of generated_networks.NETWORKS; from; to)
ROUTES: dict[str, tuple[str, str, str]] = {
    "grid6": ("tools/game/grid6/grid6.net.xml", "gneE28", "gneE29"),
    "square": ("tools/game/square/square.net.xml", "A0bottom0", "right1B1"),
    "kuehne": ("tools/game/kuehne/kuehne.net.xml", "A0bottom0", "right1B1"),
    "g5tl": ("g5tl", "D4top3", "B3A3"),
    "g4inc": ("g4inc", "B2A2", "B1C1"),
    "spider": ("spider", "C5C4", "B5B6"),
    "rand": ("rand", "-1404", "299"),
    "g5act": ("g5act", "C4C3", "right0E0"),
    # added in the sixteenth session: the eco car was hit in the second half of this junction
    "rilsa2": ("tools/sumolib/scenario/scenarios/RealWorld/RiLSA_example2/rilsa2.net.xml", "em", "ms"),
}


def build(out: Path, names: list[str]) -> list[Path]:
    """Write ``turn_NAME.toml`` into ``out`` for each route name; returns the TOMLs."""
    out.mkdir(parents=True, exist_ok=True)
    generated = sorted({ROUTES[n][0] for n in names if not ROUTES[n][0].startswith("tools/")})
    if generated:
        build_generated(out / "networks", generated)
    tomls = []
    for name in names:
        source, frm, to = ROUTES[name]
        if source.startswith("tools/"):
            net = sumo_file(source)
            if net is None:
                raise SystemExit(f"{name}: {source} is not in the installed SUMO")
        else:
            net = out / "networks" / f"{source}.net.xml"
        toml = out / f"turn_{name}.toml"
        import_route(net, frm, to, toml)
        tomls.append(toml.resolve())
        print(f"{name}: {toml}")
    return tomls


def main() -> None:
    study_cli(__doc__, ROUTES, build, "turn-routes")


if __name__ == "__main__":
    main()
