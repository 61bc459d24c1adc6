"""Training GRU-ED on car-following tracks: split by vehicle, early stopping, seed.

``train_gru(tracks, TrainConfig(...))`` holds out ``test_fraction`` of the
tracks by vehicle (never used here; ``evaluate`` scores on it), takes a
validation part from the remaining vehicles for early stopping, cuts
overlapping windows every ``stride_s``, and trains with Adam on the MSE of
the scaled speed changes. The best validation epoch is kept. Progress goes to
an optional callback (the CLI draws a tqdm bar with it).
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from ecotai.predictor.base import steps
from ecotai.predictor.data import Track, check_lengths, make_windows, split_by_vehicle
from ecotai.predictor.gru import GRUED, GRUPredictor, load_tagged
from ecotai.predictor.scaler import MinMaxScaler

from ecotai.errors import EcotaiError


@dataclass(frozen=True)
class TrainConfig:
    """Settings of one GRU-ED training run."""

    th_s: float = 5.0
    """History length Th [s]."""
    tp_s: float = 5.0
    """Prediction length Tp [s]."""
    hidden: int = 64
    """GRU hidden size [-]."""
    frame_steps: int = 5
    """Samples per GRU step (5 = 0.5 s) [-]."""
    layers: int = 1
    """GRU layers [-]."""
    epochs: int = 40
    """Maximum number of epochs [-]."""
    patience: int = 5
    """Stop after this many epochs without a better validation RMSE [-]."""
    batch_size: int = 256
    """Windows per optimiser step [-]."""
    lr: float = 2e-3
    """Adam learning rate [-]."""
    weight_decay: float = 1e-5
    """Adam weight decay [-]."""
    stride_s: float = 0.2
    """Spacing of the start times of overlapping training windows [s]."""
    windows_per_epoch: int = 60000
    """Random subset of training windows drawn each epoch (all if fewer) [-]."""
    test_fraction: float = 0.3
    """Share of samples held out by vehicle for testing (not used in training) [-]."""
    val_fraction: float = 0.15
    """Share of the training vehicles' samples used for early stopping [-]."""
    seed: int = 0
    """Seed of the split, the initial weights and the batch order [-]."""
    device: str = "cpu"
    """Torch device (``cpu`` or ``cuda``)."""
    threads: int = 1
    """Torch CPU threads [-]."""

    def __post_init__(self):
        checks = {
            "hidden": (self.hidden, 1, 4096), "frame_steps": (self.frame_steps, 1, 100),
            "layers": (self.layers, 1, 4), "epochs": (self.epochs, 1, 10000),
            "patience": (self.patience, 1, 10000), "batch_size": (self.batch_size, 1, 1 << 20),
            "windows_per_epoch": (self.windows_per_epoch, 1, 1 << 30), "threads": (self.threads, 1, 256),
        }
        for name, (val, lo, hi) in checks.items():
            if not lo <= val <= hi:
                raise EcotaiError(f"train: {name} = {val} is out of range (allowed: {lo} to {hi})")
        for name, val, lo, hi in (("test_fraction", self.test_fraction, 0.0, 0.9),
                                  ("val_fraction", self.val_fraction, 0.01, 0.9)):
            if not lo < val < hi:
                raise EcotaiError(f"train: {name} = {val} is out of range (allowed: {lo} < x < {hi})")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise EcotaiError(f"train: lr = {self.lr} must be > 0")
        n, m = steps(self.th_s, "th_s"), steps(self.tp_s, "tp_s")
        if n % self.frame_steps or m % self.frame_steps:
            raise EcotaiError(f"train: Th and Tp must be multiples of frame_steps * 0.1 s = {self.frame_steps * 0.1:g} s")
        steps(self.stride_s, "stride_s")


