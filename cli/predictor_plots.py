"""PNG figures for ``ecotai predictor``: predicted vs actual speed, correlation, sensitivity bars.

Presentation only (``matplotlib.figure.Figure``, no pyplot; written with
:func:`ecotai.figures.save_figure`); the numbers come from
``ecotai.predictor.evaluate.EvalResult``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from ecotai.predictor.base import DT_S
from matplotlib.figure import Figure

from ecotai.figures import save_figure

_LABELS = {"gru": "GRU-ED", "cv": "const. velocity", "ca": "const. acceleration"}


def plot_examples(res, path: Path, n: int = 6) -> Path:
    """History, true future and each forecast for ``n`` windows with large speed changes."""
    change = np.abs(res.truth_mps[:, -1] - res.history_mps[:, -1])
    order = np.argsort(change)
    picks = order[np.linspace(len(order) // 2, len(order) - 1, n).astype(int)]
    th_steps, tp_steps = res.history_mps.shape[1], res.truth_mps.shape[1]
    t_h = (np.arange(th_steps) - th_steps + 1) * DT_S
    t_f = np.arange(1, tp_steps + 1) * DT_S
    fig = Figure(figsize=(4 * ((n + 1) // 2), 6))
    axes = fig.subplots(2, (n + 1) // 2, sharex=True)
    for ax, i in zip(np.ravel(axes), picks, strict=False):
        ax.plot(t_h, res.history_mps[i], color="0.4", label="history")
        ax.plot(t_f, res.truth_mps[i], color="k", lw=2, label="actual")
        for name, style in (("gru", "-"), ("cv", "--"), ("ca", ":")):
            if name in res.predictions_mps:
                ax.plot(t_f, res.predictions_mps[name][i], style, label=_LABELS[name])
        ax.axvline(0.0, color="0.8", lw=0.8)
        ax.set_xlabel("time from now [s]")
        ax.set_ylabel("speed [m/s]")
    np.ravel(axes)[0].legend(fontsize=7)
    fig.suptitle(f"Predicted vs actual lead speed, [Th, Tp] = [{res.th_s:g}, {res.tp_s:g}] s")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def plot_correlation(res, path: Path, max_points: int = 20000) -> Path:
    """Predicted vs actual speed scatter for each predictor, with the Pearson r and RMSE."""
    names = [k for k in ("gru", "cv", "ca") if k in res.predictions_mps]
    truth = res.truth_mps.ravel()
    rng = np.random.default_rng(0)
    idx = rng.choice(truth.size, size=min(max_points, truth.size), replace=False)
    fig = Figure(figsize=(4.2 * len(names), 4.2))
    axes = fig.subplots(1, len(names), sharex=True, sharey=True)
    hi = float(truth.max()) * 1.05
    for ax, name in zip(np.atleast_1d(axes), names, strict=True):
        pred = res.predictions_mps[name].ravel()
        r = float(np.corrcoef(pred, truth)[0, 1])
        ax.scatter(truth[idx], pred[idx], s=2, alpha=0.25)
        ax.plot([0, hi], [0, hi], color="k", lw=0.8)
        ax.set_title(f"{_LABELS[name]}: r = {r:.3f}, RMSE = {res.rmse_mps[name]:.2f} m/s", fontsize=9)
        ax.set_xlabel("actual speed [m/s]")
        ax.set_ylabel("predicted speed [m/s]")
    fig.suptitle(f"[Th, Tp] = [{res.th_s:g}, {res.tp_s:g}] s, {res.n_windows} windows")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def plot_sensitivity(rows: list[dict], path: Path) -> Path:
    """Grouped bars of RMSE per [Th, Tp]: paper GRU-ED, ours, CV, CA."""
    labels = [f"[{r['th_s']:g},{r['tp_s']:g}]" for r in rows]
    x = np.arange(len(rows))
    fig = Figure(figsize=(8, 4))
    ax = fig.subplots()
    series = (("paper_gru_mps", "paper GRU-ED"), ("gru_mps", "GRU-ED (ours)"), ("cv_mps", "CV"), ("ca_mps", "CA"))
    for k, (key, label) in enumerate(series):
        vals = [np.nan if r[key] is None else r[key] for r in rows]
        ax.bar(x + (k - 1.5) * 0.2, vals, 0.2, label=label)
    ax.set_xticks(x, labels)
    ax.set_xlabel("[Th, Tp] [s]")
    ax.set_ylabel("RMSE [m/s]")
    ax.legend()
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
