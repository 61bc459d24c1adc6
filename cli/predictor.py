"""``ecotai predictor``: train, evaluate and study the lead-speed predictors."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

import click
from ecotai.cli.common import echo_json

#: The paper's GRU-ED RMSE [m/s] for each [Th, Tp] pair of the sensitivity study.
PAPER_RMSE_MPS = {(5, 5): 0.77, (5, 10): 1.85, (5, 20): 3.45, (10, 10): 1.83, (10, 20): 3.44, (20, 20): 3.36}


def _data_dirs(data: tuple[str, ...]) -> list[Path]:
    if data:
        return [Path(d) for d in data]
    from ecotai.predictor.data import NGSIM_SUBDIR

    from ecotai.paths import shared_data_dir

    return [shared_data_dir() / NGSIM_SUBDIR]


def _describe_data(dirs: list[Path], tracks) -> dict:
    from ecotai.predictor.base import DT_S

    return {"paths": [str(d) for d in dirs], "n_tracks": len(tracks),
            "hours": round(sum(t.n for t in tracks) * DT_S / 3600.0, 2)}


def _progress_bar(total: int, desc: str):
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="epoch", file=sys.stderr, leave=False)

    def update(ev: dict) -> None:
        bar.update(1)
        bar.set_postfix(train=f"{ev['train_rmse_mps']:.3f}", val=f"{ev['val_rmse_mps']:.3f}")

    return bar, update


def _train_one(tracks, dirs, th, tp, epochs, hidden, stride, seed, device, threads, command, windows_per_epoch,
               checkpoint=None, resume=False):
    from ecotai.predictor.data import split_by_vehicle
    from ecotai.predictor.evaluate import evaluate_tracks
    from ecotai.predictor.train import TrainConfig, train_gru

    cfg = TrainConfig(th_s=th, tp_s=tp, epochs=epochs, hidden=hidden, stride_s=stride, seed=seed,
                      device=device, threads=threads, windows_per_epoch=windows_per_epoch)
    bar, update = _progress_bar(epochs, f"GRU-ED [{th:g},{tp:g}]")
    try:
        pred, rep = train_gru(tracks, cfg, meta={"command": command, "data": _describe_data(dirs, tracks)},
                              progress=update, checkpoint=checkpoint, resume=resume)
    finally:
        bar.close()
    _, test = split_by_vehicle(tracks, cfg.test_fraction, cfg.seed)
    res = evaluate_tracks(test, th, tp, gru=pred, where="held-out test split")
    pred.meta["test"] = {"split": f"{cfg.test_fraction:g} of samples by vehicle, seed {cfg.seed}",
                         **res.to_dict()}
    return pred, rep, res


@click.group("predictor")
def predictor() -> None:
    """Lead-speed predictors: GRU-ED, constant velocity (cv), constant acceleration (ca).

    \b
    Example:
      ecotai predictor evaluate --data ../shared/data/ngsim_i80/pairs --th 5 --tp 5
      ecotai predictor train --th 5 --tp 5 --out gru_th5_tp5.pt
      ecotai predictor sensitivity --out-dir sensitivity/
    """


@predictor.command("train")
@click.option("--th", "th", type=float, default=5.0, show_default=True, help="History length Th [s].")
@click.option("--tp", "tp", type=float, default=5.0, show_default=True, help="Prediction length Tp [s].")
@click.option("--data", multiple=True, metavar="DIR",
              help="Folder(s) of pair CSVs (repeatable; default: the NGSIM I-80 pairs in ../shared/data).")
@click.option("--out", type=click.Path(dir_okay=False), default=None,
              help="Weights file to write [default: gru_th{TH}_tp{TP}.pt]; a .json copy goes beside it.")
@click.option("--epochs", type=int, default=40, show_default=True, help="Maximum epochs (early stopping on validation).")
@click.option("--hidden", type=int, default=64, show_default=True, help="GRU hidden size.")
@click.option("--stride", type=float, default=0.2, show_default=True, help="Training window spacing [s].")
@click.option("--windows-per-epoch", type=int, default=60000, show_default=True,
              help="Random training windows drawn per epoch.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of split, weights and batches.")
@click.option("--device", default="cpu", show_default=True, help="Torch device: cpu or cuda.")
@click.option("--threads", type=int, default=1, show_default=True, help="Torch CPU threads (1 is fastest on a shared machine).")
@click.option("--checkpoint", type=click.Path(dir_okay=False), default=None,
              help="Write the resumable training state here after every epoch.")
@click.option("--resume", is_flag=True, help="Continue from --checkpoint (same settings; --epochs may grow).")
@click.option("--json", "as_json", is_flag=True, help="Print the training report as JSON.")
def train(th, tp, data, out, epochs, hidden, stride, windows_per_epoch, seed, device, threads, checkpoint, resume,
          as_json) -> None:
    """Train GRU-ED; 30 % of the vehicles are held out and scored after training.

    \b
    Example:
      nice ecotai predictor train --th 5 --tp 5 --out predictor/weights/gru_th5_tp5.pt
      ecotai predictor train --th 5 --tp 10 --data ../shared/data/ngsim_i80/pairs --data sumo_pairs/
      ecotai predictor train --epochs 80 --checkpoint run.ckpt --resume   # continue a run
    """
    from ecotai.predictor.data import load_tracks

    if resume and not checkpoint:
        raise click.UsageError("--resume needs --checkpoint PATH")
    dirs = _data_dirs(data)
    tracks = load_tracks(*dirs)
    out = Path(out or f"gru_th{th:g}_tp{tp:g}.pt")
    command = "ecotai predictor train " + " ".join(
        [f"--th {th:g} --tp {tp:g}"] + [f"--data {shlex.quote(str(d))}" for d in data]
        + [f"--epochs {epochs} --hidden {hidden} --stride {stride:g} --windows-per-epoch {windows_per_epoch} "
           f"--seed {seed}"])
    pred, rep, res = _train_one(tracks, dirs, th, tp, epochs, hidden, stride, seed, device, threads, command,
                                windows_per_epoch, checkpoint, resume)
    pred.save(out)
    summary = {"weights": str(out), "best_epoch": rep.best_epoch, "epochs_run": len(rep.val_rmse_mps),
               "val_rmse_mps": min(rep.val_rmse_mps), "train_seconds": round(rep.seconds, 1),
               "n_train_windows": rep.n_train_windows, "test": res.to_dict()}
    if as_json:
        echo_json(summary)
        return
    r = res.rmse_mps
    click.echo(f"wrote {out} (best epoch {rep.best_epoch}/{len(rep.val_rmse_mps)}, {rep.seconds:.0f} s)")
    click.echo(f"held-out RMSE [m/s] at [{th:g}, {tp:g}] over {res.n_windows} windows: "
               f"GRU-ED {r['gru']:.3f}, CV {r['cv']:.3f}, CA {r['ca']:.3f} "
               f"({100 * res.improvement_over_cv():.0f} % below CV)")


@predictor.command("evaluate")
@click.option("--data", required=True, metavar="DIR", help="Folder (or one file) of pair CSVs in the NGSIM pairs format.")
@click.option("--th", "th", type=float, default=5.0, show_default=True, help="History length Th [s].")
@click.option("--tp", "tp", type=float, default=5.0, show_default=True, help="Prediction length Tp [s].")
@click.option("--weights", type=click.Path(dir_okay=False), default=None,
              help="GRU-ED weights [default: the shipped weights for Th, Tp].")
@click.option("--variant", type=click.Choice(["default", "human"]), default="default", show_default=True,
              help="Shipped weights: default (NGSIM + SUMO training) or human (NGSIM only).")
@click.option("--split", type=click.Choice(["all", "test"]), default="all", show_default=True,
              help="all tracks, or only the held-out test vehicles of the weights' training split.")
@click.option("--stride", type=float, default=1.0, show_default=True, help="Window spacing [s].")
@click.option("--plots", type=click.Path(file_okay=False), default=None,
              help="Folder for PNGs of predicted vs actual speed and a correlation plot.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def evaluate(data, th, tp, weights, variant, split, stride, plots, as_json) -> None:
    """RMSE [m/s] of GRU-ED, constant velocity and constant acceleration, overall and per second.

    Every leader and follower track is a target. Tracks shorter than Th + Tp
    are skipped (counted in n_tracks_skipped); none long enough is an error.

    \b
    Example:
      ecotai predictor evaluate --data ../shared/data/ngsim_i80/pairs --th 5 --tp 5
      ecotai predictor evaluate --data ../shared/data/ngsim_i80/pairs --split test --json
      ecotai predictor evaluate --data ../shared/data/ngsim_i80/pairs --th 10 --tp 20 --variant human
    """
    from ecotai.predictor.base import make_predictor
    from ecotai.predictor.data import load_tracks, split_by_vehicle
    from ecotai.predictor.evaluate import evaluate_tracks

    if weights is None and variant == "human":
        from ecotai.predictor.gru import load_default_gru

        gru = load_default_gru(th, tp, variant="human")
    else:
        gru = make_predictor("gru", th, tp, weights=weights)
    tracks = load_tracks(data)
    if split == "test":
        cfg = gru.meta.get("train_config", {})
        _, tracks = split_by_vehicle(tracks, float(cfg.get("test_fraction", 0.3)), int(cfg.get("seed", 0)))
    res = evaluate_tracks(tracks, th, tp, gru=gru, stride_s=stride, where=str(data))
    if plots:
        from ecotai.cli.predictor_plots import plot_correlation, plot_examples

        plot_examples(res, Path(plots) / f"pred_vs_actual_th{th:g}_tp{tp:g}.png")
        plot_correlation(res, Path(plots) / f"correlation_th{th:g}_tp{tp:g}.png")
    if as_json:
        echo_json(res.to_dict())
        return
    click.echo(f"[Th, Tp] = [{th:g}, {tp:g}] s, {res.n_windows} windows from {res.n_tracks} tracks"
               + (f" ({res.n_tracks_skipped} shorter than Th + Tp skipped)" if res.n_tracks_skipped else ""))
    click.echo("RMSE [m/s] over the whole window and per second of the prediction horizon")
    secs = "".join(f"{f'{k + 1}s':>7}" for k in range(len(res.per_second["cv"])))
    click.echo(f"{'predictor':<10}{'all':>7} |{secs}")
    for name, label in (("gru", "GRU-ED"), ("cv", "CV"), ("ca", "CA")):
        per = "".join(f"{x:7.3f}" for x in res.per_second[name])
        click.echo(f"{label:<10}{res.rmse_mps[name]:7.3f} |{per}")
    click.echo(f"GRU-ED is {100 * res.improvement_over_cv():.1f} % below constant velocity")


@predictor.command("sensitivity")
@click.option("--data", multiple=True, metavar="DIR", help="Folder(s) of pair CSVs (default: NGSIM I-80 pairs).")
@click.option("--pairs", default="5:5,5:10,5:20,10:10,10:20,20:20", show_default=True,
              help="[Th, Tp] pairs as Th:Tp, comma-separated [s].")
@click.option("--epochs", type=int, default=15, show_default=True, help="Maximum epochs per model.")
@click.option("--windows-per-epoch", type=int, default=40000, show_default=True,
              help="Training windows per epoch at [5, 5]; longer windows get proportionally fewer "
                   "(same GRU steps, so every model trains in about the same time).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of split, weights and batches.")
@click.option("--threads", type=int, default=1, show_default=True, help="Torch CPU threads (1 is fastest on a shared machine).")
@click.option("--device", default="cpu", show_default=True, help="Torch device: cpu or cuda.")
@click.option("--out-dir", type=click.Path(file_okay=False), default="sensitivity", show_default=True,
              help="Folder for weights, sensitivity.csv and PNGs.")
@click.option("--json", "as_json", is_flag=True, help="Print the table as JSON.")
def sensitivity(data, pairs, epochs, windows_per_epoch, seed, threads, device, out_dir, as_json) -> None:
    """Train and score GRU-ED for each [Th, Tp] pair beside the paper's numbers and CV/CA.

    Each model trains on 70 % of the vehicles and is scored on the other 30 %.

    \b
    Example:
      nice ecotai predictor sensitivity --out-dir sensitivity/
      ecotai predictor sensitivity --pairs 5:5,5:10 --epochs 10 --json
    """
    import csv

    from ecotai.cli.predictor_plots import plot_correlation, plot_examples, plot_sensitivity
    from ecotai.predictor.data import load_tracks

    from ecotai.errors import EcotaiError

    try:
        wanted = [tuple(float(x) for x in p.split(":")) for p in pairs.split(",") if p.strip()]
        if not wanted or any(len(w) != 2 for w in wanted):
            raise ValueError
    except ValueError:
        raise EcotaiError(f"--pairs {pairs!r}: expected Th:Tp pairs like 5:5,5:10") from None
    dirs = _data_dirs(data)
    tracks = load_tracks(*dirs)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for th, tp in wanted:
        command = (f"ecotai predictor sensitivity --pairs {th:g}:{tp:g} --epochs {epochs} "
                   f"--windows-per-epoch {windows_per_epoch} --seed {seed}"
                   + "".join(f" --data {shlex.quote(str(d))}" for d in data))
        wpe = max(1000, round(windows_per_epoch * 10.0 / (th + tp)))
        pred, rep, res = _train_one(tracks, dirs, th, tp, epochs, 64, 0.2, seed, device, threads, command, wpe)
        pred.save(out / f"gru_th{th:g}_tp{tp:g}.pt")
        plot_examples(res, out / f"pred_vs_actual_th{th:g}_tp{tp:g}.png")
        plot_correlation(res, out / f"correlation_th{th:g}_tp{tp:g}.png")
        r = res.rmse_mps
        rows.append({"th_s": th, "tp_s": tp, "paper_gru_mps": PAPER_RMSE_MPS.get((int(th), int(tp))),
                     "gru_mps": r["gru"], "cv_mps": r["cv"], "ca_mps": r["ca"],
                     "gru_vs_cv_pct": -100 * res.improvement_over_cv(), "n_windows": res.n_windows,
                     "best_epoch": rep.best_epoch, "train_seconds": round(rep.seconds, 1)})
        if not as_json:
            click.echo(f"[{th:g}, {tp:g}] GRU-ED {r['gru']:.3f}  CV {r['cv']:.3f}  CA {r['ca']:.3f} m/s", err=True)
    with (out / "sensitivity.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    plot_sensitivity(rows, out / "sensitivity.png")
    if as_json:
        echo_json({"rows": rows, "out_dir": str(out)})
        return
    click.echo("RMSE of the predicted lead speed [m/s], held-out vehicles")
    click.echo(f"{'Th [s]':>6} {'Tp [s]':>6} | {'paper GRU-ED':>12} | {'GRU-ED':>7} {'CV':>7} {'CA':>7} | {'GRU vs CV':>9}")
    click.echo("-" * 66)
    for r in rows:
        paper = f"{r['paper_gru_mps']:.2f}" if r["paper_gru_mps"] is not None else "-"
        click.echo(f"{r['th_s']:>6g} {r['tp_s']:>6g} | {paper:>12} | {r['gru_mps']:7.3f} {r['cv_mps']:7.3f} "
                   f"{r['ca_mps']:7.3f} | {r['gru_vs_cv_pct']:+8.1f}%")
    click.echo(f"wrote {out / 'sensitivity.csv'}, weights and PNGs in {out}")


def _datagen_config(cls, hours, networks, seed):
    from ecotai.config import load_dataclass

    return load_dataclass(cls, {"hours": hours, "n_networks": networks, "seed": seed}, source="generate-data")


@predictor.command("generate-data")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), required=True, help="Folder for the pair CSVs.")
@click.option("--hours", type=float, default=6.0, show_default=True, help="Simulated driving to generate [h of tracks].")
@click.option("--networks", type=int, default=4, show_default=True, help="Number of random arterials.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of networks, drivers and demand.")
@click.option("--json", "as_json", is_flag=True, help="Print a summary as JSON.")
def generate_data(out_dir, hours, networks, seed, as_json) -> None:
    """Simulate human drivers (Krauss, IDM; varied parameters) on signalized arterials in SUMO.

    Writes pair CSVs in the NGSIM pairs format plus distance-to-signal columns,
    ready for `ecotai predictor train --data` and `evaluate --data`. The
    arterials are generated networks, not the route19 evaluation route.

    \b
    Example:
      nice ecotai predictor generate-data --out sumo_pairs --hours 6
      ecotai predictor evaluate --data sumo_pairs --th 5 --tp 5
    """
    from tqdm import tqdm

    from ecotai.sim.datagen import DatagenConfig, generate_pairs

    bar = tqdm(total=round(hours * 3600), desc="SUMO pairs", unit="s", file=sys.stderr, leave=False)

    def update(n_s: float) -> None:
        bar.update(round(n_s))

    try:
        summary = generate_pairs(Path(out_dir), _datagen_config(DatagenConfig, hours, networks, seed), progress=update)
    finally:
        bar.close()
    if as_json:
        echo_json(summary)
        return
    click.echo(f"wrote {summary['n_files']} pair files ({summary['hours']:.2f} h of tracks) to {out_dir}")
