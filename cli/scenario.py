"""``ecotai scenario show|build``: inspect a scenario and build its SUMO network."""

from __future__ import annotations

import click
from ecotai.cli.common import echo_json


@click.group("scenario")
def scenario() -> None:
    """Co-simulation scenarios (route, signals, stop signs, departures).

    \b
    Example:
      ecotai scenario show route19
      ecotai scenario show route19 --json
      ecotai scenario build route19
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
    report = check_network(s, rm)
    if as_json:
        echo_json(report)
        return
    click.echo(f"{s.name}: network {rm.net_file}")
    click.echo(f"  route {rm.route_length_m:.2f} m over {len(rm.route_edges)} edges; "
               f"{len(s.signals)} signals, {len(s.stop_signs)} stop signs")
    for f in report["stop_lines"]:
        click.echo(f"    {f['kind']:9s} {f['id']:10s} stop line {f['stop_line_m']:9.2f} m (scenario {f['position_m']:g} m)")
    click.echo(f"  signals follow SPaT for {report['signals_checked_s']:g} s: ok")
