"""The SUMO network of a scenario: built with netconvert (cached) or taken from a .net.xml.

A built network is a straight one-lane arterial along x with elevation from
the scenario's grade, one two-way cross street at every signal and stop sign,
signals as ``traffic_light`` junctions and stop signs as ``allway_stop``
junctions, plus an exit road beyond the route's end for the lead car.
netconvert shortens the lanes at every junction, so the network is built twice:
the first pass measures where each stop line lands and the second moves the
junctions so that every stop line sits exactly at the scenario's position.

The result, :class:`RouteMap`, maps SUMO lanes to route positions and holds the
measured stop lines and the fixed-time programs (an additional file) that make
SUMO's signals follow :mod:`ecotai.spat`. Networks are cached under
``ecotai.paths.cache_dir()/networks`` keyed by the hash of the generated
netconvert input and the netconvert version.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ecotai.errors import ConfigError, EcotaiError
from ecotai.paths import cache_dir
from ecotai.scenario import Scenario, Signal

CROSS_LANE_WIDTH_M = 3.2
"""Lane width used for every edge of a built network [m]."""
STOP_LINE_TOLERANCE_M = 0.02
"""Largest allowed difference between a built stop line and the scenario's [m]."""
USER_NET_TOLERANCE_M = 1.0
"""Largest allowed difference for a user-supplied network's stop lines [m]."""
CROSS_APPROACH_M = 200.0
"""A cross flow of an imported network enters at least this far before its light: its route
starts on upstream edges where the approach edge is shorter [m]. Why: on Braunschweig's
``fokr_bs`` an approach edge is 17.6 m long, and its cross cars appeared 1.3 s before the line
at full speed. One hit the eco car turning left on a permissive green, which had judged the
approach clear a moment before. The permissive rule watches 150 m of approach."""


@dataclass
class RouteMap:
    """A network ready for SUMO, seen from the route (route positions in metres)."""

    net_file: str
    """Path of the .net.xml."""
    tls_file: str
    """Additional file with the fixed-time programs (programID ``ecotai``)."""
    route_edges: list[str]
    """The ego's route (edge ids)."""
    lead_edges: list[str]
    """The lead's route: the ego's plus the exit road (built networks)."""
    lane_offsets: dict[str, float]
    """Route position of the start of every lane on the lead's route, internal lanes included [m]."""
    route_length_m: float
    """Length of the ego's route in the network [m]."""
    stop_lines: dict[str, float]
    """Signal / stop-sign id -> measured route position of its stop line [m]."""
    tls_ids: dict[str, str]
    """Signal id -> SUMO traffic-light id."""
    tls_link_index: dict[str, int]
    """Signal id -> link index of the route's connection in its traffic light's state string."""
    cross_routes: list[tuple[str, list[str], float]] = field(default_factory=list)
    """Cross-street demand: (route id, edges, vehicles per hour)."""
    cache_key: str = ""
    """Hash the network is cached under."""
    driving_lanes: list[str] = field(default_factory=list)
    """The driving path's lanes (internal ones included): the ego's lane; the radar sees vehicles on them."""
    depart_lane: int | None = None
    """Lane index the ego and the lead depart on (user networks: the driving lane of the first edge)."""
    net_warnings: list[str] = field(default_factory=list)
    """SUMO's warnings on loading a user network with its programs (shown by ``ecotai scenario build``)."""

    def route_position(self, lane_id: str, lane_pos_m: float) -> float | None:
        """Route position of a point on a lane; None when the lane is not on the route."""
        off = self.lane_offsets.get(lane_id)
        return None if off is None else off + lane_pos_m


def find_binary(name: str) -> str:
    """Path of a SUMO binary (eclipse-sumo's SUMO_HOME/bin first, then PATH)."""
    from ecotai.paths import sumo_homes

    for c in (home / "bin" / name for home in sumo_homes()):
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
    found = shutil.which(name)
    if found:
        return found
    raise EcotaiError(f"SUMO binary {name!r} not found (install it with `pip install eclipse-sumo` or set SUMO_HOME)")


def _netconvert_version(binary: str) -> str:
    try:
        out = subprocess.run([binary, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise EcotaiError(f"cannot run {binary}: {exc}") from None
    return out.stdout.splitlines()[0] if out.stdout else "unknown"


# -- built networks --------------------------------------------------------------


def _features(scen: Scenario) -> list[tuple[str, float, str, float]]:
    """(id, stop-line position, node type, cross flow) of every signal and stop sign."""
    out = [(s.id, s.position_m, "traffic_light", s.cross_flow_vph) for s in scen.signals]
    out += [(s.id, s.position_m, "allway_stop", s.cross_flow_vph) for s in scen.stop_signs]
    return sorted(out, key=lambda f: f[1])


def _main_nodes(scen: Scenario, shifts: dict[str, float]) -> list[tuple[str, float, float, str]]:
    """Main-road nodes (id, x, route position, type) along the route, sorted by x."""
    nodes = [("start", 0.0, 0.0, "priority")]
    feats = _features(scen)
    for fid, pos, typ, _ in feats:
        nodes.append((fid, pos + shifts.get(fid, 0.0), pos, typ))
    for i, seg in enumerate(scen.segments[:-1]):
        b = seg.end_m
        if all(abs(b - n[1]) > 1.0 for n in nodes):
            nodes.append((f"b{i + 1}", b, b, "priority"))
    nodes.append(("end", scen.length_m + shifts.get("end", 0.0), scen.length_m, "priority"))
    if scen.network.exit_length_m > 0:
        x = scen.length_m + scen.network.exit_length_m
        nodes.append(("exit", x, x, "priority"))
    return sorted(nodes, key=lambda n: n[1])


def _net_inputs(scen: Scenario, shifts: dict[str, float]) -> tuple[str, str, list[str], list[str], list]:
    """nodes XML, edges XML, route edges, lead edges, cross routes."""
    L = scen.network.cross_street_length_m
    main = _main_nodes(scen, shifts)
    feats = {f[0]: f for f in _features(scen)}
    nod = ["<nodes>"]
    edg = ["<edges>"]
    for nid, x, pos, typ in main:
        z = scen.elevation_at(min(pos, scen.length_m))
        nod.append(f'  <node id="{nid}" x="{x:.3f}" y="0" z="{z:.4f}" type="{typ}"/>')
    route, cross = [], []
    for (a, _xa, pa, _), (b, _xb, pb, _) in zip(main, main[1:], strict=False):
        eid = f"{a}__{b}"
        mid = min(0.5 * (pa + pb), scen.length_m - 1e-6)
        speed = scen.speed_limit_at(mid) if pa < scen.length_m else scen.segments[-1].speed_limit_mps
        edg.append(f'  <edge id="{eid}" from="{a}" to="{b}" numLanes="1" speed="{speed:.4f}" priority="3" '
                   f'width="{CROSS_LANE_WIDTH_M}"/>')
        route.append(eid)
    for fid, (_, _, _, flow) in feats.items():
        x = next(n[1] for n in main if n[0] == fid)
        z = scen.elevation_at(feats[fid][1])
        nod.append(f'  <node id="{fid}_n" x="{x:.3f}" y="{L:.1f}" z="{z:.4f}" type="priority"/>')
        nod.append(f'  <node id="{fid}_s" x="{x:.3f}" y="{-L:.1f}" z="{z:.4f}" type="priority"/>')
        v = scen.network.cross_speed_limit_mps
        for a, b, name in ((f"{fid}_n", fid, "sb_in"), (fid, f"{fid}_s", "sb_out"),
                           (f"{fid}_s", fid, "nb_in"), (fid, f"{fid}_n", "nb_out")):
            edg.append(f'  <edge id="{fid}_{name}" from="{a}" to="{b}" numLanes="1" speed="{v:.4f}" priority="1" '
                       f'width="{CROSS_LANE_WIDTH_M}"/>')
        if flow > 0:
            cross.append((f"{fid}_sb", [f"{fid}_sb_in", f"{fid}_sb_out"], flow))
            cross.append((f"{fid}_nb", [f"{fid}_nb_in", f"{fid}_nb_out"], flow))
    nod.append("</nodes>")
    edg.append("</edges>")
    end_idx = next(i for i, e in enumerate(route) if e.endswith("__end")) + 1
    return "\n".join(nod) + "\n", "\n".join(edg) + "\n", route[:end_idx], route, cross


NETCONVERT_OPTIONS = (
    "--no-turnarounds", "true",
    "--offset.disable-normalization", "true",
    "--default.lanewidth", str(CROSS_LANE_WIDTH_M),
    "--tls.default-type", "static",
    "--no-warnings", "true",
)


def _run_netconvert(binary: str, workdir: Path, nod: str, edg: str, tag: str) -> Path:
    (workdir / f"{tag}.nod.xml").write_text(nod)
    (workdir / f"{tag}.edg.xml").write_text(edg)
    out = workdir / f"{tag}.net.xml"
    cmd = [binary, "-n", f"{tag}.nod.xml", "-e", f"{tag}.edg.xml", "-o", out.name, *NETCONVERT_OPTIONS]
    try:
        proc = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise EcotaiError(f"netconvert failed: {exc}") from None
    if proc.returncode != 0 or not out.is_file():
        msg = (proc.stderr or proc.stdout).strip().splitlines()
        raise EcotaiError(f"netconvert failed (exit {proc.returncode}): {msg[-1] if msg else 'no output'}")
    return out


def _read_net(net_file: Path):
    import sumolib

    return sumolib.net.readNet(str(net_file), withInternal=True, withPrograms=True)


def _measure(net_file: Path, edges: list[str], net=None):
    """Lane offsets along ``edges``' driving lanes, lane lengths, the route's TLS / stop junctions, the walk."""
    from ecotai.sim import lanes as L

    net = net or _read_net(net_file)
    for eid in edges:
        if not net.hasEdge(eid):
            raise EcotaiError(f"{net_file}: route edge {eid!r} is not in the network")
    for a, b in zip(edges, edges[1:], strict=False):
        if net.getEdge(b) not in net.getEdge(a).getOutgoing():
            raise EcotaiError(f"{net_file}: edge {a!r} does not connect to {b!r}")
    w = L.walk(net, edges, L.driving_path(net, edges, str(net_file)))
    ends = [(c.junction_id, c.junction_type, c.stop_line_m, c.tls_id, c.link_index) for c in w.crossings]
    tls: dict[str, list[tuple[int, str, str, str]]] = {}
    for tl in net.getTrafficLights():
        links = []
        for in_lane, out_lane, idx in tl.getConnections():
            d = "s"
            for c in in_lane.getEdge().getOutgoing().get(out_lane.getEdge(), []):
                d = c.getDirection()
            links.append((idx, in_lane.getEdge().getID(), out_lane.getEdge().getID(), d))
        tls[tl.getID()] = links
    return dict(w.offsets), w.lengths, ends, tls, w


def _tls_program(sig: Signal, tls_id: str, links, route_edges: set[str]) -> str:
    """A fixed-time tlLogic that reproduces ``ecotai.spat`` for the route's direction."""
    n = max(i for i, *_ in links) + 1
    main = [False] * n
    straight = [True] * n
    for idx, in_edge, _out, d in links:
        main[idx] = main[idx] or in_edge in route_edges
        straight[idx] = d == "s"

    def state(main_c: str, cross_c: str) -> str:
        out = []
        for i in range(n):
            c = main_c if main[i] else cross_c
            if c == "G" and not straight[i]:
                c = "g"
            out.append(c)
        return "".join(out)

    cross_green = sig.red_s - 2 * sig.all_red_s - sig.yellow_s
    phases = [(sig.green_s, state("G", "r")), (sig.yellow_s, state("y", "r")), (sig.all_red_s, state("r", "r")),
              (cross_green, state("r", "G")), (sig.yellow_s, state("r", "y")), (sig.all_red_s, state("r", "r"))]
    body = "\n".join(f'    <phase duration="{d:.1f}" state="{s}"/>' for d, s in phases if d > 0)
    return (f'  <tlLogic id={quoteattr(tls_id)} type="static" programID="ecotai" offset="{sig.offset_s % sig.cycle_s:.1f}">\n'
            f"{body}\n  </tlLogic>")


def _atomic_dir(final: Path, build) -> None:
    """Build into a temporary sibling folder and rename it into place (safe for parallel builds)."""
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=final.name + ".tmp", dir=final.parent))
    try:
        build(tmp)
        try:
            os.replace(tmp, final)
        except OSError:
            if not (final / "meta.json").is_file():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _load_meta(folder: Path) -> RouteMap:
    meta = json.loads((folder / "meta.json").read_text())
    meta["net_file"] = str(folder / meta["net_file"])
    meta["tls_file"] = str(folder / meta["tls_file"])
    meta["cross_routes"] = [tuple(r) for r in meta["cross_routes"]]
    return RouteMap(**meta)


