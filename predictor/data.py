"""Car-following CSV loading, the split by vehicle, and windowing.

File format (the NGSIM I-80 pairs in ``../shared/data/ngsim_i80/pairs``): one
leader/follower pair per CSV, 0.1 s rows, US units. Columns used here:
``t`` [s], ``v_follower``, ``v_leader`` [ft/s], ``a_follower``, ``a_leader``
[ft/s^2]; optional ``dist_signal_follower``, ``dist_signal_leader`` [ft]
(distance to the next signal's stop line, written by the SUMO data generator;
absent = no signal within V2I range = 500 m, as on I-80). Everything is
converted to SI here. Each leader track and each follower track is one target
(both are human driving).

File names ``<prefix>_f<follower>_l<leader>[_<n>].csv`` name the vehicles; the
train/test split keeps every vehicle (and the partner it is paired with) on one
side, so no driver is seen in both (see ``split_by_vehicle``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from ecotai.predictor.base import DT_S, NO_SIGNAL_DIST_M

from ecotai.errors import EcotaiError

#: One foot [m].
FT_M = 0.3048
#: Columns every file must have.
REQUIRED_COLUMNS = ("t", "v_follower", "a_follower", "v_leader", "a_leader")
#: Optional distance-to-signal columns [ft].
DIST_COLUMNS = {"follower": "dist_signal_follower", "leader": "dist_signal_leader"}
_NAME_RE = re.compile(r"^(?P<prefix>.+)_f(?P<f>[^_]+)_l(?P<l>[^_]+?)(?:_\d+)?$")


@dataclass(frozen=True)
class Track:
    """One vehicle's trajectory at 0.1 s: speed [m/s], acceleration [m/s^2], distance to signal [m]."""

    name: str
    """``file.csv:leader`` or ``file.csv:follower``."""
    vehicle: str
    """Vehicle key, unique across files (``<prefix>/<id>``)."""
    partner: str
    """Vehicle key of the other car of the pair."""
    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    dist_m: np.ndarray
    dataset: str = ""
    """Folder (or file) the track was loaded from; the split is made per dataset."""

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.speed_mps.size)

    @property
    def duration_s(self) -> float:
        """Track length [s]."""
        return self.n * DT_S

    def features(self) -> np.ndarray:
        """``[n, 3]`` array (speed_mps, accel_mps2, dist_to_signal_m)."""
        return np.stack([self.speed_mps, self.accel_mps2, self.dist_m], axis=1)


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    try:
        with path.open("r", encoding="utf-8") as fh:
            header = fh.readline().strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise EcotaiError(f"{path}: cannot read ({exc})") from None
    cols = [c.strip() for c in header.split(",")]
    missing = [c for c in REQUIRED_COLUMNS if c not in cols]
    if missing:
        raise EcotaiError(
            f"{path}: missing column(s) {', '.join(missing)} (need {', '.join(REQUIRED_COLUMNS)}; "
            f"found {', '.join(cols) or 'none'})"
        )
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=np.float64)
    except ValueError as exc:
        raise EcotaiError(f"{path}: not a numeric CSV ({str(exc).splitlines()[0]})") from None
    if data.shape[0] < 2:
        raise EcotaiError(f"{path}: fewer than 2 data rows")
    if data.shape[1] != len(cols):
        raise EcotaiError(f"{path}: {data.shape[1]} values per row but {len(cols)} header columns")
    return cols, data


def load_pair_file(path: str | Path, dataset: str = "") -> list[Track]:
    """Load one pair CSV as two tracks (leader, follower), in SI units."""
    p = Path(path)
    cols, data = _read_csv(p)
    col = {c: data[:, i] for i, c in enumerate(cols)}
    t = col["t"]
    dt = np.diff(t)
    if not np.all(np.abs(dt - DT_S) < 1e-3):
        bad = float(dt[np.argmax(np.abs(dt - DT_S))])
        raise EcotaiError(f"{p}: column t must step by {DT_S} s (found a step of {bad:g} s)")
    m = _NAME_RE.match(p.stem)
    if m:
        keys = {"follower": f"{m['prefix']}/{m['f']}", "leader": f"{m['prefix']}/{m['l']}"}
    else:
        keys = {r: f"{p.stem}/{r}" for r in ("follower", "leader")}
    tracks = []
    for role, other in (("leader", "follower"), ("follower", "leader")):
        v = col[f"v_{role}"] * FT_M
        a = col[f"a_{role}"] * FT_M
        dcol = DIST_COLUMNS[role]
        d = col[dcol] * FT_M if dcol in col else np.full_like(v, NO_SIGNAL_DIST_M)
        for what, arr in (("v", v), ("a", a), ("dist", d)):
            if not np.isfinite(arr).all():
                raise EcotaiError(f"{p}: non-numeric or missing values in the {role} {what} column")
        tracks.append(Track(
            name=f"{p.name}:{role}", vehicle=keys[role], partner=keys[other],
            speed_mps=v, accel_mps2=a, dist_m=np.clip(d, 0.0, NO_SIGNAL_DIST_M), dataset=dataset,
        ))
    return tracks


