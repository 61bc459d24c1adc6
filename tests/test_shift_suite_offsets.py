"""scripts/shift_suite_offsets.py: re-timed suite copies that load, drawn lights shifted, real networks' departures."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from ecotai.scenario import load_scenario, suite_scenarios
from ecotai.study.spec import load_study

_SPEC = importlib.util.spec_from_file_location(
    "shift_suite_offsets", Path(__file__).resolve().parents[1] / "scripts" / "shift_suite_offsets.py")
sso = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(sso)


def test_shifted_copies_move_the_lights_or_on_a_real_network_the_departures(tmp_path, monkeypatch):
    monkeypatch.setattr("sys.argv", ["shift_suite_offsets.py", str(tmp_path)])
    sso.main()
    names = [n.split("/", 1)[1] for n in suite_scenarios()]
    assert sorted(f.stem for f in tmp_path.glob("*_fz.toml")) == sorted(f"{n}_fz" for n in names)
    moved_offsets = moved_departures = 0
    for n in names:
        orig, copy = load_scenario(f"suite/{n}"), load_scenario(str(tmp_path / f"{n}_fz.toml"))
        assert copy.seed == orig.seed + 7 and copy.name == f"{orig.name}_fz"
        shift = {round(b.offset_s - a.offset_s, 6) for a, b in zip(orig.signals, copy.signals, strict=True)}
        dep = {round(b - a, 6) for a, b in zip(orig.departures_s, copy.departures_s, strict=True)}
        if orig.network.net_file is None:
            assert dep == {0.0} and len(shift) <= 1 and (not orig.signals or shift.pop() in (17, 29, 41, 53))
            moved_offsets += bool(orig.signals)
        else:  # the network's programs stay; the cars meet them later
            assert shift == {0.0} and len(dep) == 1 and dep.pop() in (17, 29, 41, 53)
            moved_departures += 1
    assert moved_offsets >= 12 and moved_departures >= 2
    assert len(load_study(str(tmp_path / "study.toml")).trips()) == 2 * 2 * len(names)
