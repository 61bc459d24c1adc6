"""Shared fixtures: the reference data folder, markers, GPU detection."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("ECOTAI_SHARED_DATA", ROOT.parent / "shared" / "data"))


def _has_gpu() -> bool:
    """Probe for a CUDA GPU in a subprocess (never risk a segfault here)."""
    if shutil.which("nvidia-smi") is None:
        return False
    try:
        out = subprocess.run(
            [sys.executable, "-c", "import taichi as ti; ti.init(arch=ti.cuda, offline_cache=False); print(ti.lang.impl.current_cfg().arch)"],
            capture_output=True, text=True, timeout=120,
        )
    except (subprocess.TimeoutExpired, OSError):
        return False
    return out.returncode == 0 and "cuda" in out.stdout


def _has_sumo() -> bool:
    try:
        import libsumo  # noqa: F401
        import sumo  # noqa: F401
    except Exception:
        return False
    return True


_GPU: bool | None = None


def pytest_collection_modifyitems(config, items):
    global _GPU
    if any("gpu" in item.keywords for item in items):
        if _GPU is None:
            _GPU = _has_gpu()
        if not _GPU:
            skip = pytest.mark.skip(reason="no GPU on this machine")
            for item in items:
                if "gpu" in item.keywords:
                    item.add_marker(skip)
    if any("sumo" in item.keywords for item in items) and not _has_sumo():
        skip = pytest.mark.skip(reason="SUMO (libsumo, eclipse-sumo) not installed")
        for item in items:
            if "sumo" in item.keywords:
                item.add_marker(skip)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The read-only reference data folder (../shared/data)."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"reference data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(scope="session")
def mpc():
    """The control tests' planner (``planner_setup.make_planner``), built once per session."""
    from planner_setup import make_planner

    return make_planner()
