"""A study's results folder: ``study.json``, ``trips.parquet`` and ``trips.csv``.

``study.json`` names the study and its settings hash. Every finished trip is
added to the table and both files are rewritten atomically (a temporary file
renamed over the old one), so a killed study leaves complete files holding
every trip that ended. ``--resume`` keeps the trips whose ``status`` is
``ok`` and runs the others again (their new row replaces the old one: every
trip appears exactly once); a folder from another study (settings hash
differs) is refused, and without ``--resume`` a folder that already holds
results is refused: nothing is overwritten.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

from ecotai.errors import EcotaiError

META = "study.json"
PARQUET = "trips.parquet"
CSV = "trips.csv"
#: columns first in the table (the rest follow in first-seen order)
FIRST = ("key", "scenario", "departure", "seed", "driver", "controller", "predictor", "status")


def table_value(v: Any) -> Any:
    """A summary value as the results table holds it: dicts and lists as sorted JSON text (the
    ``overrides`` counts), NumPy scalars as Python ones, non-finite floats as None."""
    if isinstance(v, (dict, list, tuple)):
        return json.dumps(v, sort_keys=True)
    if hasattr(v, "item"):  # NumPy scalar
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


class ResultsStore:
    """The rows of one study in ``folder`` (see the module docstring)."""

    def __init__(self, folder: Path, name: str, settings_hash: str, settings: dict[str, Any], resume: bool):
        self.folder = Path(folder)
        self.rows: dict[str, dict[str, Any]] = {}
        meta_path = self.folder / META
        has_rows = (self.folder / PARQUET).exists() or (self.folder / CSV).exists()
        if meta_path.exists():
            try:
                meta = json.loads(meta_path.read_text())
            except (OSError, ValueError) as exc:
                raise EcotaiError(f"{meta_path}: not a study's settings file ({exc})") from None
            if meta.get("settings_hash") != settings_hash:
                raise EcotaiError(f"{self.folder}: holds study {meta.get('name')!r} with settings hash "
                                  f"{meta.get('settings_hash')}, not {settings_hash} of {name!r}: use the same "
                                  "study file or another --out (nothing was overwritten)")
            if has_rows and not resume:
                raise EcotaiError(f"{self.folder}: already holds results of this study; use --resume to continue "
                                  "it or another --out (nothing was overwritten)")
            if (self.folder / PARQUET).exists():
                for r in read_rows(self.folder / PARQUET):
                    self.rows[r["key"]] = r
        elif has_rows:
            raise EcotaiError(f"{self.folder}: holds trips.parquet/trips.csv but no {META}: not a study folder "
                              "(nothing was overwritten)")
        else:
            self.folder.mkdir(parents=True, exist_ok=True)
            _atomic_write_text(meta_path, json.dumps({"name": name, "settings_hash": settings_hash,
                                                      "settings": settings}, indent=2, sort_keys=True))

    def done_keys(self) -> set[str]:
        """Keys of the trips already finished with status ``ok``."""
        return {k for k, r in self.rows.items() if r.get("status") == "ok"}

    def add(self, row: dict[str, Any]) -> None:
        """Add (or replace) one trip's row and rewrite both files."""
        self.rows[row["key"]] = {k: table_value(v) for k, v in row.items()}
        self.write()

    def columns(self) -> list[str]:
        cols = list(FIRST)
        for r in self.rows.values():
            for k in r:
                if k not in cols:
                    cols.append(k)
        return cols

    def write(self) -> None:
        """Rewrite ``trips.parquet`` and ``trips.csv`` atomically."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        cols = self.columns()
        rows = [self.rows[k] for k in sorted(self.rows)]
        data = {c: [r.get(c) for r in rows] for c in cols}
        arrays = {}
        for c, vals in data.items():
            if any(isinstance(v, float) for v in vals) and all(v is None or isinstance(v, (int, float))
                                                               and not isinstance(v, bool) for v in vals):
                vals = [None if v is None else float(v) for v in vals]
            arrays[c] = pa.array(vals)
        tmp = self.folder / (PARQUET + ".tmp")
        pq.write_table(pa.table(arrays), tmp)
        os.replace(tmp, self.folder / PARQUET)
        tmp = self.folder / (CSV + ".tmp")
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for r in rows:
                w.writerow(["" if r.get(c) is None else r.get(c) for c in cols])
        os.replace(tmp, self.folder / CSV)


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``trips.parquet``, read through one open file: a running study replaces the
    table (``os.replace``) after every trip, and ``pq.read_table(path)`` may open the path more
    than once, reading the footer of one version and the pages of the next."""
    import pyarrow.parquet as pq

    try:
        with open(path, "rb") as fh:
            return pq.read_table(fh).to_pylist()
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several types for a bad file
        raise EcotaiError(f"{path}: not a readable results table ({exc})") from None


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