def _write_meta(folder: Path, rm: RouteMap) -> None:
    d = asdict(rm)
    d["net_file"] = Path(rm.net_file).name
    d["tls_file"] = Path(rm.tls_file).name
    (folder / "meta.json").write_text(json.dumps(d, indent=1))


def _build_generated(scen: Scenario, binary: str, folder: Path, key: str) -> RouteMap:
    src = scen.source or scen.name
    shifts: dict[str, float] = {}
    feats = _features(scen)
    for it in range(4):
        nod, edg, route, lead, cross = _net_inputs(scen, shifts)
        net = _run_netconvert(binary, folder, nod, edg, f"pass{it + 1}")
        offsets, lengths, ends, tls, _w = _measure(net, lead)
        lines = {j: p for j, _t, p, _tl, _i in ends}
        targets = {f[0]: f[1] for f in feats}
        lines["end"] = offsets[f"{route[-1]}_0"] + lengths[f"{route[-1]}_0"]
        targets["end"] = scen.length_m
        err = {j: targets[j] - lines[j] for j in targets}
        if max(abs(e) for e in err.values()) <= STOP_LINE_TOLERANCE_M:
            break
        for j, e in err.items():
            shifts[j] = shifts.get(j, 0.0) + e
    else:
        worst = max(err, key=lambda j: abs(err[j]))
        raise EcotaiError(f"{src}: netconvert put stop line {worst!r} {err[worst]:+.3f} m off after 4 passes")
    final = folder / "net.net.xml"
    os.replace(net, final)
    route_set = set(route)
    progs = [_tls_program(s, s.id, tls[s.id], route_set) for s in scen.signals]
    tls_file = folder / "tls.add.xml"
    tls_file.write_text("<additional>\n" + "\n".join(progs) + "\n</additional>\n")
    for s in scen.signals:
        if not any(e == s.id for e, _t, _p, tl, _i in ends if tl):
            raise EcotaiError(f"{src}: signal {s.id!r} is not a traffic light on the route after netconvert")
    return RouteMap(net_file=str(final), tls_file=str(tls_file), route_edges=route, lead_edges=lead,
                    lane_offsets=offsets, route_length_m=lines["end"],
                    stop_lines={f[0]: lines[f[0]] for f in feats}, tls_ids={s.id: s.id for s in scen.signals},
                    tls_link_index={s.id: next(i for j, _t, _p, tl, i in ends if j == s.id) for s in scen.signals},
                    cross_routes=cross, cache_key=key)


