"""Error types shared by every package.

``EcotaiError`` is what the CLI turns into one line on stderr and exit code 2;
anything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class EcotaiError(Exception):
    """A user-facing error: bad input, a missing file, an impossible setting."""


class ConfigError(EcotaiError):
    """A bad value in a configuration file or argument.

    The message names the file (or argument), the field and the allowed range,
    e.g. ``vehicle.toml: body.mass_kg = -5.0 is out of range (allowed: > 0)``.
    """

    def __init__(self, source: str, field: str, problem: str, allowed: str | None = None):
        self.source = source
        self.field = field
        self.problem = problem
        self.allowed = allowed
        msg = f"{source}: {field}: {problem}"
        if allowed:
            msg += f" (allowed: {allowed})"
        super().__init__(msg)
