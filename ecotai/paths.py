"""Where things live: the shared reference data, the recordings folder, caches."""

from __future__ import annotations

import os
from pathlib import Path

from ecotai.errors import EcotaiError

REPO_ROOT = Path(__file__).resolve().parents[1]


def shared_data_dir(must_exist: bool = True) -> Path:
    """The read-only reference data folder: ``$ECOTAI_SHARED_DATA`` or ``../shared/data``.

    The default is resolved from the repository root and, failing that, from the
    current directory, so an editable install and a checkout both find it.
    """
    env = os.environ.get("ECOTAI_SHARED_DATA")
    candidates = [Path(env)] if env else [
        REPO_ROOT.parent / "shared" / "data",
        Path.cwd().parent / "shared" / "data",
    ]
    for c in candidates:
        if c.is_dir():
            return c
    if must_exist:
        raise EcotaiError(
            f"reference data folder not found (tried {', '.join(str(c) for c in candidates)}); "
            "set ECOTAI_SHARED_DATA"
        )
    return candidates[0]


def recordings_dir() -> Path:
    """Default folder for .rrd recordings: ``./recordings`` (created on demand)."""
    p = Path(os.environ.get("ECOTAI_RECORDINGS", "recordings"))
    p.mkdir(parents=True, exist_ok=True)
    return p


def cache_dir() -> Path:
    """Cache folder for built SUMO networks and compiled kernels (``$ECOTAI_CACHE`` or ~/.cache/ecotai)."""
    p = Path(os.environ.get("ECOTAI_CACHE", Path.home() / ".cache" / "ecotai"))
    p.mkdir(parents=True, exist_ok=True)
    return p


#: ``[network] net_file`` prefix of a file inside the installed SUMO (``sumo_file``).
SUMO_PREFIX = "sumo:"


def sumo_homes() -> list[Path]:
    """The SUMO installations to look in, in order: eclipse-sumo's ``sumo.SUMO_HOME`` (a
    dependency, so always there after an install), then ``$SUMO_HOME``."""
    homes = []
    try:
        import sumo  # eclipse-sumo's Python package

        homes.append(Path(sumo.SUMO_HOME))
    except ImportError:
        pass
    if os.environ.get("SUMO_HOME"):
        homes.append(Path(os.environ["SUMO_HOME"]))
    return homes


def sumo_file(rel: str) -> Path | None:
    """``rel`` (a path relative to SUMO_HOME, e.g. ``tools/game/DRT/osm.net.xml``) inside the
    first SUMO installation that has it, None if none does. Why: a shipped scenario can drive
    one of SUMO's own example networks without a copy of the file in this repository."""
    for home in sumo_homes():
        f = home / rel
        if f.is_file():
            return f
    return None