@dataclass
class TrainReport:
    """What happened in a training run."""

    train_rmse_mps: list[float] = field(default_factory=list)
    """Training RMSE per epoch [m/s]."""
    val_rmse_mps: list[float] = field(default_factory=list)
    """Validation RMSE per epoch [m/s]."""
    best_epoch: int = 0
    """1-based epoch whose weights were kept [-]."""
    n_train_windows: int = 0
    n_val_windows: int = 0
    n_train_tracks: int = 0
    n_val_tracks: int = 0
    n_test_tracks: int = 0
    seconds: float = 0.0
    """Wall time [s]."""


def _rmse(model: GRUED, x: torch.Tensor, y: torch.Tensor, span: float, bs: int = 4096) -> float:
    model.eval()
    se, n = 0.0, 0
    with torch.no_grad():
        for i in range(0, x.shape[0], bs):
            d = model(x[i:i + bs]) - y[i:i + bs]
            se += float((d * d).sum())
            n += d.numel()
    return math.sqrt(se / max(n, 1)) * span


def _tensors(scaler: MinMaxScaler, w, device) -> tuple[torch.Tensor, torch.Tensor]:
    x = torch.from_numpy(scaler.transform(w.history).astype(np.float32)).to(device)
    dv = w.future - w.history[:, -1:, 0]
    y = torch.from_numpy(scaler.target_transform(dv).astype(np.float32)).to(device)
    return x, y


#: Format tag of a training checkpoint (resumable state, not a predictor).
CHECKPOINT_FORMAT = "ecotai-gru-ed-train/1"


def _save_checkpoint(path: Path, cfg: TrainConfig, epoch: int, model, opt, sched, rng, best: float,
                     best_state, stale: int, rep: TrainReport) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save({"format": CHECKPOINT_FORMAT, "config": asdict(cfg), "epoch": epoch,
                "model": model.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(),
                "rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(), "best": best,
                "best_state": best_state, "stale": stale, "best_epoch": rep.best_epoch,
                "train_rmse": list(rep.train_rmse_mps), "val_rmse": list(rep.val_rmse_mps)}, tmp)
    tmp.replace(path)


def _load_checkpoint(path: Path, cfg: TrainConfig) -> dict:
    ck = load_tagged(path, CHECKPOINT_FORMAT, "training checkpoint", "not a GRU-ED training checkpoint")
    old = {k: v for k, v in ck["config"].items() if k != "epochs"}
    new = {k: v for k, v in asdict(cfg).items() if k != "epochs"}
    diff = sorted(k for k in new if old.get(k) != new[k])
    if diff:
        raise EcotaiError(f"{path}: checkpoint was made with other settings ({', '.join(diff)}); "
                          "only --epochs may change on --resume")
    return ck


