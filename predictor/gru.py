"""GRU encoder-decoder (GRU-ED) lead-speed predictor.

Architecture (``GRUED``):

* Input: the history ``[n, 3]`` (speed, acceleration, distance to signal),
  min-max scaled to [0, 1]. Consecutive ``frame_steps`` samples (default 5,
  i.e. 0.5 s) are stacked into one encoder input vector, so the encoder GRU
  runs ``n / frame_steps`` steps without dropping a sample.
* Encoder GRU -> final hidden state ``h`` (the summary of the history).
* Decoder GRU over the prediction window, ``m / frame_steps`` steps (one per
  0.5 s), started from ``h`` and **driven by the encoder state**: its input at
  every step is ``h`` itself, not its own previous output.
* Linear head: each decoder step emits ``frame_steps`` scaled speed changes.

Why encoder-state-driven and not autoregressive: an autoregressive decoder
feeds back its own predictions, so training needs teacher forcing and at test
time errors compound over the 50-200 steps of Tp (exposure bias); it also
needs a Python loop of single GRU-cell calls at inference. Driving the decoder
with the encoder state gives the whole horizon in one fused GRU call (fast,
scriptable) and trains on the true loss directly.

Why speed changes: the head predicts ``v(t + k dt) - v(t)`` relative to the
newest observed speed, scaled to [0, 1] by the training range. Constant
velocity is then the all-zero change, so the network only has to learn the
correction to the baseline, and the forecast stays anchored at the true
current speed. Scaled inputs are clipped to [0, 1] (the training range) at
inference, so a speed above anything seen in training cannot drive the GRU
into extrapolation; predicted speeds are clipped at 0.

Weights files are ``torch.save`` dicts of tensors and plain values only, read
back with ``torch.load(weights_only=True)``; the scaler, the window settings
and the training record travel inside, and a JSON copy of everything but the
tensors is written beside them.
"""

from __future__ import annotations

import json
import re
import warnings
from importlib import resources
from pathlib import Path

import numpy as np
import torch
from ecotai.predictor.base import DT_S, as_history, cv_fallback, steps
from ecotai.predictor.scaler import MinMaxScaler
from torch import nn

from ecotai.errors import EcotaiError

#: Format tag stored in every weights file.
FORMAT = "ecotai-gru-ed/1"


class GRUED(nn.Module):
    """Encoder GRU -> hidden -> decoder GRU driven by the encoder state -> linear head."""

    def __init__(self, n_steps: int, m_steps: int, hidden: int = 64, frame_steps: int = 5,
                 n_features: int = 3, layers: int = 1):
        super().__init__()
        if n_steps % frame_steps or m_steps % frame_steps:
            raise EcotaiError(
                f"history ({n_steps}) and prediction ({m_steps}) steps must be multiples of frame_steps = {frame_steps}"
            )
        self.n_steps, self.m_steps = n_steps, m_steps
        self.frame_steps, self.n_features, self.hidden = frame_steps, n_features, hidden
        self.n_enc, self.n_dec = n_steps // frame_steps, m_steps // frame_steps
        self.encoder = nn.GRU(n_features * frame_steps, hidden, num_layers=layers, batch_first=True)
        self.decoder = nn.GRU(hidden, hidden, num_layers=layers, batch_first=True)
        self.head = nn.Linear(hidden, frame_steps)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x [B, n, F]`` scaled history -> ``[B, m]`` scaled speed changes."""
        b = x.shape[0]
        _, h = self.encoder(x.reshape(b, self.n_enc, self.frame_steps * self.n_features))
        ctx = h[-1].unsqueeze(1).expand(b, self.n_dec, self.hidden).contiguous()
        y, _ = self.decoder(ctx, h)
        return self.head(y).reshape(b, self.m_steps)


class GRUPredictor:
    """GRU-ED with its scaler: ``predict(history [n, 3]) -> speeds [m]``."""

    name = "gru"

    def __init__(self, model: GRUED, scaler: MinMaxScaler, th_s: float, tp_s: float, meta: dict | None = None,
                 device: str = "cpu", script: bool = True):
        self.th_s, self.tp_s, self.dt_s = float(th_s), float(tp_s), DT_S
        self.n_steps, self.m_steps = steps(th_s, "th_s"), steps(tp_s, "tp_s")
        if (model.n_steps, model.m_steps) != (self.n_steps, self.m_steps):
            raise EcotaiError("GRU-ED model window does not match th_s/tp_s")
        self.model = model.to(device).eval()
        self.scaler, self.meta, self.device = scaler, dict(meta or {}), torch.device(device)
        self.runner: nn.Module = self.model
        if script:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    self.runner = torch.jit.script(self.model)
            except Exception:  # scripting is an optimisation only; eager gives the same numbers
                self.runner = self.model

    # --- inference -------------------------------------------------------------------------
    def predict_batch(self, histories: np.ndarray, batch_size: int = 4096) -> np.ndarray:
        """``[B, n, 3]`` complete histories -> ``[B, m]`` speeds [m/s] (no NaN handling)."""
        h = np.asarray(histories, dtype=np.float32)
        out = np.empty((h.shape[0], self.m_steps), dtype=np.float64)
        with torch.inference_mode():
            for i in range(0, h.shape[0], batch_size):
                chunk = h[i:i + batch_size]
                x = torch.from_numpy(np.clip(self.scaler.transform(chunk), 0.0, 1.0)).to(self.device)
                y = self.runner(x).cpu().numpy().astype(np.float64)
                out[i:i + batch_size] = chunk[:, -1:, 0] + self.scaler.target_inverse(y)
        return np.maximum(out, 0.0)

    def predict(self, history: np.ndarray) -> np.ndarray:
        """Speeds [m/s] at t+dt ... t+tp_s; incomplete history -> constant velocity + warning."""
        h, complete = as_history(history, self.n_steps, self.name)
        if not complete:
            return cv_fallback(h, self.m_steps, self.name, self.n_steps)
        return self.predict_batch(h[None])[0]

    # --- files -------------------------------------------------------------------------------
    def config(self) -> dict:
        """Window and architecture settings."""
        m = self.model
        return {"th_s": self.th_s, "tp_s": self.tp_s, "dt_s": self.dt_s, "hidden": m.hidden,
                "frame_steps": m.frame_steps, "n_features": m.n_features,
                "layers": m.encoder.num_layers}

    def save(self, path: str | Path) -> Path:
        """Write ``path`` (.pt: tensors, scaler, settings, meta) and ``path.json`` (all but the tensors)."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        info = {"format": FORMAT, "config": self.config(), "scaler": self.scaler.to_dict(), "meta": self.meta}
        state = {k: v.detach().cpu().clone() for k, v in self.model.state_dict().items()}
        torch.save({**info, "state_dict": state}, p)
        p.with_suffix(".json").write_text(json.dumps(info, indent=2) + "\n")
        return p

    @classmethod
    def load(cls, path: str | Path, device: str = "cpu", script: bool = True) -> GRUPredictor:
        """Read a weights file written by ``save`` (``torch.load(weights_only=True)``)."""
        p = Path(path)
        if not p.is_file():
            raise EcotaiError(f"{p}: GRU-ED weights file not found")
        ck = load_tagged(p, FORMAT, "GRU-ED weights file", f"not a GRU-ED weights file (format tag {FORMAT!r} missing)")
        try:
            cfg = ck["config"]
            th_s, tp_s = float(cfg["th_s"]), float(cfg["tp_s"])
            model = GRUED(steps(th_s, "th_s"), steps(tp_s, "tp_s"), hidden=int(cfg["hidden"]),
                          frame_steps=int(cfg["frame_steps"]), n_features=int(cfg["n_features"]),
                          layers=int(cfg.get("layers", 1)))
            model.load_state_dict(ck["state_dict"])
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise EcotaiError(f"{p}: corrupt GRU-ED weights ({type(exc).__name__}: {str(exc).splitlines()[0]})") from None
        scaler = MinMaxScaler.from_dict(ck.get("scaler", {}), str(p))
        return cls(model, scaler, th_s, tp_s, meta=ck.get("meta", {}), device=device, script=script)


