"""Training the ramp detector from scratch on pre-rendered labeled tiles and crops.

:func:`train_detector` is reproducible from its seed (single-threaded torch, one numpy
generator for the data), shows a tqdm bar, writes a checkpoint every
``checkpoint_every`` steps, a metrics JSON beside the weights, and the final weights with
:func:`rampgis.weights.save_weights` (kind ``"detector"``).
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from rampgis.detect.loss import detection_loss
from rampgis.detect.model import DEFAULT_CONFIG, build_model
from rampgis.detect.sampler import PatchSampler, SamplerConfig, Sources, load_sources
from rampgis.weights import save_weights

__all__ = ["train_detector", "train_on_sources"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


def _lr_at(step: int, steps: int, lr: float, warmup: int) -> float:
    if step < warmup:
        return lr * (step + 1) / warmup
    t = (step - warmup) / max(steps - warmup, 1)
    return 0.02 * lr + 0.98 * lr * 0.5 * (1 + math.cos(math.pi * t))


def train_on_sources(
    sources: Sources,
    *,
    out_path: str | os.PathLike,
    seed: int = 0,
    steps: int = 2000,
    batch_size: int = 16,
    lr: float = 2e-3,
    weight_decay: float = 1e-4,
    config: dict | None = None,
    sampler: SamplerConfig | None = None,
    checkpoint_every: int = 200,
    progress: bool = True,
    training_info: dict | None = None,
) -> dict:
    """Train on already loaded :class:`~rampgis.detect.sampler.Sources`.

    See :func:`train_detector` for the parameters; returns the metrics dict.
    """
    from tqdm.auto import tqdm

    torch.manual_seed(seed)
    cfg = dict(DEFAULT_CONFIG if config is None else config)
    samp_cfg = sampler or SamplerConfig()
    samp_cfg = replace(samp_cfg, patch_px=int(cfg["patch_px"]), pixel_m=float(cfg["pixel_size_m"]))
    model = build_model(cfg)
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=weight_decay)
    data = PatchSampler(sources, samp_cfg, seed=seed)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    ckpt = out_path.with_suffix(".ckpt.pt")
    history: list[dict] = []
    recent: list[dict] = []
    t0 = time.perf_counter()
    data_s = 0.0
    warmup = max(1, min(50, steps // 10))
    bar = tqdm(range(steps), desc="train detector", unit="step", disable=not progress)
    for step in bar:
        for g in opt.param_groups:
            g["lr"] = _lr_at(step, steps, lr, warmup)
        td = time.perf_counter()
        x, tgt = data.batch(batch_size, out_stride=model.out_stride)
        data_s += time.perf_counter() - td
        out = model(torch.from_numpy(x))
        loss, parts = detection_loss(out, {k: torch.from_numpy(v) for k, v in tgt.items()})
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        parts["total"] = float(loss.detach())
        recent.append(parts)
        if (step + 1) % 10 == 0 or step + 1 == steps:
            mean = {k: float(np.mean([r[k] for r in recent])) for k in parts}
            history.append({"step": step + 1, **mean})
            recent = []
            bar.set_postfix(loss=f"{mean['total']:.3f}")
        if checkpoint_every and (step + 1) % checkpoint_every == 0 and step + 1 < steps:
            torch.save({"model": model.state_dict(), "step": step + 1, "config": cfg}, ckpt)
    wall = time.perf_counter() - t0
    model.eval()
    tail = history[-5:] if history else []
    metrics = {
        "final_loss": {k: float(np.mean([h[k] for h in tail])) for k in tail[0] if k != "step"}
        if tail
        else {},
        "first_loss": {k: v for k, v in history[0].items() if k != "step"} if history else {},
        "wall_s": round(wall, 1),
        "data_s": round(data_s, 1),
        "samples": steps * batch_size,
    }
    training = {
        "seed": int(seed),
        "steps": int(steps),
        "batch_size": int(batch_size),
        "lr": float(lr),
        "weight_decay": float(weight_decay),
        "optimizer": "AdamW, linear warm-up then cosine decay",
        "sampler": asdict(samp_cfg),
        "torch_threads": torch.get_num_threads(),
        **(training_info or {}),
    }
    save_weights(model.state_dict(), out_path, kind="detector", config=cfg, training=training,
                 metrics=metrics)
    hist_path = out_path.with_name(out_path.stem + ".metrics.json")
    hist_path.write_text(json.dumps({"metrics": metrics, "history": history}, indent=1) + "\n")
    if ckpt.exists():
        ckpt.unlink()
    log.info("trained %d steps in %.0f s -> %s", steps, wall, out_path)
    return metrics


def train_detector(
    *,
    data_dirs,
    real_dir: str | os.PathLike | None = None,
    out_path: str | os.PathLike,
    seed: int = 0,
    steps: int = 2000,
    batch_size: int = 16,
    lr: float = 2e-3,
    weight_decay: float = 1e-4,
    config: dict | None = None,
    sampler: SamplerConfig | None = None,
    cache_dir: str | os.PathLike | None = None,
    fine_pixel_m: float = 0.1,
    checkpoint_every: int = 200,
    progress: bool = True,
) -> dict:
    """Train the detector from scratch and save its weights.

    Parameters
    ----------
    data_dirs
        ``rampgis synth`` output folders (or folders of them) with labeled ``tile_*.laz``,
        ``truth.gpkg`` and ``crops/``.
    real_dir
        Folder of the real labeled crops; only the train split of
        :func:`rampgis.evaluate.splits.real_split` is read.
    out_path
        Weights file (``.pt``); its ``.json`` metadata and ``.metrics.json`` history go
        beside it, a checkpoint ``.ckpt.pt`` while training.
    seed
        Seeds the data sampler and torch: the same seed and data give the same weights.
    steps, batch_size, lr, weight_decay
        Optimisation (AdamW, warm-up then cosine decay of *lr*).
    config
        Network constructor arguments (default :data:`~rampgis.detect.model.DEFAULT_CONFIG`).
    sampler
        Mixture of sample kinds and augmentation ranges.
    cache_dir
        Keeps the pre-rendered sources between runs.
    fine_pixel_m
        Pixel of the pre-rendered sources, metres.
    checkpoint_every
        Steps between checkpoints (0: none).
    progress
        Show tqdm bars.

    Returns
    -------
    dict
        Training metrics (first/final loss parts, wall time, samples).
    """
    sources = load_sources(
        data_dirs, real_dir=real_dir, cache_dir=cache_dir, pixel_m=fine_pixel_m,
        progress=progress,
    )
    info = {
        "data": {k: [str(Path(p)) for p in v] for k, v in sources.files.items()},
        "fine_pixel_m": fine_pixel_m,
    }
    return train_on_sources(
        sources,
        out_path=out_path,
        seed=seed,
        steps=steps,
        batch_size=batch_size,
        lr=lr,
        weight_decay=weight_decay,
        config=config,
        sampler=sampler,
        checkpoint_every=checkpoint_every,
        progress=progress,
        training_info=info,
    )
