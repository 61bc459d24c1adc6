"""``ecotai scenario import``: a scenario TOML derived from a SUMO network (or an OSM file).

Everything is read from the network with sumolib, on the route's *driving
lanes* (:mod:`ecotai.sim.lanes`): the route is the shortest car-permitted
path through the ``via`` edges; ``length_m``, stop lines, speed-limit
segments and grade are measured on those lanes (internal junction lanes
included); every traffic light on the route gets the program SUMO will run
(or ``program``) and the route movement's SPaT from its state strings
(:mod:`ecotai.sim.programs`); ``allway_stop`` / ``priority_stop`` junctions
where the route must stop become stop signs. What had to be approximated is
returned as warnings (one line each). The TOML is validated by loading it
before it replaces ``out``: a failure leaves no file behind.
"""

from __future__ import annotations

import difflib
import gzip
import math
import os
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from ecotai.errors import ConfigError, EcotaiError
from ecotai.paths import SUMO_PREFIX, sumo_homes
from ecotai.sim import lanes as L
from ecotai.sim import programs as P

OSM_TYPEMAP = "osmNetconvert.typ.xml"
"""netconvert type map for OSM roads (SUMO's ``data/typemap``), as osmWebWizard uses it."""
OSM_OPTIONS = ("--geometry.remove", "--ramps.guess", "--junctions.join", "--tls.guess-signals",
               "--tls.discard-simple", "--tls.join", "--output.original-names", "--output.street-names",
               "--tls.default-type", "actuated", "--keep-edges.by-vclass", "passenger")
"""osmBuild's DEFAULT_NETCONVERT_OPTS plus what osmWebWizard adds for a car-only network."""
DEFAULT_DEPARTURES_S = (0.0, 45.0)
"""Lead departures written into an imported scenario [s] (edit them to taste)."""
MIN_SPACING_M = 30.0
"""The scenario default for the spacing of distinct lights / stop signs [m]."""
GRADE_LIMIT = 0.08
"""Largest grade a scenario segment allows [-]."""
HEAD_BYTES = 65536
"""How much of a file is read to tell a network (``<net``) from other XML (netconvert's header comments)."""


@dataclass
class Imported:
    """The result of an import: the TOML text written and what it holds."""

    toml: str
    """The scenario TOML as written."""
    out: Path
    """Where it was written."""
    route_edges: list[str]
    """The route (edge ids)."""
    length_m: float
    """Route length on the driving lanes [m]."""
    signals: list[dict]
    """One entry per signal stop line (id, tls_id, program_id, link, position_m, offset_s, phases, ...)."""
    stop_signs: list[dict]
    """One entry per stop sign (id, position_m, junction type)."""
    warnings: list[str] = field(default_factory=list)
    """What had to be approximated, one line each."""


def _check_file(path: Path) -> None:
    if not path.is_file():
        raise EcotaiError(f"{path}: no such file")
    with path.open("rb") as fh:
        head = fh.read(2)
    if path.name.endswith(".gz"):
        if head != b"\x1f\x8b":
            raise EcotaiError(f"{path}: ends in .gz but is not a gzip file")
        try:
            with gzip.open(path, "rb") as fh:
                text = fh.read(HEAD_BYTES)
        except OSError as exc:
            raise EcotaiError(f"{path}: not a readable gzip file ({exc})") from None
    else:
        with path.open("rb") as fh:
            text = fh.read(HEAD_BYTES)
    if b"<net" not in text:
        if b"<osm" in text:
            raise EcotaiError(f"{path}: an OpenStreetMap file, not a SUMO network (use --osm {path.name})")
        raise EcotaiError(f"{path}: not a SUMO network (no <net> element at its start)")


def read_network(path: Path):
    """A sumolib network with internal lanes and programs; bad files raise one ``EcotaiError``."""
    import sumolib

    _check_file(path)
    try:
        net = sumolib.net.readNet(str(path), withInternal=True, withPrograms=True)
    except Exception as exc:  # noqa: BLE001 - sax errors, bad attributes: all mean a corrupt file
        raise EcotaiError(f"{path}: not a readable SUMO network ({type(exc).__name__}: {exc})") from None
    if not net.getEdges(withInternal=False):
        raise EcotaiError(f"{path}: not a SUMO network (it has no edges)")
    return net


