"""scripts/study_set.py: each study's command, and the counts read back from its ``--json``
(a stand-in ``ecotai`` that logs its arguments and answers with canned target counts)."""

from __future__ import annotations

import json
import stat
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "study_set.py"

FAKE = """#!{python}
import json, sys
with open({log!r}, "a") as fh:
    fh.write(json.dumps(sys.argv[1:]) + "\\n")
if "--driver" in sys.argv:
    sys.exit(3)  # the Krauss run fails
met = 20 if sys.argv[1] == "compare" else 7
print(json.dumps({{"targets": {{"eco+gru": {{"trips": 28, "met": met, "compared": 28,
      "fuel_change_pct": -15.0, "time_change_pct": 2.0, "per_target": {{}}, "missed": []}}}}}}))
"""


def _fake(tmp_path: Path) -> tuple[Path, Path]:
    log = tmp_path / "calls.jsonl"
    exe = tmp_path / "ecotai"
    exe.write_text(FAKE.format(python=sys.executable, log=str(log)))
    exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    return exe, log


def test_each_study_runs_its_readme_command_and_the_counts_add_up(tmp_path):
    exe, log = _fake(tmp_path)
    out = tmp_path / "set"
    p = subprocess.run([sys.executable, str(SCRIPT), str(out), "--only", "suite,s4,krauss,rc3131",
                        "--ecotai", str(exe), "--json"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 1, p.stderr  # a study failed
    d = json.loads(p.stdout)
    assert d["studies"]["suite"]["met"] == 20 and d["studies"]["s4"]["met"] == 7
    assert d["studies"]["rc3131"]["met"] == 7 and "exit 3" in d["studies"]["krauss"]["error"]
    assert d["total"] == {"met": 34, "trips": 84, "failed_studies": ["krauss"]}
    calls = [json.loads(line) for line in log.read_text().splitlines()]
    suite, s4, krauss, rc = calls
    assert suite[:6] == ["compare", "--suite", "--departures", "0-1", "--controllers", "baseline,eco+gru"]
    assert krauss[krauss.index("--driver") + 1] == "krauss"
    assert s4[0] == "study" and "seeds = { count = 4 }" in Path(s4[1]).read_text()
    # the seed-3131 corridors were written by scripts/random_corridors.py, and their study run
    assert rc[0] == "study" and rc[1] == str(out / "rc3131-scenarios" / "study.toml")
    assert len(list((out / "rc3131-scenarios").glob("rc_*.toml"))) == 14
    assert (out / "suite.json").exists() and (out / "krauss.log").exists()


@pytest.mark.sumo
def test_the_turn_routes_are_imported_for_their_study(tmp_path):
    """scripts/turn_routes.py through the set: the nine routes imported (SUMO's grid6, square,
    kuehne and RiLSA example 2 networks, five netgenerate ones), their study run on them."""
    exe, log = _fake(tmp_path)
    out = tmp_path / "set"
    p = subprocess.run([sys.executable, str(SCRIPT), str(out), "--only", "turns", "--ecotai", str(exe), "--json"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    (call,) = [json.loads(line) for line in log.read_text().splitlines()]
    assert call[:2] == ["study", str(out / "turns-scenarios" / "study.toml")]
    names = sorted(f.stem for f in (out / "turns-scenarios").glob("turn_*.toml"))
    assert names == sorted(f"turn_{n}" for n in ("grid6", "square", "kuehne", "g5tl", "g4inc", "spider", "rand",
                                                  "g5act", "rilsa2"))
    assert "lane change" in (out / "turns-scenarios" / "turn_g5tl.import.err").read_text()


def test_an_unknown_study_is_named():
    p = subprocess.run([sys.executable, str(SCRIPT), "/tmp/never", "--only", "suite,warp"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "unknown warp" in p.stderr and "rc3131" in p.stderr