def csv_files(data: str | Path) -> list[Path]:
    """The CSV files of a folder (sorted) or the single file given."""
    p = Path(data)
    if p.is_file():
        return [p]
    if not p.is_dir():
        raise EcotaiError(f"{p}: no such file or folder")
    files = sorted(p.glob("*.csv"))
    if not files:
        raise EcotaiError(f"{p}: no .csv files in this folder")
    return files


def load_tracks(*data: str | Path) -> list[Track]:
    """Load all tracks of one or more folders or files."""
    tracks: list[Track] = []
    for d in data:
        for f in csv_files(d):
            tracks.extend(load_pair_file(f, dataset=str(d)))
    return tracks


#: Folder of the NGSIM I-80 pairs inside the shared reference data folder.
NGSIM_SUBDIR = "ngsim_i80/pairs"


def split_by_vehicle(tracks: list[Track], test_fraction: float = 0.3, seed: int = 0) -> tuple[list[Track], list[Track]]:
    """Split tracks into (train, test) with no vehicle on both sides.

    Vehicles joined by a shared file (leader and follower of a pair) or by
    appearing in several files form one group (union-find); whole groups are
    shuffled with ``seed`` and assigned to the test side until it holds
    ``test_fraction`` of all samples. Each dataset (folder) is split on its
    own, so the held-out NGSIM vehicles are the same whether or not simulated
    data is trained on beside them.
    """
    if not 0.0 < test_fraction < 1.0:
        raise EcotaiError(f"test_fraction = {test_fraction} must be in (0, 1)")
    by_set: dict[str, list[int]] = {}
    for i, tr in enumerate(tracks):
        by_set.setdefault(tr.dataset, []).append(i)
    test_idx: set[int] = set()
    for members in by_set.values():
        sub = [tracks[i] for i in members]
        test_idx.update(members[j] for j in _split_one(sub, test_fraction, seed))
    train = [tr for i, tr in enumerate(tracks) if i not in test_idx]
    test = [tr for i, tr in enumerate(tracks) if i in test_idx]
    return train, test


def _split_one(tracks: list[Track], test_fraction: float, seed: int) -> set[int]:
    """Indices of the test tracks of one dataset (see ``split_by_vehicle``)."""
    parent: dict[str, str] = {}

    def find(k: str) -> str:
        parent.setdefault(k, k)
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    for tr in tracks:
        a, b = find(tr.vehicle), find(tr.partner)
        if a != b:
            parent[max(a, b)] = min(a, b)
    groups: dict[str, list[int]] = {}
    for i, tr in enumerate(tracks):
        groups.setdefault(find(tr.vehicle), []).append(i)
    keys = sorted(groups)
    order = np.random.default_rng(seed).permutation(len(keys))
    total = sum(tr.n for tr in tracks)
    test_idx: set[int] = set()
    n_test = 0
    for gi in order:
        if n_test >= test_fraction * total:
            break
        members = groups[keys[gi]]
        test_idx.update(members)
        n_test += sum(tracks[i].n for i in members)
    return test_idx


@dataclass(frozen=True)
class Windows:
    """History/future windows cut from tracks."""

    history: np.ndarray
    """``[N, n, 3]`` features, newest last."""
    future: np.ndarray
    """``[N, m]`` true speeds [m/s] at t+dt ... t+Tp."""
    track: np.ndarray
    """``[N]`` index of the source track."""

    def __len__(self) -> int:
        return int(self.future.shape[0])


def make_windows(tracks: list[Track], n_steps: int, m_steps: int, stride_steps: int = 10,
                 dtype=np.float32) -> Windows:
    """Cut every track into windows of ``n_steps`` history + ``m_steps`` future, every ``stride_steps``.

    Tracks shorter than ``n_steps + m_steps`` give no window (see ``check_lengths``).
    """
    if stride_steps < 1:
        raise EcotaiError(f"stride = {stride_steps} steps must be >= 1")
    L = n_steps + m_steps
    hs, fs, ts = [], [], []
    for i, tr in enumerate(tracks):
        if tr.n < L:
            continue
        feats = tr.features()
        starts = np.arange(0, tr.n - L + 1, stride_steps)
        idx_h = starts[:, None] + np.arange(n_steps)[None, :]
        idx_f = starts[:, None] + n_steps + np.arange(m_steps)[None, :]
        hs.append(feats[idx_h].astype(dtype))
        fs.append(tr.speed_mps[idx_f].astype(dtype))
        ts.append(np.full(starts.size, i))
    if not hs:
        return Windows(np.zeros((0, n_steps, 3), dtype), np.zeros((0, m_steps), dtype), np.zeros(0, int))
    return Windows(np.concatenate(hs), np.concatenate(fs), np.concatenate(ts))


def check_lengths(tracks: list[Track], th_s: float, tp_s: float, where: str) -> list[Track]:
    """Tracks long enough for one ``th_s + tp_s`` window; none at all is an error naming ``where``."""
    need = int(round((th_s + tp_s) / DT_S))
    ok = [tr for tr in tracks if tr.n >= need]
    if not tracks:
        raise EcotaiError(f"{where}: no tracks")
    if not ok:
        longest = max(tr.duration_s for tr in tracks)
        raise EcotaiError(
            f"{where}: every track is shorter than Th + Tp = {th_s + tp_s:g} s (longest {longest:.1f} s)"
        )
    return ok