def _build_user(scen: Scenario, folder: Path, key: str) -> RouteMap:
    """Map a user-supplied network onto the scenario; its own programs (or re-timed ones) and cross flows."""
    from ecotai.sim import programs as P

    src = scen.source or scen.name
    net_file = Path(scen.network.net_file)
    net = _read_net(net_file)
    edges = list(scen.network.edges)
    offsets, lengths, ends, _tls, w = _measure(net_file, edges, net)
    length = w.length_m
    if abs(length - scen.length_m) > max(USER_NET_TOLERANCE_M, 0.01 * scen.length_m):
        raise ConfigError(src, "length_m", f"{scen.length_m:g} differs from the route's length in the network",
                          f"about {length:.1f}")
    stop_lines: dict[str, float] = {}
    tls_ids: dict[str, str] = {}
    link_index: dict[str, int] = {}
    tl_ends = [c for c in w.crossings if c.tls_id]
    stop_ends = [c for c in w.crossings if not c.tls_id and c.link_state in "sw"
                 and c.junction_type in ("allway_stop", "priority_stop")]
    used: set[int] = set()
    for i, s in enumerate(scen.signals):
        want = s.tls_id or s.id
        match = [k for k, c in enumerate(tl_ends) if c.tls_id == want and k not in used]
        if not match:
            raise ConfigError(src, f"signals[{i}]", f"no traffic light {want!r} on the route (or not at another stop line)",
                              "route traffic lights at " + ", ".join(f"{c.stop_line_m:.1f} m ({c.tls_id})"
                                                                     for c in tl_ends))
        k = min(match, key=lambda k: abs(tl_ends[k].stop_line_m - s.position_m))
        c = tl_ends[k]
        if abs(c.stop_line_m - s.position_m) > USER_NET_TOLERANCE_M:
            raise ConfigError(src, f"signals[{i}].position_m", f"{s.position_m:g} is not the stop line",
                              f"{c.stop_line_m:.2f} (measured in the network)")
        used.add(k)
        stop_lines[s.id], tls_ids[s.id], link_index[s.id] = c.stop_line_m, c.tls_id, c.link_index
    for k, c in enumerate(tl_ends):
        if k not in used:
            raise ConfigError(src, "signals", f"the route crosses traffic light {c.tls_id!r} at {c.stop_line_m:.1f} m "
                              "but no signal declares it", f"a [[signals]] entry with tls_id = {c.tls_id!r}")
    for i, s in enumerate(scen.stop_signs):
        match = [c for c in stop_ends if abs(c.stop_line_m - s.position_m) <= USER_NET_TOLERANCE_M]
        if not match:
            raise ConfigError(src, f"stop_signs[{i}].position_m", f"no stop junction on the route at {s.position_m:g}",
                              "stop junctions at " + ", ".join(f"{c.stop_line_m:.1f} m" for c in stop_ends))
        stop_lines[s.id] = match[0].stop_line_m
    progs = []
    for tid in dict.fromkeys(tls_ids[s.id] for s in scen.signals):
        sigs = [s for s in scen.signals if tls_ids[s.id] == tid]
        wanted = {s.program_id for s in sigs}
        if len(wanted) > 1:
            raise ConfigError(src, f"signal {sigs[1].id}.program_id", "signals of one light run different programs",
                              f"one program_id for tls {tid!r}")
        prog = P.select_program(net.getTLS(tid), wanted.pop(), src)
        if all(s.phases for s in sigs):
            for s in sigs:
                got = P.route_phases(prog, link_index[s.id])
                want = [(round(p.duration_s, 1), p.state) for p in s.phases]
                if got != want or abs((s.offset_s - float(prog.getOffset())) % s.cycle_s) > 1e-6 and \
                        abs((s.offset_s - float(prog.getOffset())) % s.cycle_s - s.cycle_s) > 1e-6:
                    raise ConfigError(src, f"signal {s.id}.phases", "differ from the network's program "
                                      f"{prog._id!r} of {tid!r} (offset {float(prog.getOffset()):g} s)",
                                      "the phases `ecotai scenario import` derives: " +
                                      " ".join(f"{c}{d:g}" for d, c in got))
            progs.append(P.static_copy(tid, prog))
        elif len(sigs) == 1 and not sigs[0].phases:
            progs.append(P.retimed(sigs[0], tid, prog, link_index[sigs[0].id], src))
        else:
            raise ConfigError(src, f"signal {sigs[0].id}.phases", f"light {tid!r} has several stop lines: give every "
                              "one phases (its own program) or re-time it with one signal", "phases on every signal")
    tls_file = folder / "tls.add.xml"
    tls_file.write_text("<additional>\n" + "\n".join(progs) + "\n</additional>\n")
    local = folder / ("net.net.xml.gz" if net_file.name.endswith(".gz") else "net.net.xml")
    shutil.copy(net_file, local)
    cross = _user_cross_routes(scen, net, edges, tls_ids) if scen.traffic.cross_flows else []
    warn = _sumo_load_warnings(local, tls_file, scen)
    all_offsets = {**w.side_offsets, **offsets}
    return RouteMap(net_file=str(local), tls_file=str(tls_file),
                    route_edges=edges, lead_edges=edges,
                    lane_offsets=all_offsets, route_length_m=length, stop_lines=stop_lines, tls_ids=tls_ids,
                    tls_link_index=link_index, cross_routes=cross, cache_key=key,
                    driving_lanes=list(w.lanes), depart_lane=w.depart_lane, net_warnings=warn)


