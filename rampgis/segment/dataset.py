"""Training samples for the segmenter: labeled crops, point augmentation, a rendered cache.

Sources (:class:`CropSource`, points in metres with a label per point):

- labeled synthetic crops ``<dir>/crops/*.laz`` written by ``rampgis synth`` (ray-traced);
- :func:`~rampgis.synth.crop.sample_ramp_crop` crops (analytic, cheap variety);
- the real labeled crops of the *train* part of
  :func:`~rampgis.evaluate.splits.real_split` (never the held-out ones).

Rendering a crop (:func:`~rampgis.segment.image.ramp_image`, ~0.1 s) costs more than a
training step of the small net, so :func:`build_cache` renders every source a fixed
number of times, each time with fresh *point* augmentations (:func:`augment_points`),
into ``uint8`` arrays; training then adds the cheap *image* augmentations
(:func:`augment_batch`: the eight flips / quarter turns, flips swapping the left and
right flare channels).

>>> src = CropSource("toy", np.c_[np.arange(4.0), np.zeros(4), np.zeros(4)],
...                  np.ones(4, np.uint16), np.array([122, 123, 2, 2], np.uint8))
>>> xyz, inten, lab = augment_points(src, np.random.default_rng(0), rotate=False,
...                                  flip_p=1.0, keep=(1.0, 1.0), occluders=0)
>>> lab.tolist(), xyz[:, 0].tolist()
([123, 122, 2, 2], [-0.0, -1.0, -2.0, -3.0])
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rampgis.errors import InputDataError
from rampgis.ramp import RAMP_CODES, Component
from rampgis.segment.image import label_mask, ramp_image, reduce_image, reduce_labels

__all__ = [
    "CropSource",
    "load_crop",
    "synth_crop_paths",
    "analytic_sources",
    "swap_flares",
    "augment_points",
    "render_sample",
    "build_cache",
    "augment_batch",
    "crop_usable",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Class index (0 background, 1..6 = 120..125) of the left and right flares.
_LEFT_IDX = RAMP_CODES.index(Component.LEFT_FLARE) + 1
_RIGHT_IDX = RAMP_CODES.index(Component.RIGHT_FLARE) + 1
#: Fewest ramp-labeled points for a crop to be used.
MIN_RAMP_POINTS = 50


@dataclass(frozen=True)
class CropSource:
    """One labeled crop: ``xyz_m`` (n, 3) metres, ``intensity`` (n,) or None, ``labels``."""

    name: str
    xyz_m: np.ndarray
    intensity: np.ndarray | None
    labels: np.ndarray


def load_crop(path: str | os.PathLike) -> CropSource:
    """Read a labeled crop (LAS/LAZ) as a :class:`CropSource` (centred at its mean xy)."""
    from rampgis.io import read_tile

    tile = read_tile(path)
    xyz = tile.xyz_m - np.r_[tile.xyz_m[:, :2].mean(axis=0), 0.0]
    return CropSource(Path(path).stem, xyz, tile.intensity, tile.classification.copy())


def synth_crop_paths(dirs: Iterable[str | os.PathLike]) -> list[Path]:
    """Sorted ``crops/*.laz`` of the given ``rampgis synth`` output folders."""
    out: list[Path] = []
    for d in dirs:
        out.extend(sorted(Path(d).glob("crops/*.laz")))
    return out


def analytic_sources(n: int, *, seed: int,
                     density_range: tuple[float, float] = (300.0, 2000.0)) -> list[CropSource]:
    """*n* crops from :func:`~rampgis.synth.crop.sample_ramp_crop`, density drawn per crop."""
    from rampgis.synth.crop import sample_ramp_crop

    rng = np.random.default_rng([seed, 7])
    out = []
    for i in range(n):
        crop, _ = sample_ramp_crop(seed=int(rng.integers(2**31)),
                                   density_pts_m2=float(rng.uniform(*density_range)))
        xyz = crop.xyz_m - np.r_[crop.xyz_m[:, :2].mean(axis=0), 0.0]
        out.append(CropSource(f"analytic-{i}", xyz, crop.tile.intensity, crop.labels.copy()))
    return out


def swap_flares(labels: np.ndarray) -> np.ndarray:
    """Component codes with left (122) and right (123) flares exchanged.

    >>> swap_flares(np.array([122, 123, 120, 2], np.uint8)).tolist()
    [123, 122, 120, 2]
    """
    lab = np.asarray(labels).copy()
    left = lab == Component.LEFT_FLARE
    lab[lab == Component.RIGHT_FLARE] = Component.LEFT_FLARE
    lab[left] = Component.RIGHT_FLARE
    return lab


def augment_points(
    src: CropSource,
    rng: np.random.Generator,
    *,
    rotate: bool = True,
    flip_p: float = 0.5,
    keep: tuple[float, float] = (0.2, 1.0),
    occluders: int = 2,
    gamma: tuple[float, float] = (0.6, 1.6),
    gain: tuple[float, float] = (0.6, 1.4),
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """One random variant of a crop: ``(xyz_m, intensity, labels)``.

    Rotation by any angle about the crop centre; a mirror (x -> -x) with probability
    *flip_p*, swapping left/right flare labels; random subsampling keeping a fraction
    drawn from *keep*; up to *occluders* holes (a disc or box, 0.2-0.9 m, placed on a
    random point) with every point inside dropped; intensity ``gain * I^gamma`` on the
    0..1 scale of 16-bit intensity plus 5 % per-point noise.
    """
    xyz = src.xyz_m.copy()
    lab = src.labels.copy()
    inten = None if src.intensity is None else src.intensity.astype(np.float64) / 65535.0
    if rotate:
        a = rng.uniform(0, 2 * np.pi)
        c, s = np.cos(a), np.sin(a)
        xyz[:, :2] = xyz[:, :2] @ np.array([[c, s], [-s, c]])
    if rng.random() < flip_p:
        xyz[:, 0] = -xyz[:, 0]
        lab = swap_flares(lab)
    mask = rng.random(len(xyz)) < rng.uniform(*keep)
    for _ in range(int(rng.integers(0, occluders + 1))):
        centre = xyz[rng.integers(len(xyz)), :2]
        size = rng.uniform(0.2, 0.9)
        d = xyz[:, :2] - centre
        inside = ((d**2).sum(axis=1) < size**2 if rng.random() < 0.5
                  else (np.abs(d) < size).all(axis=1))
        mask &= ~inside
    if mask.sum() < 100:
        mask[:] = True
    xyz, lab = xyz[mask], lab[mask]
    if inten is not None:
        inten = inten[mask]
        inten = rng.uniform(*gain) * inten ** rng.uniform(*gamma)
        inten = inten * (1.0 + rng.normal(0.0, 0.05, len(inten)))
        inten = np.clip(np.rint(inten * 65535.0), 0, 65535).astype(np.uint16)
    return xyz, inten, lab


def render_sample(xyz_m: np.ndarray, intensity: np.ndarray | None, labels: np.ndarray,
                  net_px: int) -> tuple[np.ndarray, np.ndarray]:
    """Rendered ``(image (3, px, px) uint8, target (px, px) uint8 class index)``."""
    img = ramp_image(xyz_m, intensity)
    target = reduce_labels(label_mask(img, xyz_m, labels), net_px)
    chans = reduce_image(img.channels, net_px)
    return np.rint(chans * 255).astype(np.uint8), target


def build_cache(
    sources: Sequence[CropSource],
    repeats: Sequence[int],
    *,
    seed: int,
    net_px: int = 128,
    progress: bool = False,
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Render each source ``repeats[i]`` times with fresh point augmentations.

    Reproducible: variant ``k`` of source ``i`` uses ``default_rng([seed, i, k])``.

    Returns
    -------
    (images, targets, names)
        ``(M, 3, px, px)`` and ``(M, px, px)`` uint8, and the source name of each sample.
    """
    if len(sources) != len(repeats):
        raise ValueError("give one repeat count per source")
    total = int(sum(repeats))
    if total == 0:
        raise InputDataError("no training samples: every source has 0 repeats")
    images = np.zeros((total, 3, net_px, net_px), np.uint8)
    targets = np.zeros((total, net_px, net_px), np.uint8)
    names: list[str] = []
    from tqdm.auto import tqdm

    bar = tqdm(total=total, desc="rendering", disable=not progress, mininterval=5)
    j = 0
    for i, (src, rep) in enumerate(zip(sources, repeats, strict=True)):
        for k in range(int(rep)):
            rng = np.random.default_rng([seed, i, k])
            xyz, inten, lab = augment_points(src, rng)
            images[j], targets[j] = render_sample(xyz, inten, lab, net_px)
            names.append(src.name)
            j += 1
            bar.update()
    bar.close()
    return images, targets, names


def augment_batch(images: np.ndarray, targets: np.ndarray,
                  rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random flip / quarter turn per sample (a flip swaps the flare classes).

    Parameters
    ----------
    images : (N, C, H, W)
    targets : (N, H, W) class index
    """
    out_i = np.empty_like(images)
    out_t = np.empty_like(targets)
    for n in range(len(images)):
        img, tgt = images[n], targets[n]
        k = int(rng.integers(4))
        img, tgt = np.rot90(img, k, axes=(1, 2)), np.rot90(tgt, k)
        if rng.random() < 0.5:
            img, tgt = img[:, :, ::-1], tgt[:, ::-1]
            swapped = tgt.copy()
            swapped[tgt == _LEFT_IDX] = _RIGHT_IDX
            swapped[tgt == _RIGHT_IDX] = _LEFT_IDX
            tgt = swapped
        out_i[n], out_t[n] = img, tgt
    return out_i, out_t


def crop_usable(src: CropSource) -> bool:
    """Whether a crop has enough ramp-labeled points to train on."""
    return int(np.isin(src.labels, RAMP_CODES).sum()) >= MIN_RAMP_POINTS
