"""Your own network: `ecotai scenario import`, driving lanes, the network's programs, traffic, bad input.

The network is built here with netconvert (tests/usernet_build.py): two car lanes per direction
beside a sidewalk (lane 0) and a bike lane (lane 1), an actuated light, a joined cluster crossed
twice and multi-phase programs. Measuring on lane 0 (the sidewalk) fails these tests.
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from click.testing import CliRunner
from ecotai.cli.main import cli
from usernet_build import ROUTE, build  # noqa: E402

from ecotai.errors import EcotaiError
from ecotai.scenario import load_scenario

pytestmark = pytest.mark.sumo


def _run(args):
    return CliRunner().invoke(cli, args)


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("usernet")
    net = build(folder)
    out = folder / "t.toml"
    res = _run(["scenario", "import", str(net), "--from", "AJ1", "--to", "SE", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    return net, out, json.loads(res.stdout), res.stderr


def test_import_measures_the_driving_lanes(imported):
    import sumolib

    net_file, out, info, _err = imported
    assert info["route_edges"] == ROUTE
    net = sumolib.net.readNet(str(net_file), withInternal=True)
    # the car drives lane 2 (lane 0 is the sidewalk, lane 1 the bike lane)
    assert not net.getLane("AJ1_0").allows("passenger") and net.getLane("AJ1_2").allows("passenger")
    s = load_scenario(out)
    j1 = next(g for g in s.signals if g.id == "J1")
    assert j1.position_m == pytest.approx(net.getLane("AJ1_2").getLength(), abs=1e-3)
    # length: lane 2 of every edge (it continues straight on) plus the internal lanes between
    total = 0.0
    for a, b in zip(ROUTE, [*ROUTE[1:], None], strict=True):
        lane = net.getLane(f"{a}_2")
        total += lane.getLength()
        if b is not None:
            conn = next(c for c in lane.getOutgoing() if c.getToLane().getID() == f"{b}_2")
            total += net.getLane(conn.getViaLaneID()).getLength()
    assert s.length_m == pytest.approx(total, abs=0.01)
    assert s.length_m != pytest.approx(sum(net.getEdge(e).getLength() for e in ROUTE), abs=1.0)
    assert s.segments[0].speed_limit_mps == pytest.approx(13.89)
    assert s.segments[-1].speed_limit_mps == pytest.approx(16.67)
    assert [t.id for t in s.stop_signs] == ["S"]
    assert "no elevation" in out.read_text()


def test_joined_cluster_is_one_light_with_two_stop_lines_and_multi_phase(imported):
    _net, out, _info, err = imported
    s = load_scenario(out)
    c = [g for g in s.signals if g.tls_id == "C"]
    assert len(c) == 2 and c[1].position_m - c[0].position_m == pytest.approx(20.0, abs=0.5)
    # the incoming layout: the route's approach is red first, then green, yellow, red again
    assert [p.state for p in c[0].phases] == ["R", "G", "Y", "R"]
    assert c[0].cycle_s == pytest.approx(90.0)
    assert "actuated program '0' runs at its nominal phase durations" in err


def test_network_programs_run_unchanged_and_match_spat(imported):
    from ecotai.sim import build_network
    from ecotai.sim.check import check_network

    net_file, out, _info, _err = imported
    s = load_scenario(out)
    rm = build_network(s, use_cache=False)
    assert rm.depart_lane == 2 and rm.driving_lanes[0] == "AJ1_2"
    assert rm.route_position("AJ1_0", 10.0) is None  # the sidewalk is not the route
    orig = {t.get("id"): [(float(p.get("duration")), p.get("state")) for p in t.iter("phase")]
            for t in ET.parse(net_file).getroot().iter("tlLogic")}
    for t in ET.parse(rm.tls_file).getroot().iter("tlLogic"):
        assert t.get("type") == "static"
        assert [(float(p.get("duration")), p.get("state")) for p in t.iter("phase")] == orig[t.get("id")]
    assert check_network(s, rm, duration_s=200.0)["spat_mismatches"] == 0
    # cross flows on the lights' other approaches, never on the route
    assert rm.cross_routes and all(r[1][0] not in ROUTE for r in rm.cross_routes)


def test_retimed_light_uses_only_the_networks_own_phases(imported, tmp_path):
    from ecotai.sim import build_network
    from ecotai.sim.check import check_network

    net_file, out, _info, _err = imported
    text = out.read_text()
    head, rest = text.split("[[signals]]\nid = \"J1\"", 1)
    block, tail = rest.split("\n\n", 1)
    block = "\n".join(x for x in block.splitlines() if not x.startswith(("phases", "offset_s")))
    block += "\ncycle_s = 80.0\ngreen_s = 30.0\nyellow_s = 3.0\noffset_s = 5.0"
    toml = tmp_path / "retimed.toml"
    toml.write_text(head.replace('net_file = "t.net.xml"', f'net_file = "{net_file}"')
                    + "[[signals]]\nid = \"J1\"" + block + "\n\n" + tail)
    s = load_scenario(toml)
    rm = build_network(s, use_cache=False)
    own = {p.get("state") for t in ET.parse(net_file).getroot().iter("tlLogic") if t.get("id") == "J1"
           for p in t.iter("phase")}
    new = [p.get("state") for t in ET.parse(rm.tls_file).getroot().iter("tlLogic") if t.get("id") == "J1"
           for p in t.iter("phase")]
    assert set(new) <= own and not any(set(x) <= set("Gg") for x in new)
    assert check_network(s, rm, duration_s=200.0)["spat_mismatches"] == 0


@pytest.mark.slow
def _with_routes(imported, tmp_path: Path, name: str, routes_xml: str):
    """The imported scenario with the lead off and ``routes_xml`` as its traffic."""
    net_file, out, _info, _err = imported
    rou = tmp_path / f"{name}.rou.xml"
    rou.write_text(routes_xml)
    text = out.read_text().replace('net_file = "t.net.xml"', f'net_file = "{net_file}"')
    text += f'\n[lead]\nenabled = false\n\n[traffic]\nroute_files = ["{rou}"]\n'
    toml = tmp_path / f"{name}.toml"
    toml.write_text(text)
    return load_scenario(toml)


def test_baseline_drives_the_multilane_route_with_its_own_traffic(imported, tmp_path):
    """Lead off; two cars from a route file ahead of the ego in its lane: the first turns off at J1,
    so the radar target changes to the second (an event), and the ego arrives without violations."""
    from ecotai.controllers import make_controller
    from ecotai.sim import run_simulation

    s = _with_routes(imported, tmp_path, "bg", (
        '<routes>\n  <vType id="bg" lcStrategic="-1" lcSpeedGain="0" lcKeepRight="0" lcCooperative="0"/>\n'
        '  <route id="r1" edges="AJ1 J1s_out"/>\n  <route id="r2" edges="AJ1 J1C1 C1C2 C2S SE"/>\n'
        '  <vehicle id="bg2" type="bg" depart="0" departLane="2" departPos="250" route="r2"/>\n'
        '  <vehicle id="bg1" type="bg" depart="0" departLane="2" departPos="150" route="r1"/>\n</routes>\n'))
    res = run_simulation(s, make_controller("baseline"), 0)
    m = res.summary
    assert m["completed"], m
    assert (m["collisions"], m["red_light_violations"], m["stop_sign_violations"], m["spat_mismatches"]) == (0, 0, 0, 0)
    changes = [e for e in res.events if e.kind == "radar_target"]
    assert [e.detail.split(" (")[0] for e in changes] == ["radar target bg1 -> bg2"]


# -- bad input -----------------------------------------------------------------


def _bad(args, out: Path, *needles):
    res = _run([*args, "--out", str(out)])
    assert res.exit_code == 2, res.output
    lines = [x for x in res.output.splitlines() if x.startswith("Error:")]
    assert len(lines) == 1 and "Traceback" not in res.output, res.output
    for n in needles:
        assert n in lines[0], lines[0]
    assert not out.exists() and not list(out.parent.glob(".import-*"))


def test_bad_edges_and_program(imported, tmp_path):
    net, _out, _info, _err = imported
    o = tmp_path / "x.toml"
    _bad(["scenario", "import", str(net), "--from", "AJ", "--to", "SE"], o, "'AJ'", "closest", "AJ1")
    _bad(["scenario", "import", str(net), "--from", "path", "--to", "SE"], o, "'path'", "does not allow cars")
    _bad(["scenario", "import", str(net), "--from", "SE", "--to", "AJ1"], o, "cannot be reached")
    _bad(["scenario", "import", str(net), "--from", "AJ1", "--to", "SE", "--program", "nope"], o, "'nope'")


def test_bad_files(tmp_path):
    o = tmp_path / "x.toml"
    corrupt = tmp_path / "c.net.xml"
    corrupt.write_text('<net version="1.20">\n  <edge id="a" from="x" to="y">\n')
    _bad(["scenario", "import", str(corrupt), "--from", "a", "--to", "a"], o, str(corrupt))
    other = tmp_path / "o.net.xml"
    other.write_text("<routes>\n  <vehicle id='v' depart='0'/>\n</routes>\n")
    _bad(["scenario", "import", str(other), "--from", "a", "--to", "a"], o, "not a SUMO network")
    notgz = tmp_path / "n.net.xml.gz"
    notgz.write_text("<net/>")
    _bad(["scenario", "import", str(notgz), "--from", "a", "--to", "a"], o, "not a gzip file")
    badosm = tmp_path / "b.osm.gz"
    badosm.write_bytes(b"plain")
    _bad(["scenario", "import", "--osm", str(badosm), "--from", "a", "--to", "a"], o, "not a gzip file")


def test_gzipped_network_imports(imported, tmp_path):
    net, _out, _info, _err = imported
    gz = tmp_path / "t.net.xml.gz"
    gz.write_bytes(gzip.compress(net.read_bytes()))
    res = _run(["scenario", "import", str(gz), "--from", "AJ1", "--to", "SE", "--out", str(tmp_path / "g.toml")])
    assert res.exit_code == 0, res.output
    assert load_scenario(tmp_path / "g.toml").network.net_file.endswith("t.net.xml.gz")


def test_a_network_inside_the_installed_sumo_is_named_by_its_sumo_path(imported, tmp_path, monkeypatch):
    """A network under SUMO_HOME is written as ``sumo:PATH`` and found there on any machine; a
    ``sumo:`` path that no installation has is the field's error."""
    net, _out, _info, _err = imported
    home = tmp_path / "sumohome"
    (home / "tools" / "x").mkdir(parents=True)
    inside = home / "tools" / "x" / "t.net.xml"
    inside.write_bytes(net.read_bytes())
    monkeypatch.setenv("SUMO_HOME", str(home))
    out = tmp_path / "elsewhere" / "s.toml"
    res = _run(["scenario", "import", str(inside), "--from", "AJ1", "--to", "SE", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert 'net_file = "sumo:tools/x/t.net.xml"' in out.read_text()
    assert Path(load_scenario(out).network.net_file) == inside.resolve()
    out.write_text(out.read_text().replace("sumo:tools/x/t.net.xml", "sumo:tools/x/missing.net.xml"))
    with pytest.raises(EcotaiError, match=r"network\.net_file.*tools/x/missing\.net\.xml is not in the installed SUMO"):
        load_scenario(out)


def test_a_light_left_out_of_the_scenario_is_an_error(imported, tmp_path):
    from ecotai.sim import build_network

    net_file, out, _info, _err = imported
    s = load_scenario(out)
    drop = dataclasses.replace(s, signals=tuple(g for g in s.signals if g.id != "C#2"))
    second = next(g for g in s.signals if g.id == "C#2").position_m
    with pytest.raises(EcotaiError, match=f"traffic light 'C' at {second:.1f} m but no signal declares it"):
        build_network(drop, use_cache=False)


def test_sumo_network_warnings_are_shown(imported, tmp_path):
    """An additional file with an all-green program: SUMO's unsafe-green warning reaches the build."""
    from ecotai.sim import build_network

    net_file, out, _info, _err = imported
    n = len(next(t for t in ET.parse(net_file).getroot().iter("tlLogic") if t.get("id") == "J1")
            .find("phase").get("state"))
    add = tmp_path / "allg.add.xml"
    add.write_text(f'<additional><tlLogic id="J1" type="static" programID="allg" offset="0">'
                   f'<phase duration="30" state="{"G" * n}"/><phase duration="30" state="{"r" * n}"/>'
                   "</tlLogic></additional>\n")
    text = out.read_text().replace('net_file = "t.net.xml"', f'net_file = "{net_file}"')
    toml = tmp_path / "w.toml"
    toml.write_text(text + f'\n[traffic]\nadditional_files = ["{add}"]\n')
    rm = build_network(load_scenario(toml), use_cache=False)
    assert any("Unsafe green" in w for w in rm.net_warnings), rm.net_warnings
    assert not build_network(load_scenario(out), use_cache=False).net_warnings


def _osm(path: Path) -> None:
    """A small OSM file: a 4-lane secondary road with two signalized cross streets."""
    out = ['<?xml version="1.0" encoding="UTF-8"?>', '<osm version="0.6" generator="ecotai-test">']
    main, nid = [], 1
    for k in range(9):
        tag = '<tag k="highway" v="traffic_signals"/>' if k in (3, 6) else ""
        out.append(f'  <node id="{nid}" lat="52.0" lon="{13.0 + k * 0.0025:.5f}">{tag}</node>')
        main.append(nid)
        nid += 1
    ways = ['  <way id="100">' + "".join(f'<nd ref="{n}"/>' for n in main)
            + '<tag k="highway" v="secondary"/><tag k="lanes" v="4"/><tag k="maxspeed" v="50"/></way>']
    for i, k in enumerate((3, 6)):
        lon = 13.0 + k * 0.0025
        out.append(f'  <node id="{nid}" lat="52.0015" lon="{lon:.5f}"/>')
        out.append(f'  <node id="{nid + 1}" lat="51.9985" lon="{lon:.5f}"/>')
        ways.append(f'  <way id="{200 + i}"><nd ref="{nid}"/><nd ref="{main[k]}"/><nd ref="{nid + 1}"/>'
                    '<tag k="highway" v="residential"/></way>')
        nid += 2
    path.write_text("\n".join([*out, *ways, "</osm>"]) + "\n")


def test_osm_import_builds_a_car_network_with_the_osm_tooling_options(tmp_path):
    osm = tmp_path / "avenue.osm"
    _osm(osm)
    out = tmp_path / "avenue.toml"
    res = _run(["scenario", "import", "--osm", str(osm), "--from", "100#0", "--to", "100#2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    s = load_scenario(out)
    assert Path(s.network.net_file).name == "avenue.net.xml.gz"
    assert len(s.signals) == 2 and s.length_m == pytest.approx(1340.0, rel=0.05)
    assert s.speed_limit_at(10.0) == pytest.approx(50 / 3.6, abs=0.01)
    assert "actuated program" in res.stderr


def test_a_route_with_no_driving_lane_through(tmp_path):
    """a_0 -> b_0 only, b_1 -> c_1 only: every path from a to c needs a lane change on b."""
    import subprocess

    (tmp_path / "n.nod.xml").write_text('<nodes><node id="1" x="0" y="0"/><node id="2" x="200" y="0"/>'
                                        '<node id="3" x="400" y="0"/><node id="4" x="600" y="0"/></nodes>\n')
    (tmp_path / "n.edg.xml").write_text(
        "<edges>" + "".join(f'<edge id="{e}" from="{a}" to="{b}" numLanes="2" speed="13.9"/>'
                            for e, a, b in (("a", 1, 2), ("b", 2, 3), ("c", 3, 4))) + "</edges>\n")
    (tmp_path / "n.con.xml").write_text('<connections><connection from="a" to="b" fromLane="0" toLane="0"/>'
                                        '<connection from="b" to="c" fromLane="1" toLane="1"/></connections>\n')
    subprocess.run(["netconvert", "-n", "n.nod.xml", "-e", "n.edg.xml", "-x", "n.con.xml", "-o", "n.net.xml"],
                   cwd=tmp_path, check=True, capture_output=True, timeout=120)
    _bad(["scenario", "import", str(tmp_path / "n.net.xml"), "--from", "a", "--to", "c"], tmp_path / "n.toml",
         "no driving lane of edge 'a' continues to 'b'")


def test_a_shortest_path_that_needs_a_lane_change_gives_way_to_one_that_does_not(tmp_path):
    """a -> b -> c (600 m) needs a lane change on b (a_0 -> b_0 only, b_1 -> c_1 only); the detour
    a -> x -> y -> c over node 5 is drivable on one lane: the import takes it and says so."""
    import subprocess

    (tmp_path / "n.nod.xml").write_text('<nodes><node id="1" x="0" y="0"/><node id="2" x="200" y="0"/>'
                                        '<node id="3" x="400" y="0"/><node id="4" x="600" y="0"/>'
                                        '<node id="5" x="300" y="150"/></nodes>\n')
    (tmp_path / "n.edg.xml").write_text(
        "<edges>" + "".join(f'<edge id="{e}" from="{a}" to="{b}" numLanes="{n}" speed="13.9"/>'
                            for e, a, b, n in (("a", 1, 2, 2), ("b", 2, 3, 2), ("c", 3, 4, 2),
                                               ("x", 2, 5, 1), ("y", 5, 3, 1))) + "</edges>\n")
    (tmp_path / "n.con.xml").write_text('<connections><connection from="a" to="b" fromLane="0" toLane="0"/>'
                                        '<connection from="a" to="x" fromLane="1" toLane="0"/>'
                                        '<connection from="b" to="c" fromLane="1" toLane="1"/></connections>\n')
    subprocess.run(["netconvert", "-n", "n.nod.xml", "-e", "n.edg.xml", "-x", "n.con.xml", "-o", "n.net.xml"],
                   cwd=tmp_path, check=True, capture_output=True, timeout=120)
    out = tmp_path / "n.toml"
    res = _run(["scenario", "import", str(tmp_path / "n.net.xml"), "--from", "a", "--to", "c", "--out", str(out),
                "--json"])
    assert res.exit_code == 0, res.output
    assert "needs a lane change" in res.stderr and "without a lane change: 4 edges" in res.stderr, res.stderr
    assert list(load_scenario(out).network.edges) == ["a", "x", "y", "c"]
    # forced through b by --via, no route avoids the lane change: the error names it
    _bad(["scenario", "import", str(tmp_path / "n.net.xml"), "--from", "a", "--via", "b", "--to", "c"],
         tmp_path / "v.toml", "no driving lane of edge 'a' continues to 'b'", "avoids a lane change")


def test_eco_sees_and_holds_the_cross_approaches_of_an_imported_all_way_stop(imported, tmp_path):
    """S is an all-way stop of the user's network: its cross approaches (Sn_in, Ss_in) are read
    like the suite's (any incoming edge but the ego's own), so cross cars that stop after the
    ego are held for it and the ego crosses between the others without contact."""
    from test_eco_controller import FAST

    from ecotai.controllers.eco import EcoController
    from ecotai.sim import run_simulation

    scen = _with_routes(imported, tmp_path, "cross", (
        '<routes>\n  <route id="nb" edges="Ss_in Sn_out"/>\n  <route id="sb" edges="Sn_in Ss_out"/>\n'
        '  <flow id="xn" route="nb" begin="0" end="400" period="7" departSpeed="max"/>\n'
        '  <flow id="xs" route="sb" begin="2" end="400" period="7" departSpeed="max"/>\n</routes>\n'))
    res = run_simulation(scen, EcoController(predictor="cv", settings=FAST), 0)
    m = res.summary
    assert m["completed"], m
    assert (m["collisions"], m["red_light_violations"], m["stop_sign_violations"]) == (0, 0, 0)
    held = [e for e in res.events if e.kind == "cross_yield"]
    assert any("held" in e.detail and " at S " in e.detail for e in held), [e.detail for e in res.events]
    assert sum("held" in e.detail for e in held) == sum("released" in e.detail for e in held)