def train_gru(tracks: list[Track], cfg: TrainConfig, meta: dict | None = None,
              progress: Callable[[dict], None] | None = None, checkpoint: str | Path | None = None,
              resume: bool = False) -> tuple[GRUPredictor, TrainReport]:
    """Train GRU-ED on ``tracks`` (the test share is held out); returns the best predictor and a report.

    With ``checkpoint`` the full training state (weights, optimiser, scheduler,
    random generators, early-stopping state) is written there after every
    epoch; ``resume=True`` continues from it (same settings; ``epochs`` may
    grow) and gives the same result as an uninterrupted run.
    """
    t0 = time.perf_counter()
    if cfg.device.startswith("cuda") and not torch.cuda.is_available():
        raise EcotaiError("train: device cuda requested but no CUDA GPU is available")
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    device = torch.device(cfg.device)
    tracks = check_lengths(tracks, cfg.th_s, cfg.tp_s, "training data")
    fit, test = split_by_vehicle(tracks, cfg.test_fraction, cfg.seed)
    train_tr, val_tr = split_by_vehicle(fit, cfg.val_fraction, cfg.seed + 1)
    n, m = steps(cfg.th_s, "th_s"), steps(cfg.tp_s, "tp_s")
    w_train = make_windows(train_tr, n, m, steps(cfg.stride_s, "stride_s"))
    w_val = make_windows(val_tr, n, m, 10)
    if len(w_train) == 0 or len(w_val) == 0:
        raise EcotaiError("training data: too few tracks long enough for Th + Tp to train and validate")
    scaler = MinMaxScaler.fit(w_train.history, w_train.future)
    x_tr, y_tr = _tensors(scaler, w_train, device)
    x_va, y_va = _tensors(scaler, w_val, device)
    span = scaler.target_max - scaler.target_min

    model = GRUED(n, m, hidden=cfg.hidden, frame_steps=cfg.frame_steps, layers=cfg.layers).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=0.5, patience=2)
    rep = TrainReport(n_train_windows=len(w_train), n_val_windows=len(w_val), n_train_tracks=len(train_tr),
                      n_val_tracks=len(val_tr), n_test_tracks=len(test))
    best, best_state, stale, first = float("inf"), None, 0, 1
    ck_path = Path(checkpoint) if checkpoint is not None else None
    if resume:
        if ck_path is None or not ck_path.is_file():
            raise EcotaiError(f"--resume: no training checkpoint at {ck_path}")
        ck = _load_checkpoint(ck_path, cfg)
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        sched.load_state_dict(ck["sched"])
        rng.bit_generator.state = ck["rng"]
        torch.set_rng_state(ck["torch_rng"])
        best, best_state, stale, first = float(ck["best"]), ck["best_state"], int(ck["stale"]), int(ck["epoch"]) + 1
        rep.best_epoch, rep.train_rmse_mps, rep.val_rmse_mps = int(ck["best_epoch"]), ck["train_rmse"], ck["val_rmse"]
        if stale >= cfg.patience:
            first = cfg.epochs + 1  # it had stopped early: nothing left to do
    for epoch in range(first, cfg.epochs + 1):
        model.train()
        idx = rng.permutation(len(w_train))[: cfg.windows_per_epoch]
        se, cnt = 0.0, 0
        for i in range(0, idx.size, cfg.batch_size):
            b = torch.from_numpy(idx[i:i + cfg.batch_size]).to(device)
            pred = model(x_tr[b])
            loss = torch.mean((pred - y_tr[b]) ** 2)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            opt.step()
            se += float(loss.detach()) * b.numel()
            cnt += b.numel()
        tr_rmse = math.sqrt(se / cnt) * span
        va_rmse = _rmse(model, x_va, y_va, span)
        sched.step(va_rmse)
        rep.train_rmse_mps.append(tr_rmse)
        rep.val_rmse_mps.append(va_rmse)
        if va_rmse < best - 1e-5:
            best, best_state, stale, rep.best_epoch = va_rmse, copy.deepcopy(model.state_dict()), 0, epoch
        else:
            stale += 1
        if ck_path is not None:
            _save_checkpoint(ck_path, cfg, epoch, model, opt, sched, rng, best, best_state, stale, rep)
        if progress is not None:
            progress({"epoch": epoch, "epochs": cfg.epochs, "train_rmse_mps": tr_rmse, "val_rmse_mps": va_rmse,
                      "best_val_rmse_mps": best})
        if stale >= cfg.patience:
            break
    model.load_state_dict(best_state)
    rep.seconds = time.perf_counter() - t0
    info = {"train_config": asdict(cfg), "best_epoch": rep.best_epoch, "epochs_run": len(rep.val_rmse_mps),
            "val_rmse_mps": best, "n_train_windows": rep.n_train_windows, "n_val_windows": rep.n_val_windows,
            "n_train_tracks": rep.n_train_tracks, "n_val_tracks": rep.n_val_tracks,
            "n_test_tracks": rep.n_test_tracks, "train_seconds": round(rep.seconds, 1)}
    info.update(meta or {})
    pred = GRUPredictor(model.cpu(), scaler, cfg.th_s, cfg.tp_s, meta=info)
    return pred, rep
