"""Traffic-light programs of a user network: the route movement's SPaT, static copies, re-timing.

A user network's lights run the network's own programs unchanged: the
program SUMO would run (the last one the network defines for the light, or a
chosen ``programID``) is written back as a static copy with programID
``ecotai``. Actuated (and other non-static) programs are run at their nominal
phase durations, so that SUMO's lights, :mod:`ecotai.spat` and the build
check agree. :func:`route_phases` reads the route movement's green / yellow /
red sequence from the program's state strings.

Re-timing a light (a scenario signal without ``phases``) keeps the network's
phases for every other movement: the route's green and yellow are the
program's own phase with the longest green for the route (and the yellow
phase after it); the red time is filled by the program's phases in which the
route has red, in program order, non-yellow ones stretched or shrunk to fit.
Every state is one the network's own program uses, so no conflicting streams
are ever green together (never an all-green phase).
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

from ecotai.errors import ConfigError, EcotaiError

PROGRAM_ID = "ecotai"
"""programID of the programs ecotai writes (SUMO runs the program loaded last)."""


def state_class(c: str) -> str:
    """One SUMO link state character as the route sees it: ``G`` (g, G), ``Y`` (y, Y) or ``R``."""
    return "G" if c in "Gg" else "Y" if c in "yY" else "R"


def select_program(tl, program_id: str | None, source: str):
    """The program SUMO runs for traffic light ``tl`` (the last defined), or ``program_id``."""
    progs = tl.getPrograms()
    if not progs:
        raise EcotaiError(f"{source}: traffic light {tl.getID()!r} has no program")
    if program_id is None:
        return list(progs.values())[-1]
    if program_id not in progs:
        raise ConfigError(source, "program", f"{program_id!r} is not a program of traffic light {tl.getID()!r}",
                          "one of " + ", ".join(repr(p) for p in progs))
    return progs[program_id]


def _phases(program) -> list[tuple[float, str]]:
    return [(float(p.duration), p.state) for p in program.getPhases()]


def route_phases(program, link_index: int) -> list[tuple[float, str]]:
    """The route movement's (duration_s, "G"|"Y"|"R") through one cycle, equal neighbours merged."""
    out: list[tuple[float, str]] = []
    for dur, state in _phases(program):
        c = state_class(state[link_index])
        if out and out[-1][1] == c:
            out[-1] = (out[-1][0] + dur, c)
        else:
            out.append((dur, c))
    return [(round(d, 1), c) for d, c in out]


def is_static(program) -> bool:
    """Whether SUMO would run the program as written (fixed durations)."""
    return program.getType() == "static"


def static_copy(tls_id: str, program) -> str:
    """The program as a static tlLogic with programID ``ecotai``, at its nominal durations."""
    body = "\n".join(f'    <phase duration="{d:.1f}" state="{s}"/>' for d, s in _phases(program))
    return (f'  <tlLogic id={quoteattr(tls_id)} type="static" programID="{PROGRAM_ID}" '
            f'offset="{float(program.getOffset()):.1f}">\n{body}\n  </tlLogic>')


def retimed(sig, tls_id: str, program, link_index: int, source: str) -> str:
    """A static program giving the route ``sig``'s green / yellow / red split (see the module docstring)."""
    phases = _phases(program)
    n = len(phases)
    greens = [k for k, (_d, s) in enumerate(phases) if state_class(s[link_index]) == "G"]
    if not greens:
        raise ConfigError(source, f"signal {sig.id}", f"the route's link {link_index} of {tls_id!r} is never green "
                          "in the network's program", "a light whose program has a green for the route")
    g = max(greens, key=lambda k: phases[k][0])
    nxt = phases[(g + 1) % n][1]
    yellow_state = nxt if state_class(nxt[link_index]) == "Y" else \
        "".join("y" if c in "Gg" and state_class(nxt[i]) != "G" else c for i, c in enumerate(phases[g][1]))
    red = [phases[(g + j) % n] for j in range(1, n) if state_class(phases[(g + j) % n][1][link_index]) == "R"]
    if not red:
        raise ConfigError(source, f"signal {sig.id}", f"the network's program of {tls_id!r} never gives the route red",
                          "a light with other movements")
    # clearance phases (yellow, nothing green) keep their durations; the others share the rest
    clear = ["y" in s.lower() and not any(c in "Gg" for c in s) for _d, s in red]
    fixed = sum(d for (d, _s), c in zip(red, clear, strict=True) if c)
    n_flex = clear.count(False)
    room = sig.red_s - fixed
    if not n_flex or room < 1.0 * n_flex:
        raise ConfigError(source, f"signal {sig.id}.red_s", f"{sig.red_s:g} s cannot hold the other movements' "
                          "phases of the network's program", f">= {fixed + n_flex:g} s")
    scale = room / sum(d for (d, _s), c in zip(red, clear, strict=True) if not c)
    out = [(sig.green_s, phases[g][1]), (sig.yellow_s, yellow_state)]
    left = room
    seen = 0
    for (d, s), c in zip(red, clear, strict=True):
        if not c:
            seen += 1
            d = round(left, 1) if seen == n_flex else round(d * scale, 1)
            left -= d
        out.append((d, s))
    body = "\n".join(f'    <phase duration="{d:.1f}" state="{s}"/>' for d, s in out if d > 0)
    return (f'  <tlLogic id={quoteattr(tls_id)} type="static" programID="{PROGRAM_ID}" '
            f'offset="{sig.offset_s % sig.cycle_s:.1f}">\n{body}\n  </tlLogic>')
