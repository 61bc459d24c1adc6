"""Study figures: the paired-saving distribution per scenario and driver, and fuel against travel time.

Plain rows in, ``matplotlib.figure.Figure`` out (no pyplot); ``ecotai.figures.save_figure`` writes them.
"""

from __future__ import annotations

from matplotlib.figure import Figure

from ecotai.study.summary import paired


def _run(controller: str, predictor: str | None) -> str:
    return controller if predictor is None else f"{controller}:{predictor}"


def saving_distribution_figure(rows: list[dict]) -> Figure:
    """One panel per (scenario, driver): the paired fuel savings of each non-baseline run (box + points)."""
    saving = paired(rows, "fuel_g")
    panels = sorted({(g[0], g[1]) for g in saving if g[2] != "baseline"})
    fig = Figure(figsize=(max(4.0, 3.2 * len(panels)), 3.6), layout="constrained")
    if not panels:
        ax = fig.subplots()
        ax.text(0.5, 0.5, "no paired trips yet", ha="center", va="center", transform=ax.transAxes)
        return fig
    axes = fig.subplots(1, len(panels), squeeze=False, sharey=True)[0]
    for ax, (scen, drv) in zip(axes, panels, strict=True):
        groups = sorted((g for g in saving if g[0] == scen and g[1] == drv and g[2] != "baseline"),
                        key=lambda g: _run(g[2], g[3]))
        data = [saving[g] for g in groups]
        ax.boxplot(data, showfliers=False)
        for i, vals in enumerate(data, start=1):
            ax.plot([i] * len(vals), vals, "o", ms=3, alpha=0.6)
        ax.set_xticks(range(1, len(groups) + 1), [_run(g[2], g[3]) for g in groups], rotation=20)
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_title(f"{scen} · {drv}", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("paired fuel saving vs baseline [%]")
    return fig


def fuel_time_figure(rows: list[dict]) -> Figure:
    """Fuel [g] against travel time [s] of every completed trip, one colour per run, one marker per driver."""
    fig = Figure(figsize=(6.0, 4.2), layout="constrained")
    ax = fig.subplots()
    ok = [r for r in rows if r.get("status") == "ok" and r.get("fuel_g") is not None]
    runs = sorted({_run(r["controller"], r.get("predictor")) for r in ok})
    drivers = sorted({r["driver"] for r in ok})
    markers = "osD^vP*X"
    for i, run in enumerate(runs):
        for j, drv in enumerate(drivers):
            pts = [r for r in ok if _run(r["controller"], r.get("predictor")) == run and r["driver"] == drv]
            if pts:
                ax.plot([r["travel_time_s"] for r in pts], [r["fuel_g"] for r in pts], markers[j % len(markers)],
                        color=f"C{i}", ms=4, alpha=0.7, label=f"{run} · {drv}")
    ax.set_xlabel("travel time [s]")
    ax.set_ylabel("fuel [g]")
    ax.grid(alpha=0.3)
    if ok:
        ax.legend(fontsize=7, ncol=2)
    return fig
