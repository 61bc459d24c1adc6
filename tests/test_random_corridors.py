"""scripts/random_corridors.py: the corridors load as valid scenarios the eco controller accepts."""

from __future__ import annotations

import importlib.util
import random
from pathlib import Path

from ecotai.controllers.eco import EcoSettings, check_scenario
from ecotai.scenario import load_scenario
from ecotai.study.spec import load_study

_SPEC = importlib.util.spec_from_file_location(
    "random_corridors", Path(__file__).resolve().parents[1] / "scripts" / "random_corridors.py")
rc = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(rc)


def test_random_corridors_are_valid_scenarios_and_reproducible(tmp_path, monkeypatch):
    monkeypatch.setattr("sys.argv", ["random_corridors.py", str(tmp_path), "--count", "12", "--seed", "7007"])
    rc.main()
    files = sorted(tmp_path.glob("rc_*.toml"), key=lambda f: int(f.stem.split("_")[1]))
    assert len(files) == 12
    kinds, n_signals, n_stops = set(), 0, 0
    for f in files:
        sc = load_scenario(str(f))
        check_scenario(sc, EcoSettings())  # raises on a scenario no plan can serve
        pos = sorted([s.position_m for s in sc.signals] + [s.position_m for s in sc.stop_signs])
        assert all(b - a >= 180 for a, b in zip(pos[:-1], pos[1:], strict=True))
        assert pos[0] >= 150 and pos[-1] <= sc.length_m - 150
        assert all(s.green_s >= 12 for s in sc.signals)
        kinds.add(f.read_text().splitlines()[0].split(":")[1].split(",")[0].strip())
        n_signals += len(sc.signals)
        n_stops += len(sc.stop_signs)
    assert n_signals > 12 and n_stops >= 1 and len(kinds) >= 3
    spec = load_study(tmp_path / "study.toml")
    assert len(spec.scenarios) == 12 and len(spec.trips()) == 12 * 2 * 2
    # the same seed writes the same corridor, another seed another
    one = rc.corridor(random.Random(7007), "rc_0", 7007)
    assert one == files[0].read_text()
    assert rc.corridor(random.Random(7008), "rc_0", 7008) != one
