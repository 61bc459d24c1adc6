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