def _sumo_load_warnings(net_file: Path, tls_file: Path, scen: Scenario, limit: int = 20) -> list[str]:
    """SUMO's warnings on loading the network, its programs and the scenario's additional files."""
    cmd = [find_binary("sumo"), "-n", str(net_file), "-a", ",".join([*scen.traffic.additional_files, str(tls_file)]),
           "--begin", "0", "--end", "1", "--no-step-log", "true", "--duration-log.disable", "true"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise EcotaiError(f"sumo failed to load {net_file}: {exc}") from None
    lines = [x.strip() for x in (proc.stderr or "").splitlines() if x.strip()]
    if proc.returncode != 0:
        errs = [x for x in lines if x.startswith("Error")] or lines
        raise EcotaiError(f"SUMO cannot load {scen.network.net_file}: {errs[-1] if errs else 'no output'}")
    out = list(dict.fromkeys(x.removeprefix("Warning: ") for x in lines if x.startswith("Warning")))
    return out[:limit] + ([f"... and {len(out) - limit} more"] if len(out) > limit else [])


def _user_cross_routes(scen: Scenario, net, edges: list[str], tls_ids: dict[str, str]) -> list:
    """Flows on every other approach of each route light: in-edge -> its straight (else first) car exit."""
    from ecotai.sim.lanes import VCLASS

    route = set(edges)
    flow = {}
    for s in scen.signals:
        flow.setdefault(tls_ids[s.id], s.cross_flow_vph)
    out = []
    for tid, vph in flow.items():
        if vph <= 0:
            continue
        seen = set()
        for in_lane, _out_lane, _idx in net.getTLS(tid).getConnections():
            e = in_lane.getEdge()
            if e.getID() in route or e.getID() in seen or not e.allows(VCLASS):
                continue
            src_node = e.getFromNode()
            if any(c[0].getEdge().getToNode() == src_node for c in net.getTLS(tid).getConnections()):
                continue  # an edge inside the light's own cluster: its traffic comes from upstream
            seen.add(e.getID())
            conns = [c for lane in e.getLanes() if lane.allows(VCLASS) for c in lane.getOutgoing()
                     if c.getTo().allows(VCLASS) and c.getDirection() not in "tT"]
            if not conns:
                continue
            best = next((c for c in conns if c.getDirection() == "s"), conns[0])
            rid = f"{tid}_{e.getID()}".replace(" ", "_")
            out.append((rid, _upstream(e, route) + [e.getID(), best.getTo().getID()], vph))
    return out


def _upstream(edge, route: set[str]) -> list[str]:
    """Edges before ``edge`` (nearest last) until ``edge`` and they are ``CROSS_APPROACH_M``
    long: each the straight (else the first) car predecessor that is not internal, not on the
    ego's route, not a turnaround and not already taken; fewer where the network ends."""
    from ecotai.sim.lanes import VCLASS

    out: list[str] = []
    taken = {edge.getID()}
    total = edge.getLength()
    cur = edge
    while total < CROSS_APPROACH_M:
        cands = []
        for pred, conns in cur.getIncoming().items():
            if (pred.getID().startswith(":") or pred.getID() in route or pred.getID() in taken
                    or not pred.allows(VCLASS)):  # an internal edge: its normal predecessor is listed too
                continue
            dirs = [c.getDirection() for c in conns if c.getFromLane().allows(VCLASS) and c.getToLane().allows(VCLASS)]
            dirs = [d for d in dirs if d not in "tT"]
            if dirs:
                cands.append((0 if "s" in dirs else 1, pred.getID(), pred))
        if not cands:
            break
        cur = min(cands, key=lambda c: c[:2])[2]
        taken.add(cur.getID())
        out.insert(0, cur.getID())
        total += cur.getLength()
    return out


def build_network(scen: Scenario, *, use_cache: bool = True) -> RouteMap:
    """Build (or fetch from the cache) the network of ``scen`` and map it onto the route."""
    binary = find_binary("netconvert")
    h = hashlib.sha256()
    h.update(_netconvert_version(binary).encode())
    if scen.network.net_file is None:
        nod, edg, *_ = _net_inputs(scen, {})
        h.update(nod.encode() + edg.encode() + " ".join(NETCONVERT_OPTIONS).encode())
    else:
        h.update(Path(scen.network.net_file).read_bytes())
        h.update(json.dumps(list(scen.network.edges)).encode())
    h.update(json.dumps([asdict(s) for s in scen.signals], sort_keys=True).encode())
    h.update(json.dumps([asdict(s) for s in scen.stop_signs], sort_keys=True).encode())
    h.update(json.dumps(asdict(scen.traffic), sort_keys=True).encode())
    for f in scen.traffic.additional_files:  # their programs / warnings are part of the build
        h.update(Path(f).read_bytes())
    h.update(b"ecotai-network-v5")  # v5: cross flows enter CROSS_APPROACH_M before their light
    key = h.hexdigest()[:16]
    folder = cache_dir() / "networks" / f"{scen.name}-{key}"
    if use_cache and (folder / "meta.json").is_file():
        return _load_meta(folder)
    if folder.exists():
        shutil.rmtree(folder, ignore_errors=True)

    def build(tmp: Path) -> None:
        if scen.network.net_file is None:
            rm = _build_generated(scen, binary, tmp, key)
        else:
            rm = _build_user(scen, tmp, key)
        _write_meta(tmp, rm)

    _atomic_dir(folder, build)
    return _load_meta(folder)