def build_osm(osm: Path, out_net: Path, binary: str) -> list[str]:
    """netconvert an OSM file into a car network (``OSM_OPTIONS``); returns its warning lines."""
    _check_osm(osm)
    import sumo

    typemap = Path(sumo.SUMO_HOME) / "data" / "typemap" / OSM_TYPEMAP
    cmd = [binary, "--osm-files", str(osm), "-o", str(out_net), *OSM_OPTIONS]
    if typemap.is_file():
        cmd[1:1] = ["-t", str(typemap)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise EcotaiError(f"netconvert failed on {osm}: {exc}") from None
    lines = [x.strip() for x in (proc.stderr or "").splitlines() if x.strip()]
    if proc.returncode != 0 or not out_net.is_file():
        errs = [x for x in lines if x.startswith("Error")] or lines
        raise EcotaiError(f"netconvert failed on {osm} (exit {proc.returncode}): {errs[-1] if errs else 'no output'}")
    return [x for x in lines if x.startswith("Warning")]


def _check_osm(path: Path) -> None:
    if not path.is_file():
        raise EcotaiError(f"{path}: no such file")
    opener = gzip.open if path.name.endswith(".gz") else open
    if path.name.endswith(".gz"):
        with path.open("rb") as fh:
            if fh.read(2) != b"\x1f\x8b":
                raise EcotaiError(f"{path}: ends in .gz but is not a gzip file")
    with opener(path, "rb") as fh:
        if b"<osm" not in fh.read(4096):
            raise EcotaiError(f"{path}: not an OpenStreetMap XML file (no <osm> element at its start)")


def _edge(net, eid: str, what: str, source: str):
    if not net.hasEdge(eid) or net.getEdge(eid).getFunction() == "internal":
        ids = [e.getID() for e in net.getEdges(withInternal=False)]
        close = difflib.get_close_matches(eid, ids, n=3, cutoff=0.5)
        raise ConfigError(source, what, f"edge {eid!r} is not in the network",
                          "closest: " + ", ".join(close) if close else "an edge id of the network")
    e = net.getEdge(eid)
    if not e.allows(L.VCLASS):
        raise ConfigError(source, what, f"edge {eid!r} does not allow cars (vClass passenger)")
    return e


def route_edges(net, start: str, end: str, via: tuple[str, ...], source: str,
                warnings: list[str] | None = None) -> list[str]:
    """The shortest car-permitted path ``start`` -> ``via`` ... -> ``end`` (edge ids). When that
    path needs a lane change, the shortest one that does not (``lanes.lane_route``), with a
    line in ``warnings`` saying so; when there is none, the lane change is the error."""
    names = ["--from", *(["--via"] * len(via)), "--to"]
    stops = [_edge(net, e, n, source) for e, n in zip((start, *via, end), names, strict=True)]
    edges: list[str] = [stops[0].getID()]
    for a, b in zip(stops, stops[1:], strict=False):
        if a == b:
            continue
        path, _cost = net.getShortestPath(a, b, vClass=L.VCLASS)
        if not path:
            raise ConfigError(source, "--via" if len(stops) > 2 else "--to",
                              f"edge {b.getID()!r} cannot be reached from {a.getID()!r} by car")
        edges += [e.getID() for e in path[1:]]
    try:
        L.driving_path(net, edges, source)
    except EcotaiError as err:
        lane_edges = L.lane_route(net, stops)
        if lane_edges is None:
            raise EcotaiError(f"{err}; no route through the given edges avoids a lane change "
                              "(choose other --from/--via/--to edges)") from None
        longer = sum(net.getEdge(e).getLength() for e in lane_edges) - sum(net.getEdge(e).getLength() for e in edges)
        if warnings is not None:
            warnings.append(f"the shortest path ({len(edges)} edges) needs a lane change ({err.args[0].split(': ', 1)[-1]}); "
                            f"the route is the shortest one drivable without a lane change: {len(lane_edges)} edges, "
                            f"{longer:+.0f} m")
        edges = lane_edges
    return edges


def _segments(net, w: L.PathWalk, warnings: list[str]) -> tuple[list[tuple[float, float, float, float]], bool]:
    """(start, end, speed, grade) merged where equal; and whether the network has elevation."""
    shapes = {lid: net.getLane(lid).getShape3D() for lid in w.lanes}
    has_z = any(abs(p[2]) > 1e-9 for s in shapes.values() for p in s)
    raw = []
    for lid in w.lanes:
        a = w.offsets[lid]
        b = a + w.lengths[lid]
        if b - a < 1e-6:
            continue
        grade = 0.0
        if has_z:
            z = shapes[lid]
            grade = (z[-1][2] - z[0][2]) / (b - a)
        raw.append([a, b, round(w.speeds[lid], 2), round(grade, 3)])
    if any(abs(r[3]) > GRADE_LIMIT for r in raw):
        warnings.append(f"grade beyond +-{GRADE_LIMIT:g} on the route, clipped to it")
    if any(not 1.0 <= r[2] <= 40.0 for r in raw):
        warnings.append("lane speeds outside 1..40 m/s on the route, clipped to that range")
    segs: list[list[float]] = []
    for a, b, v, g in raw:
        v = min(max(v, 1.0), 40.0)
        g = min(max(g, -GRADE_LIMIT), GRADE_LIMIT)
        if segs and segs[-1][2] == v and segs[-1][3] == g:
            segs[-1][1] = b
        else:
            segs.append([a, b, v, g])
    return [tuple(s) for s in segs], has_z


def _n_green_windows(phases: list[tuple[float, str]]) -> int:
    runs = [c for _d, c in phases]
    n = sum(1 for k, c in enumerate(runs) if c == "G" and (k == 0 or runs[k - 1] != "G"))
    if n > 1 and runs[0] == "G" and runs[-1] == "G":
        n -= 1
    return n


def derive(net, edges: list[str], program: str | None, source: str):
    """Route, measurements, signals and stop signs of a route; returns (walk, segments, has_z, signals,
    stops, warnings)."""
    warnings: list[str] = []
    w = L.walk(net, edges, L.driving_path(net, edges, source))
    segs, has_z = _segments(net, w, warnings)
    signals: list[dict] = []
    seen: dict[str, int] = {}
    used_program = False
    for c in w.crossings:
        if c.tls_id:
            tl = net.getTLS(c.tls_id)
            try:
                prog = P.select_program(tl, program, source)
                used_program = used_program or program is not None
            except ConfigError:
                if program is None:
                    raise
                prog = P.select_program(tl, None, source)
            phases = P.route_phases(prog, c.link_index)
            seen[c.tls_id] = seen.get(c.tls_id, 0) + 1
            sid = c.tls_id if seen[c.tls_id] == 1 else f"{c.tls_id}#{seen[c.tls_id]}"
            if not P.is_static(prog) and seen[c.tls_id] == 1:
                warnings.append(f"light {c.tls_id}: {prog.getType()} program {prog._id!r} runs at its nominal "
                                "phase durations")
            n_green = _n_green_windows(phases)
            if n_green > 1:
                warnings.append(f"light {sid}: {n_green} green windows per cycle for the route")
            if n_green == 0:
                raise EcotaiError(f"{source}: light {c.tls_id} never gives the route ({c.from_edge}) green "
                                  f"in program {prog._id!r}")
            if any(P.route_phases(prog, i) != phases for i in c.parallel_links):
                warnings.append(f"light {sid}: lanes of approach {c.from_edge} have different states; "
                                f"the SPaT is the driving lane's (link {c.link_index})")
            signals.append({"id": sid, "tls_id": c.tls_id, "program_id": prog._id, "link": c.link_index,
                            "position_m": c.stop_line_m, "offset_s": float(prog.getOffset()), "phases": phases,
                            "junction": c.junction_id, "type": prog.getType()})
    if program is not None and not used_program:
        raise ConfigError(source, "--program", f"{program!r} is not a program of any light on the route",
                          "a programID of a route light")
    stops = [{"id": c.junction_id, "position_m": c.stop_line_m, "type": c.junction_type} for c in w.crossings
             if not c.tls_id and c.junction_type in ("allway_stop", "priority_stop") and c.link_state in "sw"]
    return w, segs, has_z, signals, stops, warnings


def _spacing(signals: list[dict], stops: list[dict]) -> float:
    feats = sorted([(s["position_m"], s["tls_id"]) for s in signals] + [(s["position_m"], None) for s in stops])
    gaps = [b[0] - a[0] for a, b in zip(feats, feats[1:], strict=False) if a[1] is None or a[1] != b[1]]
    if not gaps or min(gaps) >= MIN_SPACING_M:
        return MIN_SPACING_M
    return max(1.0, math.floor(min(gaps) * 10) / 10)


def _q(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def net_file_entry(net_path: Path, out: Path) -> str:
    """``[network] net_file`` for ``net_path`` in a scenario written to ``out``: ``sumo:PATH`` for
    a network inside the installed SUMO (its example networks: the scenario then works on any
    machine with the package installed), else the path relative to ``out``'s folder."""
    net = net_path.resolve()
    for home in sumo_homes():
        try:
            rel = net.relative_to(home.resolve())
        except ValueError:
            continue
        return SUMO_PREFIX + rel.as_posix()
    return os.path.relpath(net, Path(out).resolve().parent)


def render(name: str, net_rel: str, net_path: Path, edges: list[str], w: L.PathWalk, segs, has_z, signals, stops,
           spacing: float) -> str:
    """The scenario TOML, a comment on every derived value."""
    lines = [
        f"# {name}: imported by `ecotai scenario import` from {net_path.name}.",
        "# Every value below is derived from the network (sumolib), measured on the route's driving",
        "# lanes (internal junction lanes included); re-run the import after editing the network.",
        f"name = {_q(name)}",
        f"description = {_q(f'{w.length_m / 1000:.2f} km imported from {net_path.name}: {len(signals)} signal stop lines, {len(stops)} stop signs')}",
        f"length_m = {w.length_m:.3f}  # route length on the driving lanes [m]",
        "# Lead departures [s] (not derived: edit them); the ego departs ego_depart_delay_s later.",
        "departures_s = [" + ", ".join(f"{d:.1f}" for d in DEFAULT_DEPARTURES_S) + "]",
    ]
    if spacing < MIN_SPACING_M:
        lines.append(f"min_spacing_m = {spacing:.1f}  # the closest distinct lights / stop signs on the route [m]")
    lines += [
        "",
        "[network]",
        f"net_file = {_q(net_rel)}  # " + ("inside the installed SUMO (SUMO_HOME)" if net_rel.startswith(SUMO_PREFIX)
                                           else "relative to this file"),
        "# The shortest car-permitted path through the --via edges; the ego drives lane "
        f"{w.depart_lane} of the first edge and the lane that continues to each next edge.",
        "edges = [" + ", ".join(_q(e) for e in edges) + "]",
        "",
        "# Speed limits from the driving lanes' speeds, merged where equal; grade "
        + ("from the lane shapes' z." if has_z else "0: the network has no elevation (no z in its lane shapes)."),
    ]
    for a, b, v, g in segs:
        lines += ["[[segments]]", f"start_m = {a:.3f}", f"end_m = {b:.3f}",
                  f"speed_limit_mps = {v:.2f}  # lane speed [m/s]", f"grade = {g:.3f}  # rise over run [-]"]
    for s in signals:
        lines += ["", f"# Light {s['tls_id']} at junction {s['junction']}: {s['type']} program {s['program_id']!r}, "
                  f"the route's link {s['link']}; phases = the route movement's states through one cycle",
                  "# from the program's start at offset_s (its state strings: G/g green, y yellow, others red).",
                  "[[signals]]", f"id = {_q(s['id'])}", f"tls_id = {_q(s['tls_id'])}",
                  f"program_id = {_q(s['program_id'])}",
                  f"position_m = {s['position_m']:.3f}  # stop line: end of the driving lane into the junction [m]",
                  f"offset_s = {s['offset_s']:.1f}  # the program's offset [s]",
                  "phases = [" + ", ".join(f'{{ duration_s = {d:.1f}, state = "{c}" }}' for d, c in s["phases"]) + "]"]
    for s in stops:
        lines += ["", f"# {s['type']} junction {s['id']}: the route's link must stop (state s/w).", "[[stop_signs]]",
                  f"id = {_q(s['id'])}", f"position_m = {s['position_m']:.3f}  # stop line [m]"]
    return "\n".join(lines) + "\n"


def import_network(net_path: Path, start: str, end: str, *, via: tuple[str, ...] = (), program: str | None = None,
                   out: Path, progress=None) -> Imported:
    """Derive a scenario from ``net_path`` for the route ``start`` -> ``end`` and write it to ``out``."""
    from ecotai.scenario import load_scenario

    say = progress or (lambda _msg: None)
    src = str(net_path)
    size = net_path.stat().st_size / 1e6 if net_path.is_file() else 0.0
    say(f"reading {net_path.name} ({size:.1f} MB)")
    net = read_network(net_path)
    route_warnings: list[str] = []
    edges = route_edges(net, start, end, via, src, route_warnings)
    say(f"route: {len(edges)} edges; measuring the driving lanes and the lights")
    w, segs, has_z, signals, stops, warnings = derive(net, edges, program, src)
    warnings = route_warnings + warnings
    if w.length_m < 100.0:
        raise ConfigError(src, "--to", f"the route is {w.length_m:.1f} m long", ">= 100 m (a scenario's length_m)")
    out = Path(out)
    net_rel = net_file_entry(net_path, out)
    text = render(out.name.removesuffix(".toml"), net_rel, net_path, edges, w, segs, has_z, signals, stops,
                  _spacing(signals, stops))
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".import-", suffix=".toml", dir=out.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        load_scenario(tmp)  # the same checks `ecotai simulate` runs
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    say(f"wrote {out}: {w.length_m:.0f} m, {len(signals)} signal stop lines, {len(stops)} stop signs")
    return Imported(toml=text, out=out, route_edges=edges, length_m=w.length_m, signals=signals, stop_signs=stops,
                    warnings=warnings)
