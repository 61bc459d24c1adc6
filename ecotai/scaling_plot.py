"""PNG figure of a grid-resolution scaling study (``ecotai scale --plot``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path


def _label(r: dict) -> str:
    return f"dv={r['dv_mps']:g} ns={r['ns']} dt={r['dt_s']:g} {r['backend']}"


def plot_study(rows: Sequence[dict], path: str | Path) -> Path:
    """Left: solve time vs states (log-log), long- and short-term sweeps. Right: plan fuel and
    travel time vs long-term states (one point per setting)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.8))
    for key, marker, name in (("lt", "o", "long-term (v, SoC) x route"), ("st", "s", "short-term (v, SoC, t)")):
        pts = [(r[f"{key}_states"], r[f"{key}_solve_s"], r) for r in rows if r.get(f"{key}_solve_s")]
        if pts:
            ax1.loglog([p[0] for p in pts], [p[1] for p in pts], marker, label=name, alpha=0.8)
            for x, y, r in pts:
                ax1.annotate(_label(r), (x, y), fontsize=6, alpha=0.7, xytext=(3, 3), textcoords="offset points")
    ax1.set_xlabel("states per stage")
    ax1.set_ylabel("solve time (median) [s]")
    ax1.set_title("Sweep time vs grid size")
    ax1.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=8)
    q = sorted((r for r in rows if r.get("fuel_g") is not None), key=lambda r: r["lt_states"])
    if q:
        xs = [r["lt_states"] for r in q]
        ax2.semilogx(xs, [r["fuel_g"] for r in q], "o-", color="tab:green", label="fuel [g]")
        for r in q:
            ax2.annotate(_label(r), (r["lt_states"], r["fuel_g"]), fontsize=6, alpha=0.7,
                         xytext=(3, 3), textcoords="offset points")
        ax2.set_ylabel("planned fuel over the route [g]", color="tab:green")
        ax3 = ax2.twinx()
        ax3.semilogx(xs, [r["travel_time_s"] for r in q], "s--", color="tab:blue", label="travel time [s]")
        ax3.set_ylabel("planned travel time [s]", color="tab:blue")
    ax2.set_xlabel("long-term states per stage (nv x ns)")
    ax2.set_title("Plan quality vs resolution (long-term plan)")
    ax2.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
