"""The study set behind the README's "Where it stands" rows, in one command.

    python scripts/study_set.py /tmp/set --jobs 2                 # all ten, 41-75 min on 2 cores
    python scripts/study_set.py /tmp/set --only suite,rc3131 --json

Each study runs with the command of its README row through the ``ecotai`` CLI, into
OUT/NAME (scenario folders the scripts write into OUT/NAME-scenarios), and its
issue-14 target counts are read from that command's ``--json`` (``"targets"``,
``ecotai/targets.py``): trips on every target, each target's count, the mean
SoC-corrected fuel and travel-time change against the human driver of the same trip.
Prints one line per study and the total; ``--json`` prints ``{"studies": {NAME: {...}},
"total": {...}}``. A controller change is judged on the whole set, never on one
study: the closed loop is chaotic, and a change that helps one scenario family often
costs another.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RUN = "eco+gru"
S4_TOML = """[study]
name = "s4"
scenarios = ["suite"]
departures = [0]
seeds = { count = 4 }
drivers = ["idm"]
runs = ["baseline", "eco:gru"]
"""
SUITE = ["compare", "--suite", "--departures", "0-1", "--controllers", "baseline,eco+gru"]


def _study(out: Path, name: str, toml: Path, jobs: int) -> list[str]:
    return ["study", str(toml), "--jobs", str(jobs), "--out", str(out / name), "--no-plots", "--json"]


def _generated(script: str, *args: str):
    """A study over the scenarios a repository script writes (its study.toml)."""
    def make(out: Path, name: str, jobs: int) -> list[str]:
        folder = out / f"{name}-scenarios"
        subprocess.run([sys.executable, str(HERE / script), str(folder), *args], check=True,
                       stdout=subprocess.DEVNULL)
        return _study(out, name, folder / "study.toml", jobs)
    return make


def _s4(out: Path, name: str, jobs: int) -> list[str]:
    toml = out / "s4seeds.toml"
    toml.write_text(S4_TOML)
    return _study(out, name, toml, jobs)


#: name -> (what it is, command builder (out, name, jobs) -> ecotai arguments)
STUDIES = {
    "suite": ("suite, 17 scenarios x 2 departures",
              lambda out, name, jobs: [*SUITE, "--jobs", str(jobs), "--json", "--csv", str(out / f"{name}.csv")]),
    "s4": ("suite, four seeds", _s4),
    "krauss": ("suite, Krauss human",
               lambda out, name, jobs: [*SUITE, "--driver", "krauss", "--jobs", str(jobs), "--json",
                                        "--csv", str(out / f"{name}.csv")]),
    "shifted": ("suite with shifted offsets", _generated("shift_suite_offsets.py")),
    "gennets": ("generated networks (netgenerate)", _generated("generated_networks.py")),
    "rc7007": ("random corridors, seed 7007", _generated("random_corridors.py", "--seed", "7007")),
    "rc9009": ("random corridors, seed 9009", _generated("random_corridors.py", "--seed", "9009")),
    "rc3131": ("random corridors, seed 3131", _generated("random_corridors.py", "--seed", "3131")),
    "turns": ("routes that turn through junctions", _generated("turn_routes.py")),
    "route19": ("route19, departures 0-4",
                lambda out, name, jobs: ["compare", "--departures", "0-4", "--controllers", "baseline,eco+gru",
                                         "--jobs", str(jobs), "--json", "--no-plots", "--csv",
                                         str(out / f"{name}.csv")]),
}


def run_one(out: Path, name: str, jobs: int, ecotai: str) -> dict:
    """Run study ``name``; its ``targets`` entry for ``RUN`` with the wall time, or ``{"error"}``."""
    t0 = time.time()
    try:
        args = STUDIES[name][1](out, name, jobs)
    except subprocess.CalledProcessError as e:
        return {"error": f"writing the scenarios failed (exit {e.returncode})"}
    log = out / f"{name}.log"
    with open(log, "w") as err:
        proc = subprocess.run([ecotai, *args], stdout=subprocess.PIPE, stderr=err, text=True)
    (out / f"{name}.json").write_text(proc.stdout)
    if proc.returncode != 0:
        return {"error": f"exit {proc.returncode}; see {log}"}
    t = json.loads(proc.stdout).get("targets", {}).get(RUN)
    if t is None:
        return {"error": f"no {RUN} trips in {out / (name + '.json')}"}
    return {**t, "wall_s": round(time.time() - t0, 1)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path, help="results folder (one sub-folder, .json and .log per study)")
    ap.add_argument("--only", default=",".join(STUDIES), help=f"comma-separated subset of {','.join(STUDIES)}")
    ap.add_argument("--jobs", type=int, default=2, help="parallel trips per study [default: 2]")
    ap.add_argument("--ecotai", default="ecotai", help="the ecotai command [default: ecotai on PATH]")
    ap.add_argument("--json", action="store_true", help='print {"studies": {...}, "total": {...}} as JSON')
    args = ap.parse_args()
    names = [n.strip() for n in args.only.split(",") if n.strip()]
    bad = [n for n in names if n not in STUDIES]
    if bad or not names:
        ap.error(f"--only {args.only!r}: unknown {', '.join(bad) or '(empty)'} (allowed: {', '.join(STUDIES)})")
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs}: allowed >= 1")
    args.out.mkdir(parents=True, exist_ok=True)
    res: dict[str, dict] = {}
    for i, name in enumerate(names, 1):
        print(f"[{i}/{len(names)}] {name}: {STUDIES[name][0]} ...", file=sys.stderr, flush=True)
        res[name] = run_one(args.out, name, args.jobs, args.ecotai)
        r = res[name]
        print(f"    {r['error']}" if "error" in r else
              f"    {r['met']} of {r['trips']} on every target, fuel {r['fuel_change_pct']:+.1f} %, "
              f"time {r['time_change_pct']:+.1f} % ({r['wall_s'] / 60:.1f} min)", file=sys.stderr, flush=True)
    ok = [r for r in res.values() if "error" not in r]
    total = {"met": sum(r["met"] for r in ok), "trips": sum(r["trips"] for r in ok),
             "failed_studies": [n for n, r in res.items() if "error" in r]}
    if args.json:
        print(json.dumps({"studies": res, "total": total}, indent=2))
    else:
        for n, r in res.items():
            print(f"{n:8s} {STUDIES[n][0]:36s} " + (r["error"] if "error" in r else
                  f"{r['met']:3d} of {r['trips']:3d}  fuel {r['fuel_change_pct']:+6.1f} %  "
                  f"time {r['time_change_pct']:+5.1f} %"))
        print(f"total: {total['met']} of {total['trips']} eco trips on every target"
              + (f"; failed: {', '.join(total['failed_studies'])}" if total["failed_studies"] else ""))
    return 1 if total["failed_studies"] else 0


if __name__ == "__main__":
    sys.exit(main())
