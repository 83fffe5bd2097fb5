"""``rampgis train detector|segmenter``: train a model from scratch, reproducibly."""

from __future__ import annotations

import json
import os
from pathlib import Path

import typer

from rampgis.errors import InputDataError, RampgisError

__all__ = ["detector", "register", "segmenter", "train_app"]

train_app = typer.Typer(
    help=(
        "Train the ramp detector or the component segmenter from scratch on `rampgis synth` "
        "folders (and, optionally, the train split of the real labeled crops). The same "
        "--seed and data give the same weights. Writes WEIGHTS.pt, WEIGHTS.json (sha256, "
        "data, seed, steps, metrics) and WEIGHTS.metrics.json; a checkpoint is kept while "
        "training.\n\nExample: rampgis train detector --data data/train --out detector.pt"
    ),
    no_args_is_help=True,
)

_DATA = typer.Option(
    ...,
    "--data",
    "-d",
    help="A `rampgis synth` output folder, or a folder of them (repeatable).",
)
_REAL = typer.Option(
    None,
    "--real",
    help=(
        "Folder of real labeled crops (LAS with codes 120-125); only the fixed train split is "
        "read (rampgis.evaluate.splits). Default: $RAMPGIS_REAL_DATA if set."
    ),
)
_OUT = typer.Option(..., "--out", "-o", help="Weights file to write (.pt).")
_SEED = typer.Option(0, "--seed", "-s", help="Seed of data sampling, augmentation and init.")
_THREADS = typer.Option(None, "--threads", help="torch threads (default: torch's choice).")
_PROGRESS = typer.Option(True, "--progress/--no-progress", help="Show progress bars.")


def _synth_dirs(data: list[Path]) -> list[Path]:
    """The `rampgis synth` folders named by --data (a folder itself, or its children)."""
    found: list[Path] = []
    for d in data:
        if not d.is_dir():
            raise InputDataError(f"--data {d}: not a folder")
        if (d / "truth.gpkg").is_file() or (d / "crops").is_dir():
            found.append(d)
            continue
        kids = sorted(k for k in d.iterdir() if k.is_dir() and (k / "truth.gpkg").is_file())
        if not kids:
            raise InputDataError(
                f"--data {d}: no `rampgis synth` output (truth.gpkg) in it or its sub-folders; "
                "make some with `rampgis synth DIR --tiles 2 --seed N`"
            )
        found += kids
    return found


def _real(real: Path | None) -> Path | None:
    if real is None and os.environ.get("RAMPGIS_REAL_DATA"):
        real = Path(os.environ["RAMPGIS_REAL_DATA"])
    if real is not None and not real.is_dir():
        raise InputDataError(f"--real {real}: not a folder")
    return real


def _set_threads(threads: int | None) -> None:
    if threads is not None:
        import torch

        torch.set_num_threads(max(1, int(threads)))


def _train(run, out: Path) -> None:
    """Run a training closure; a library error becomes one line and exit code 2."""
    try:
        metrics = run()
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(2) from None
    _report(out, metrics)


def _report(out: Path, metrics: dict) -> None:
    typer.echo(f"wrote {out} and {out.with_suffix('.json').name}")
    keep = {k: v for k, v in metrics.items() if isinstance(v, int | float | str)}
    typer.echo(json.dumps(keep, indent=2, sort_keys=True))


@train_app.command("detector")
def detector(
    data: list[Path] = _DATA,
    out: Path = _OUT,
    real: Path | None = _REAL,
    seed: int = _SEED,
    steps: int = typer.Option(1500, "--steps", help="Optimiser steps."),
    batch_size: int = typer.Option(16, "--batch-size", help="Patches per step."),
    lr: float = typer.Option(2e-3, "--lr", help="Peak learning rate (AdamW, cosine decay)."),
    cache_dir: Path | None = typer.Option(
        None, "--cache-dir", help="Keep the pre-rendered training rasters here between runs."
    ),
    threads: int | None = _THREADS,
    progress: bool = _PROGRESS,
) -> None:
    """Train the ramp detector on BEV patches of labeled synthetic tiles."""
    from rampgis.detect.train import train_detector

    def run() -> dict:
        _set_threads(threads)
        return train_detector(
            data_dirs=_synth_dirs(data), real_dir=_real(real), out_path=out, seed=seed,
            steps=steps, batch_size=batch_size, lr=lr, cache_dir=cache_dir, progress=progress,
        )

    _train(run, out)


@train_app.command("segmenter")
def segmenter(
    data: list[Path] = _DATA,
    out: Path = _OUT,
    real: Path | None = _REAL,
    seed: int = _SEED,
    steps: int = typer.Option(4800, "--steps", help="Optimiser steps."),
    batch_size: int = typer.Option(8, "--batch-size", help="Ramp images per step."),
    lr: float = typer.Option(2e-3, "--lr", help="Peak learning rate (Adam, cosine decay)."),
    n_analytic: int = typer.Option(
        150, "--n-analytic", help="Extra sampled (not ray-traced) synthetic crops."
    ),
    synth_repeats: int = typer.Option(
        5, "--synth-repeats", help="Augmented renderings of each ray-traced synthetic crop."
    ),
    real_repeats: int = typer.Option(
        50, "--real-repeats", help="Augmented renderings of each real train-split crop."
    ),
    threads: int | None = _THREADS,
    progress: bool = _PROGRESS,
) -> None:
    """Train the component segmenter on labeled ramp crops."""
    from rampgis.segment.train import train_segmenter

    def run() -> dict:
        return train_segmenter(
            synth_dirs=_synth_dirs(data), real_dir=_real(real), out_path=out, seed=seed,
            steps=steps, batch_size=batch_size, lr=lr, n_analytic=n_analytic,
            synth_repeats=synth_repeats, real_repeats=real_repeats, threads=threads,
            progress=progress,
        )

    _train(run, out)


def register(app: typer.Typer) -> None:
    """Add the ``train`` command group to *app*."""
    app.add_typer(train_app, name="train")