def load_tagged(path: Path, fmt: str, what: str, tag_error: str) -> dict:
    """``torch.load(path, weights_only=True)`` of a dict whose ``format`` is ``fmt``.

    EcotaiError ``"{path}: not a readable {what} (...)"`` if torch cannot read it,
    ``"{path}: {tag_error}"`` if the format tag is not ``fmt``.
    """
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise EcotaiError(f"{path}: not a readable {what} ({type(exc).__name__})") from None
    if not isinstance(ck, dict) or ck.get("format") != fmt:
        raise EcotaiError(f"{path}: {tag_error}")
    return ck


_NAME_RE = re.compile(r"^gru_th(?P<th>\d+(?:\.\d+)?)_tp(?P<tp>\d+(?:\.\d+)?)(?:_(?P<variant>[a-z]+))?$")


def default_weights_path(th_s: float, tp_s: float, variant: str = "") -> Path:
    """Path of shipped weights ``predictor/weights/gru_th{th}_tp{tp}[_{variant}].pt``."""
    name = f"gru_th{th_s:g}_tp{tp_s:g}" + (f"_{variant}" if variant else "") + ".pt"
    return Path(str(resources.files("ecotai.predictor") / "weights" / name))


def shipped_windows(variant: str = "") -> list[tuple[float, float]]:
    """``[Th, Tp]`` pairs with shipped weights of ``variant`` ("" = the defaults)."""
    folder = Path(str(resources.files("ecotai.predictor") / "weights"))
    out = []
    for f in folder.glob("gru_th*_tp*.pt"):
        m = _NAME_RE.match(f.stem)
        if m and (m["variant"] or "") == variant:
            out.append((float(m["th"]), float(m["tp"])))
    return sorted(out)


def load_default_gru(th_s: float = 5.0, tp_s: float = 5.0, device: str = "cpu", script: bool = True,
                     variant: str = "") -> GRUPredictor:
    """The shipped GRU-ED for ``[th_s, tp_s]``; an error lists the shipped windows when absent.

    ``variant="human"`` loads the model trained on the NGSIM pairs alone (where shipped).
    """
    p = default_weights_path(th_s, tp_s, variant)
    if not p.is_file():
        have = ", ".join(f"[{a:g}, {b:g}]" for a, b in shipped_windows(variant)) or "none"
        what = f"{variant} " if variant else ""
        raise EcotaiError(f"no shipped {what}GRU-ED weights for Th={th_s:g} s, Tp={tp_s:g} s (shipped: {have}); "
                          "train them with `ecotai predictor train`")
    return GRUPredictor.load(p, device=device, script=script)
