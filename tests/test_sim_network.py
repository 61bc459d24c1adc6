"""SUMO network build: stop lines where the TOML puts them, signals that follow SPaT, user networks."""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from ecotai.errors import EcotaiError
from ecotai.scenario import load_scenario

pytestmark = pytest.mark.sumo
MINI = Path(__file__).parent / "data" / "scenario_mini.toml"


@pytest.fixture(scope="module")
def route19_net():
    from ecotai.sim import build_network

    s = load_scenario("route19")
    return s, build_network(s)


def test_route19_builds_with_signals_and_stops_where_the_toml_puts_them(route19_net):
    s, rm = route19_net
    assert rm.route_length_m == pytest.approx(s.length_m, abs=0.05)
    for f in (*s.signals, *s.stop_signs):
        assert rm.stop_lines[f.id] == pytest.approx(f.position_m, abs=0.05), f.id
    types = {j.get("id"): j.get("type") for j in ET.parse(rm.net_file).getroot().iter("junction")}
    assert sum(types[g.id] == "traffic_light" for g in s.signals) == 5
    assert sum(types[t.id] == "allway_stop" for t in s.stop_signs) == 2
    tls_ids = {t.get("id") for t in ET.parse(rm.tls_file).getroot().iter("tlLogic")}
    assert tls_ids == {g.id for g in s.signals}


def test_route19_signals_follow_spat(route19_net):
    from ecotai.sim.check import check_network

    s, rm = route19_net
    report = check_network(s, rm, duration_s=200.0)
    assert report["spat_mismatches"] == 0


def test_cache_hit_is_the_same_network(route19_net):
    from ecotai.sim import build_network

    s, rm = route19_net
    again = build_network(s)
    assert again.cache_key == rm.cache_key and again.net_file == rm.net_file


def test_user_supplied_network(tmp_path):
    from ecotai.sim import build_network

    s = load_scenario(MINI)
    built = build_network(s)
    net = tmp_path / "mine.net.xml"
    net.write_bytes(Path(built.net_file).read_bytes())
    text = MINI.read_text().replace("[network]", f'[network]\nnet_file = "{net.name}"\nedges = {built.route_edges!r}'.replace("'", '"'))
    text = text.replace("exit_length_m = 200.0\n", "")
    toml = tmp_path / "mine.toml"
    toml.write_text(text)
    user = load_scenario(toml)
    rm = build_network(user, use_cache=False)
    for f in (*user.signals, *user.stop_signs):
        assert rm.stop_lines[f.id] == pytest.approx(f.position_m, abs=0.05)
    # a signal the network does not have where the TOML says
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("position_m = 1000.0", "position_m = 1100.0"))
    with pytest.raises(EcotaiError, match="signals"):
        build_network(load_scenario(bad), use_cache=False)


def test_missing_netconvert_is_a_clear_error(monkeypatch, tmp_path):
    import sumo

    from ecotai.sim import network

    monkeypatch.setattr(sumo, "SUMO_HOME", str(tmp_path))
    monkeypatch.delenv("SUMO_HOME", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("ECOTAI_CACHE", str(tmp_path / "cache"))
    with pytest.raises(EcotaiError, match="netconvert.*not found"):
        network.build_network(dataclasses.replace(load_scenario(MINI), seed=123))
