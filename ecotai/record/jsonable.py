"""Plain JSON values from NumPy scalars/arrays, tuples, mappings and paths (no rerun import).

One conversion for what ``ecotai ... --json`` prints (:func:`ecotai.cli.common.echo_json`)
and what :meth:`ecotai.record.recorder.Recorder.static_json` stores, so a summary read back
from a recording equals the printed one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def to_jsonable(obj: Any) -> Any:
    """Plain JSON types from NumPy values, tuples and dataclass-like dicts; NaN/inf -> None."""
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj
