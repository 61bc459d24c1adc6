"""The route's driving lanes in a SUMO network: which lane a car drives on every route edge.

In a network imported from OpenStreetMap lane 0 of an edge is often the
sidewalk and lane 1 a bike lane; the car drives on another lane, and only some
of the car lanes continue to the next route edge (a right-turn pocket does
not). :func:`driving_path` picks, for every route edge, a car lane that
connects *directly* (without a lane change) to the chosen lane of the next
edge, and :func:`walk` measures route positions along those lanes, internal
junction lanes included. Route positions of the stop lines, the route's length
and its speed limits are all measured on this path.

sumolib objects in, plain data out (no libsumo here).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ecotai.errors import EcotaiError

VCLASS = "passenger"
"""SUMO vehicle class of the ego and the lead."""


@dataclass
class Crossing:
    """The route's passage through one junction (from the end of one route edge to the next)."""

    junction_id: str
    """SUMO junction id."""
    junction_type: str
    """SUMO junction type (``traffic_light``, ``allway_stop``, ``priority_stop``, ...)."""
    stop_line_m: float
    """Route position of the end of the incoming driving lane: the stop line [m]."""
    tls_id: str | None
    """Traffic light controlling the route's connection (None: not signalized)."""
    link_index: int
    """Index of the route's connection in that light's state strings (-1 without a light)."""
    link_state: str
    """The connection's right-of-way state in the network (``M`` major, ``m`` minor, ``s`` stop, ``w`` all-way)."""
    from_edge: str
    """Route edge entering the junction."""
    parallel_links: list[int] = field(default_factory=list)
    """Link indices of the other car lanes of ``from_edge`` that also go to the next route edge."""


@dataclass
class PathWalk:
    """Route positions along the driving path."""

    lanes: list[str]
    """Driving lanes in order, internal junction lanes included."""
    offsets: dict[str, float]
    """Lane id -> route position of its start [m] (the driving lanes)."""
    lengths: dict[str, float]
    """Lane id -> length [m]."""
    speeds: dict[str, float]
    """Lane id -> speed limit [m/s]."""
    side_offsets: dict[str, float]
    """Other car lanes of the route's edges and junctions -> the route position of their edge's
    start on the path [m] (approximate: parallel lanes have about the same length)."""
    crossings: list[Crossing]
    """Junctions along the route, in order."""
    length_m: float
    """Route length on the driving path [m]."""
    depart_lane: int
    """Index of the driving lane on the first edge."""


def _car_lanes(edge) -> list:
    return [lane for lane in edge.getLanes() if lane.allows(VCLASS)]


def driving_path(net, edges: list[str], source: str) -> list:
    """The driving lane (sumolib ``Lane``) of every route edge, each connecting to the next.

    Raises ``EcotaiError`` naming the edge where no car lane continues.
    """
    objs = [net.getEdge(e) for e in edges]
    feasible: list[set[str]] = [set() for _ in objs]
    feasible[-1] = {lane.getID() for lane in _car_lanes(objs[-1])}
    if not feasible[-1]:
        raise EcotaiError(f"{source}: edge {edges[-1]!r} has no lane that allows cars")
    for k in range(len(objs) - 2, -1, -1):
        for lane in _car_lanes(objs[k]):
            if any(c.getToLane().getID() in feasible[k + 1] for c in lane.getOutgoing()):
                feasible[k].add(lane.getID())
        if not feasible[k]:
            raise EcotaiError(f"{source}: no driving lane of edge {edges[k]!r} continues to {edges[k + 1]!r} "
                              f"(and on to the route's end) without a lane change")
    lanes = [min((net.getLane(x) for x in feasible[0]), key=lambda la: la.getIndex())]
    for k in range(1, len(objs)):
        nxt = [c.getToLane() for c in lanes[-1].getOutgoing() if c.getToLane().getID() in feasible[k]]
        lanes.append(min(nxt, key=lambda la: la.getIndex()))
    return lanes


