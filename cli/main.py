"""Entry point of the ``ecotai`` console script.

Commands are registered lazily (module path strings) so that ``ecotai --help``
does not import torch, taichi or libsumo. Each command module imports heavy
packages inside its command function. ``EcotaiError`` (bad input) becomes one
line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import importlib
import sys

import click

from ecotai import __version__
from ecotai.errors import EcotaiError

#: command name -> "module:attribute" of a click command or group.
COMMANDS: dict[str, str] = {
    "cycle": "ecotai.cli.cycle:cycle",
    "validate": "ecotai.cli.validate:validate",
    "predictor": "ecotai.cli.predictor:predictor",
    "review": "ecotai.cli.review:review",
    "scenario": "ecotai.cli.scenario:scenario",
    "simulate": "ecotai.cli.simulate:simulate",
    "compare": "ecotai.cli.compare:compare",
    "scale": "ecotai.cli.scale:scale",
    "study": "ecotai.cli.study:study",
}


class UserError(click.ClickException):
    """An ``EcotaiError`` shown as one line ``Error: ...`` with exit code 2."""

    exit_code = 2


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on first use.

    It also turns ``EcotaiError`` raised anywhere below into ``UserError``, so
    click's ``CliRunner`` and the console script behave the same.
    """

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except EcotaiError as exc:
            raise UserError(str(exc)) from None

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(super().list_commands(ctx)) | set(COMMANDS))

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name in COMMANDS:
            module, attr = COMMANDS[cmd_name].split(":")
            return getattr(importlib.import_module(module), attr)
        return super().get_command(ctx, cmd_name)


@click.group(
    cls=LazyGroup,
    context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100},
)
@click.version_option(__version__, prog_name="ecotai")
def cli() -> None:
    """Eco-driving of an automated 48 V mild hybrid behind a human driver.

    \b
    Example:
      ecotai simulate                  # route19, eco MPC + GRU-ED, departure 0
      ecotai cycle udds --json         # forward plant over the EPA UDDS cycle
    """


def main(argv: list[str] | None = None) -> None:
    """Run the CLI (the console script's entry point)."""
    try:
        cli.main(args=argv, prog_name="ecotai")
    except EcotaiError as exc:  # raised outside a subcommand (defensive)
        click.echo(f"Error: {exc}", err=True)
        sys.exit(2)


if __name__ == "__main__":  # pragma: no cover
    main()
