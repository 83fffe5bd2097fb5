"""Train the component segmenter from scratch (CPU, minutes) and save its weights.

Recipe (:func:`train_segmenter`): render a cache of augmented samples
(:func:`~rampgis.segment.dataset.build_cache`) from the labeled synthetic crops, extra
analytic crops and the real *train* crops (oversampled); then Adam on the paper's
Dice + BCE loss (:func:`~rampgis.segment.loss.dice_bce_loss`) over random
flip / quarter-turn batches from the cache, a linear warm-up then cosine decay of the
learning rate, checkpoints every *checkpoint_every* steps, and finally the weights with
:func:`rampgis.weights.save_weights` and a metrics JSON
(``<out>.metrics.json``: loss curve, timing, optional held-out Dice).

The defaults are the recipe of the shipped weights: 120 ray-traced synthetic crops
(seeds 101-122) x 5 renderings, the 14 real train crops x 50, 150 analytic crops x 1
(1450 samples, ~5 min to render), then 4800 steps of batch 8 at 128 x 128 (~19 min on
one core): under 25 min in all.

Everything is drawn from generators seeded by *seed* (and ``torch.manual_seed``), in
a fixed order, so a run is reproducible on the same machine and library versions.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from rampgis.errors import InputDataError
from rampgis.evaluate.splits import real_split_paths
from rampgis.segment.dataset import (
    analytic_sources,
    augment_batch,
    build_cache,
    crop_usable,
    load_crop,
    synth_crop_paths,
)
from rampgis.segment.loss import dice_bce_loss
from rampgis.segment.model import DEFAULT_CONFIG, build_segmenter

__all__ = ["train_segmenter", "targets_to_masks"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


def targets_to_masks(targets: np.ndarray, n_codes: int = 6) -> torch.Tensor:
    """Class-index maps ``(N, H, W)`` -> binary float masks ``(N, n_codes, H, W)``.

    >>> targets_to_masks(np.array([[[0, 1], [6, 1]]]))[0, 0].tolist()
    [[0.0, 1.0], [0.0, 1.0]]
    """
    t = torch.from_numpy(np.ascontiguousarray(targets)).long()
    idx = torch.arange(1, n_codes + 1).view(1, -1, 1, 1)
    return (t[:, None] == idx).float()


def _lr_at(step: int, steps: int, lr: float, warmup: int) -> float:
    if step < warmup:
        return lr * (step + 1) / warmup
    frac = (step - warmup) / max(1, steps - warmup)
    return lr * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * frac)))


def _sources(synth_dirs, real_dir, n_analytic, synth_repeats, real_repeats, seed):
    sources, repeats, data = [], [], {}
    synth = [load_crop(p) for p in synth_crop_paths(synth_dirs)]
    synth = [s for s in synth if crop_usable(s)]
    sources += synth
    repeats += [synth_repeats] * len(synth)
    data["synthetic_crops"] = len(synth)
    if real_dir is not None:
        real = [load_crop(p) for p in real_split_paths(real_dir)[0]]
        sources += real
        repeats += [real_repeats] * len(real)
        data["real_train_crops"] = sorted(s.name for s in real)
    if n_analytic:
        sources += analytic_sources(n_analytic, seed=seed)
        repeats += [1] * n_analytic
        data["analytic_crops"] = n_analytic
    return sources, repeats, data


def train_segmenter(
    *,
    synth_dirs: Sequence[str | os.PathLike],
    real_dir: str | os.PathLike | None,
    out_path: str | os.PathLike,
    seed: int = 0,
    steps: int = 4800,
    batch_size: int = 8,
    lr: float = 2e-3,
    weight_decay: float = 1e-4,
    n_analytic: int = 150,
    synth_repeats: int = 5,
    real_repeats: int = 50,
    config: dict | None = None,
    checkpoint_every: int = 500,
    log_every: int = 50,
    eval_paths: dict[str, Sequence[str | os.PathLike]] | None = None,
    threads: int | None = 1,
    progress: bool = True,
) -> dict:
    """Train a :class:`~rampgis.segment.model.RampSegmenter` and save it.

    Parameters
    ----------
    synth_dirs
        ``rampgis synth`` output folders; their ``crops/*.laz`` are used.
    real_dir
        Folder of real labeled crops (only the train part of the fixed split is read),
        or ``None``.
    out_path
        Weights ``.pt``; ``.json`` (metadata), ``.metrics.json`` and ``.ckpt`` go beside.
    seed, steps, batch_size, lr, weight_decay
        Optimisation (Adam, warm-up + cosine learning rate).
    n_analytic
        Extra crops from :func:`~rampgis.synth.crop.sample_ramp_crop` (300-2000 pts/m2).
    synth_repeats, real_repeats
        Augmented renderings per synthetic / real crop in the cache.
    config
        Model constructor arguments (defaults: :data:`~rampgis.segment.model.DEFAULT_CONFIG`).
    checkpoint_every
        Steps between checkpoints (model + optimiser + step) in ``<out>.ckpt``.
    log_every
        Steps averaged into each point of the loss curve.
    eval_paths
        ``{"name": [crop paths]}`` scored at the end (Dice per point and pixel).
    threads
        ``torch.set_num_threads`` (``None``: leave it).
    progress
        Show tqdm progress bars.

    Returns
    -------
    dict
        The metrics also written to ``<out>.metrics.json``.
    """
    from tqdm.auto import tqdm

    from rampgis.weights import save_weights

    if steps < 1 or batch_size < 1:
        raise InputDataError("steps and batch_size must be positive")
    if threads is not None:
        torch.set_num_threads(int(threads))
    torch.manual_seed(seed)
    out = Path(out_path)
    cfg = {**DEFAULT_CONFIG, **(config or {})}
    t_start = time.perf_counter()
    sources, repeats, data = _sources(synth_dirs, real_dir, n_analytic, synth_repeats,
                                      real_repeats, seed)
    if not sources:
        raise InputDataError("no labeled crops found in the given folders")
    images, targets, _ = build_cache(sources, repeats, seed=seed, net_px=cfg["input_px"],
                                     progress=progress)
    t_cache = time.perf_counter() - t_start
    log.info("rendered %d samples from %d crops in %.0f s", len(images), len(sources), t_cache)

    model = build_segmenter(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=weight_decay)
    rng = np.random.default_rng([seed, 1])
    order = rng.permutation(len(images))
    pos = 0
    curve, window = [], []
    ckpt = out.with_suffix(".ckpt")
    out.parent.mkdir(parents=True, exist_ok=True)
    model.train()
    bar = tqdm(range(steps), desc="training", disable=not progress, mininterval=10)
    for step in bar:
        if pos + batch_size > len(order):
            order, pos = rng.permutation(len(images)), 0
        idx = np.sort(order[pos:pos + batch_size])
        pos += batch_size
        xb, tb = augment_batch(images[idx], targets[idx], rng)
        x = torch.from_numpy(xb.astype(np.float32) / 255.0)
        y = targets_to_masks(tb, len(cfg["codes"]))
        for g in opt.param_groups:
            g["lr"] = _lr_at(step, steps, lr, warmup=min(200, steps // 10 + 1))
        loss = dice_bce_loss(model(x), y)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        window.append(float(loss.detach()))
        if (step + 1) % log_every == 0 or step + 1 == steps:
            curve.append([step + 1, float(np.mean(window))])
            bar.set_postfix(loss=f"{curve[-1][1]:.4f}")
            window = []
        if checkpoint_every and (step + 1) % checkpoint_every == 0:
            torch.save({"model": model.state_dict(), "optimizer": opt.state_dict(),
                        "step": step + 1, "config": cfg}, ckpt)
    model.eval()
    torch.save({"model": model.state_dict(), "optimizer": opt.state_dict(), "step": steps,
                "config": cfg}, ckpt)
    t_train = time.perf_counter() - t_start - t_cache
    metrics: dict = {
        "final_loss": curve[-1][1],
        "first_loss": curve[0][1],
        "loss_curve": curve,
        "cache_seconds": round(t_cache, 1),
        "train_seconds": round(t_train, 1),
        "seconds_per_step": round(t_train / steps, 4),
        "n_samples": int(len(images)),
    }
    if eval_paths:
        from rampgis.segment.evaluate import evaluate_crops, summarize

        for name, paths in eval_paths.items():
            if paths:
                metrics[name] = summarize(evaluate_crops(model, list(paths)))
    training = {"data": data, "seed": seed, "steps": steps, "batch_size": batch_size,
                "lr": lr, "weight_decay": weight_decay, "synth_repeats": synth_repeats,
                "real_repeats": real_repeats, "optimizer": "Adam, warm-up + cosine",
                "loss": "squared Dice + BCE, equal weights", "threads": threads,
                "synth_dirs": [str(d) for d in synth_dirs],
                "real_dir": None if real_dir is None else str(real_dir)}
    save_weights(model.state_dict(), out, kind="segmenter", config=cfg, training=training,
                 metrics=metrics)
    out.with_suffix(".metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    if ckpt.exists():
        ckpt.unlink()
    return metrics
