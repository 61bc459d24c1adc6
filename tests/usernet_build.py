"""A multi-lane test network built with netconvert (not used by the package).

An east-west arterial A - J1 - C1 - C2 - S - E, two car lanes per direction
plus a sidewalk (lane 0) and a bike lane (lane 1) on every edge, so a car's
driving lane is lane 2 or 3, never lane 0. J1 is an actuated light; C1 and C2
are two junctions 20 m apart joined into one traffic light "C" (the route
crosses it twice); S is an all-way stop. ``--tls.layout incoming`` gives every
light a multi-phase program (one green phase per approach).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

MAIN = [("A", 0, "priority", None), ("J1", 300, "traffic_light", "J1"), ("C1", 560, "traffic_light", "C"),
        ("C2", 580, "traffic_light", "C"), ("S", 850, "allway_stop", None), ("E", 1150, "priority", None)]
ROUTE = ["AJ1", "J1C1", "C1C2", "C2S", "SE"]
WALK = 'sidewalkWidth="2.0" bikeLaneWidth="1.5"'


def build(folder: Path, binary: str = "netconvert") -> Path:
    """Write the node / edge files and run netconvert; returns the .net.xml."""
    nod, edg = ["<nodes>"], ["<edges>"]
    for nid, x, typ, tl in MAIN:
        extra = f' tl="{tl}"' if tl else ""
        if nid == "J1":
            extra += ' tlType="actuated"'
        nod.append(f'  <node id="{nid}" x="{x}" y="0" type="{typ}"{extra}/>')
    for (a, xa, *_), (b, _xb, *_) in zip(MAIN, MAIN[1:], strict=False):
        v = 13.89 if xa < 560 else 16.67
        for f, t in ((a, b), (b, a)):
            edg.append(f'  <edge id="{f}{t}" from="{f}" to="{t}" numLanes="2" speed="{v}" priority="3" {WALK}/>')
    for nid, x, _typ, _tl in MAIN[1:-1]:
        for arm, y in (("n", 200), ("s", -200)):
            if nid == "C1" and arm == "s" or nid == "C2" and arm == "n":
                continue
            nod.append(f'  <node id="{nid}{arm}" x="{x}" y="{y}" type="priority"/>')
            edg.append(f'  <edge id="{nid}{arm}_in" from="{nid}{arm}" to="{nid}" numLanes="1" speed="11.0" '
                       f'priority="1" {WALK}/>')
            edg.append(f'  <edge id="{nid}{arm}_out" from="{nid}" to="{nid}{arm}" numLanes="1" speed="11.0" '
                       f'priority="1" {WALK}/>')
    nod.append('  <node id="Pw" x="0" y="-100" type="priority"/>')
    edg.append('  <edge id="path" from="Pw" to="A" numLanes="1" speed="5.0" allow="pedestrian bicycle"/>')
    nod.append("</nodes>")
    edg.append("</edges>")
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "t.nod.xml").write_text("\n".join(nod) + "\n")
    (folder / "t.edg.xml").write_text("\n".join(edg) + "\n")
    out = folder / "t.net.xml"
    subprocess.run([binary, "-n", "t.nod.xml", "-e", "t.edg.xml", "-o", out.name, "--tls.layout", "incoming",
                    "--no-turnarounds", "true"], cwd=folder, check=True, capture_output=True, timeout=120)
    return out
