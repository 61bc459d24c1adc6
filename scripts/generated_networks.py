"""Build seven SUMO networks with netgenerate, import a route through each, and write a study
over them: networks (grids, a spider, random ones; several lanes, turns, actuated lights,
all-way and priority stops) the controller was not built on.

For each network: ``netgenerate`` with the options below (fixed seeds, so the same files on
every machine with the same SUMO), then ``ecotai scenario import`` of one route (its first,
``--via`` and last edges) into ``OUT/NAME.toml``; ``OUT/study.toml`` runs the baseline and
eco + GRU-ED on every scenario, departures 0 and 1, one seed, the IDM driver:

    python scripts/generated_networks.py /tmp/gennets
    ecotai study /tmp/gennets/study.toml --jobs 2 --out /tmp/gennets/out --json

The import's warnings (what it approximated) go to ``OUT/NAME.import.err``. Needs SUMO's
``netgenerate`` (the ``eclipse-sumo`` wheel installs it beside ``sumo``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from ecotai.study.spec import baseline_eco_study_toml

#: name -> (netgenerate options, route as (from, via, to) edges; via may be None)
NETWORKS: dict[str, tuple[list[str], tuple[str, str | None, str]]] = {
    "g5tl": (["--grid", "--grid.number", "5", "--grid.length", "350", "--grid.attach-length", "200",
              "-L", "2", "-S", "13.9", "-j", "traffic_light", "--tls.green.time", "25",
              "--tls.layout", "opposites"], ("left1A1", "C1C2", "C4top2")),
    "g4inc": (["--grid", "--grid.number", "4", "--grid.length", "400", "--grid.attach-length", "250",
               "-L", "2", "-S", "16.7", "--tls.guess", "--tls.green.time", "20", "--tls.layout", "incoming"],
              ("left1A1", "B1B2", "B3top1")),
    "g4aws": (["--grid", "--grid.number", "4", "--grid.length", "300", "--grid.attach-length", "200",
               "-L", "2", "-S", "13.9", "-j", "allway_stop"], ("left2A2", "C2C1", "C0bottom2")),
    "spider": (["--spider", "--spider.arm-number", "6", "--spider.circle-number", "5",
                "--spider.space-radius", "300", "--spider.attach-length", "200", "-L", "2", "-S", "15.3",
                "--tls.guess"], ("F1E1", "A1B4", "E4F4")),
    "rand": (["--rand", "--rand.iterations", "120", "--rand.min-distance", "250", "--rand.max-distance", "450",
              "-L", "2", "--random-lanenumber", "-S", "16.7", "--tls.guess", "--seed", "7"],
             ("2704", None, "299")),
    "g5act": (["--grid", "--grid.number", "5", "--grid.length", "300", "--grid.attach-length", "150",
               "-L", "1", "-S", "16.7", "-j", "traffic_light", "--tls.green.time", "40",
               "--tls.default-type", "actuated", "--tls.layout", "incoming"], ("left3A3", "D3D2", "D0bottom3")),
    "randps": (["--rand", "--rand.iterations", "150", "--rand.min-distance", "250", "--rand.max-distance", "400",
                "-L", "2", "--random-lanenumber", "--random-priority", "-P", "3", "-S", "15.3",
                "-j", "priority_stop", "--tls.guess", "--seed", "11"], ("-945", None, "826")),
}


def import_route(net: Path, frm: str, to: str, toml: Path, via: str | None = None) -> None:
    """``ecotai scenario import`` of one route into ``toml``, its warnings into ``NAME.import.err``
    beside it; a failed import stops the script, naming the route."""
    cmd = [sys.executable, "-c", "from ecotai.cli.main import main; main()", "scenario", "import",
           str(net), f"--from={frm}", f"--to={to}", "--out", str(toml)] + ([f"--via={via}"] if via else [])
    r = subprocess.run(cmd, capture_output=True, text=True)
    toml.with_suffix(".import.err").write_text(r.stderr)
    if r.returncode != 0:
        raise SystemExit(f"{toml.stem}: import failed (exit {r.returncode}): {r.stderr.strip()[-400:]}")


def study_cli(doc: str, table: dict, build_fn, study_name: str) -> None:
    """The scripts' command line: OUT and ``--only`` (a subset of ``table``'s names), the
    scenarios ``build_fn(out, names)`` writes, and ``OUT/study.toml`` over them."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("out", type=Path, help="folder for the networks, scenarios and study.toml")
    ap.add_argument("--only", default=",".join(table), help=f"comma-separated subset of {','.join(table)}")
    args = ap.parse_args()
    names = [n for n in args.only.split(",") if n]
    unknown = [n for n in names if n not in table]
    if unknown:
        raise SystemExit(f"--only: unknown name(s) {', '.join(unknown)} (allowed: {', '.join(table)})")
    tomls = build_fn(args.out, names)
    (args.out / "study.toml").write_text(baseline_eco_study_toml(study_name, tomls))
    print(f"{len(tomls)} scenarios and study.toml in {args.out}")


def build(out: Path, names: list[str]) -> list[Path]:
    """Write ``NAME.net.xml`` and ``NAME.toml`` into ``out`` for each name; returns the TOMLs."""
    from ecotai.sim.network import find_binary

    netgen = find_binary("netgenerate")
    out.mkdir(parents=True, exist_ok=True)
    tomls = []
    for name in names:
        opts, (frm, via, to) = NETWORKS[name]
        net = out / f"{name}.net.xml"
        subprocess.run([netgen, *opts, "-o", str(net)], check=True, capture_output=True, text=True)
        toml = out / f"{name}.toml"
        import_route(net, frm, to, toml, via)
        tomls.append(toml.resolve())
        print(f"{name}: {toml}")
    return tomls


def main() -> None:
    study_cli(__doc__, NETWORKS, build, "generated-networks")


if __name__ == "__main__":
    main()