def lane_route(net, stops: list) -> list[str] | None:
    """The shortest route through the edges ``stops`` (sumolib edges, in order) that a car drives
    without a lane change: from a car lane of the first, each lane connecting directly to the
    next, through every stop, to a car lane of the last. Edge ids; None when there is none.

    Why: the shortest path by edges may need a lane change (a through lane that ends in a
    turn pocket, a left turn only from the inner lane), which the ego of a scenario does not
    make; the shortest path on the lane connections is the route it can drive.
    """
    import heapq

    stops = [e for k, e in enumerate(stops) if k == 0 or e != stops[k - 1]]
    n = len(stops)
    if n == 1:
        return [stops[0].getID()]
    start = [(lane.getLength(), lane.getID(), 1) for lane in _car_lanes(stops[0])]
    best: dict[tuple[str, int], float] = {(lid, k): d for d, lid, k in start}
    parent: dict[tuple[str, int], tuple[str, int] | None] = {(lid, k): None for _d, lid, k in start}
    heap = list(start)
    heapq.heapify(heap)
    while heap:
        d, lid, k = heapq.heappop(heap)
        if d > best.get((lid, k), float("inf")):
            continue
        if k == n:
            path, state = [], (lid, k)
            while state is not None:
                path.append(net.getLane(state[0]).getEdge().getID())
                state = parent[state]
            return path[::-1]
        for c in net.getLane(lid).getOutgoing():
            to = c.getToLane()
            if not to.allows(VCLASS):
                continue
            k2 = k + 1 if to.getEdge() == stops[k] else k
            state, d2 = (to.getID(), k2), d + to.getLength()
            if d2 < best.get(state, float("inf")):
                best[state], parent[state] = d2, (lid, k)
                heapq.heappush(heap, (d2, to.getID(), k2))
    return None


def _connection(lane, to_lane):
    return next(c for c in lane.getOutgoing() if c.getToLane().getID() == to_lane.getID())


def _via_chain(net, conn) -> list:
    """Internal lanes of a connection, in driving order (a junction may split them)."""
    out = []
    via = conn.getViaLaneID()
    while via:
        vl = net.getLane(via)
        out.append(vl)
        outs = vl.getOutgoing()
        via = outs[0].getViaLaneID() if outs and outs[0].getViaLaneID() else ""
        if outs and not outs[0].getViaLaneID() and outs[0].getToLane().getEdge().getFunction() == "internal":
            via = outs[0].getToLane().getID()
    return out


def walk(net, edges: list[str], lanes: list) -> PathWalk:
    """Measure route positions, junction crossings and side lanes along a driving path."""
    offsets: dict[str, float] = {}
    lengths: dict[str, float] = {}
    speeds: dict[str, float] = {}
    side: dict[str, float] = {}
    order: list[str] = []
    crossings: list[Crossing] = []
    pos = 0.0

    def add(lane) -> None:
        nonlocal pos
        lid = lane.getID()
        offsets[lid], lengths[lid], speeds[lid] = pos, lane.getLength(), lane.getSpeed()
        order.append(lid)
        pos += lane.getLength()

    for k, lane in enumerate(lanes):
        edge = lane.getEdge()
        for other in _car_lanes(edge):
            if other.getID() != lane.getID():
                side[other.getID()] = pos
                lengths[other.getID()] = other.getLength()
        add(lane)
        if k + 1 == len(lanes):
            break
        conn = _connection(lane, lanes[k + 1])
        node = edge.getToNode()
        parallel = []
        nxt_edge = lanes[k + 1].getEdge()
        for other in _car_lanes(edge):
            for c in other.getOutgoing():
                if c.getTo() == nxt_edge and other.getID() != lane.getID():
                    if c.getTLSID():
                        parallel.append(c.getTLLinkIndex())
                    for vl in _via_chain(net, c):
                        side.setdefault(vl.getID(), pos)
                        lengths.setdefault(vl.getID(), vl.getLength())
        crossings.append(Crossing(node.getID(), node.getType(), pos, conn.getTLSID() or None,
                                  conn.getTLLinkIndex() if conn.getTLSID() else -1, conn.getState() or "",
                                  edge.getID(), parallel))
        for vl in _via_chain(net, conn):
            add(vl)
    return PathWalk(lanes=order, offsets=offsets, lengths=lengths, speeds=speeds, side_offsets=side,
                    crossings=crossings, length_m=pos, depart_lane=lanes[0].getIndex())
