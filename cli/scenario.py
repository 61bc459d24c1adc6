"""``ecotai scenario show|build|import``: inspect a scenario, build its SUMO network, import your own."""

from __future__ import annotations

from pathlib import Path

import click
from ecotai.cli.common import echo_json


@click.group("scenario")
def scenario() -> None:
    """Co-simulation scenarios (route, signals, stop signs, departures).

    A scenario on your own SUMO network names it in its [network] table:
    net_file (relative to the TOML), edges (the route), and per signal the
    tls_id and phases of the network's program; `ecotai scenario import`
    derives all of it from a .net.xml or an OSM file.

    \b
    Example:
      ecotai scenario show route19
      ecotai scenario show route19 --json
      ecotai scenario build route19
      ecotai scenario import city.net.xml --from 1234#0 --to 5678#2 --out city.toml
    """


def _show_dict(s) -> dict:
    d = s.to_dict()
    d["n_signals"] = len(s.signals)
    d["n_stop_signs"] = len(s.stop_signs)
    return d


@scenario.command("show")
@click.argument("name", default="route19")
@click.option("--json", "as_json", is_flag=True, help="Print the scenario as JSON.")
def show(name: str, as_json: bool) -> None:
    """Show a scenario: NAME is a shipped scenario (route19) or a TOML file.

    \b
    Example:
      ecotai scenario show route19
      ecotai scenario show my_route.toml --json
    """
    from ecotai.scenario import MPH, load_scenario

    s = load_scenario(name)
    if as_json:
        echo_json(_show_dict(s))
        return
    click.echo(f"{s.name}: {s.description}")
    click.echo(f"  length {s.length_m:.0f} m, seed {s.seed}, V2I {s.v2i_range_m:.0f} m, radar {s.radar_range_m:.0f} m, "
               f"control period {s.control_period_s:g} s")
    click.echo("  segments:")
    for g in s.segments:
        click.echo(f"    {g.start_m:7.0f} - {g.end_m:7.0f} m  {g.speed_limit_mps / MPH:4.1f} mph "
                   f"({g.speed_limit_mps:5.2f} m/s)  grade {100 * g.grade:+.1f} %")
    click.echo("  stop signs: " + ", ".join(f"{t.id} at {t.position_m:.0f} m" for t in s.stop_signs))
    click.echo("  signals:")
    for g in s.signals:
        click.echo(f"    {g.id:6s} at {g.position_m:6.0f} m  cycle {g.cycle_s:4.0f} s  green {g.green_s:3.0f} s  "
                   f"yellow {g.yellow_s:2.0f} s  red {g.red_s:3.0f} s  offset {g.offset_s:3.0f} s  "
                   f"cross {g.cross_flow_vph:.0f} veh/h")
    click.echo("  departures: " + ", ".join(f"{i}: {t:g} s" for i, t in enumerate(s.departures_s)))


@scenario.command("build")
@click.argument("name", default="route19")
@click.option("--no-cache", is_flag=True, help="Rebuild even when the network is cached.")
@click.option("--json", "as_json", is_flag=True, help="Print the build report as JSON.")
def build(name: str, no_cache: bool, as_json: bool) -> None:
    """Build NAME's SUMO network (netconvert) and check it against the scenario.

    Checks that every stop line sits where the scenario puts it and that SUMO's
    signals follow the SPaT program for 300 s.

    \b
    Example:
      ecotai scenario build route19
      ecotai scenario build my_route.toml --no-cache --json
    """
    from ecotai.scenario import load_scenario
    from ecotai.sim import build_network
    from ecotai.sim.check import check_network

    s = load_scenario(name)
    rm = build_network(s, use_cache=not no_cache)
    for w in rm.net_warnings:
        click.echo(f"Warning: SUMO: {w}", err=True)
    report = check_network(s, rm)
    report["sumo_warnings"] = rm.net_warnings
    if as_json:
        echo_json(report)
        return
    click.echo(f"{s.name}: network {rm.net_file}")
    click.echo(f"  route {rm.route_length_m:.2f} m over {len(rm.route_edges)} edges; "
               f"{len(s.signals)} signals, {len(s.stop_signs)} stop signs")
    for f in report["stop_lines"]:
        click.echo(f"    {f['kind']:9s} {f['id']:10s} stop line {f['stop_line_m']:9.2f} m (scenario {f['position_m']:g} m)")
    click.echo(f"  signals follow SPaT for {report['signals_checked_s']:g} s: ok")


@scenario.command("import")
@click.argument("net", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--osm", "osm", type=click.Path(dir_okay=False, path_type=Path),
              help="Build the network from this OSM file (.osm or .osm.gz) first, with netconvert.")
@click.option("--from", "start", required=True, help="First route edge (an edge id of the network).")
@click.option("--to", "end", required=True, help="Last route edge.")
@click.option("--via", multiple=True, help="An edge the route must pass (repeatable, in order).")
@click.option("--program", default=None, help="programID the route's lights run (default: the one SUMO runs).")
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Scenario TOML to write (default: NET's name with .toml).")
@click.option("--json", "as_json", is_flag=True, help="Print what was imported as JSON.")
def import_(net: Path | None, osm: Path | None, start: str, end: str, via: tuple[str, ...], program: str | None,
            out: Path | None, as_json: bool) -> None:
    """Write a scenario TOML for a route through NET (a SUMO .net.xml[.gz]).

    Derived from the network on the route's driving lanes: the route (the
    shortest car-permitted path through the --via edges), length_m, stop
    lines, speed-limit segments, grade, every traffic light with the program
    SUMO runs and the route movement's phases, and stop signs
    (allway_stop / priority_stop junctions). What had to be approximated is
    printed as one warning line each on stderr. With --osm, netconvert first
    builds a car network NAME.net.xml.gz next to --out (the options SUMO's
    osmWebWizard uses; see docs/simulation.md).

    \b
    Example:
      ecotai scenario import city.net.xml --from 1234#0 --to 5678#2 --out city.toml
      ecotai scenario import --osm map.osm --from 25#1 --to -80#0 --out map.toml --json
      ecotai simulate --scenario city.toml --controller eco --predictor gru
    """
    import time

    from ecotai.errors import EcotaiError
    from ecotai.sim.netimport import build_osm, import_network
    from ecotai.sim.network import find_binary

    t0 = time.monotonic()

    def say(msg: str) -> None:
        click.echo(f"import: {msg} [{time.monotonic() - t0:.1f} s]", err=True)

    if (net is None) == (osm is None):
        raise EcotaiError("give either NET (a .net.xml) or --osm FILE, not both or neither")
    if osm is not None:
        out = out or osm.with_name(osm.name.split(".")[0] + ".toml")
        net = out.with_name(out.name.removesuffix(".toml") + ".net.xml.gz")
        say(f"netconvert {osm.name} -> {net.name}")
        for line in build_osm(osm, net, find_binary("netconvert"))[:20]:
            click.echo(f"netconvert: {line}", err=True)
    out = out or net.with_name(net.name.split(".")[0] + ".toml")
    res = import_network(net, start, end, via=via, program=program, out=out, progress=say)
    for w in res.warnings:
        click.echo(f"Warning: {w}", err=True)
    if as_json:
        echo_json({"out": str(res.out), "net_file": str(net), "route_edges": res.route_edges,
                   "length_m": res.length_m, "signals": res.signals, "stop_signs": res.stop_signs,
                   "warnings": res.warnings})
        return
    click.echo(f"{res.out}: {res.length_m:.0f} m over {len(res.route_edges)} edges, "
               f"{len(res.signals)} signal stop lines, {len(res.stop_signs)} stop signs")
