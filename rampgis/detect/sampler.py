"""Training sources (pre-rendered, cached) and the random patch sampler over them.

Sources are three pools of :class:`~rampgis.detect.data.FineRaster`:

- ``tiles``: labeled synthetic tiles (scenes with several ramps);
- ``crops``: synthetic ramp crops (``crops/*.laz`` beside the tiles);
- ``real``: the real labeled crops of the TRAIN part of
  :func:`rampgis.evaluate.splits.real_split` (held-out crops are never loaded).

A sample is a scene patch (mostly centred near a ramp), sometimes with a crop pasted into
it, or an *island*: a crop, or a ramp-free piece of a scene, alone on an empty canvas, as a
crop given to the detector as a tile looks. Real and synthetic crops are pasted the same
way, so an island of points is no shortcut to "ramp".
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rampgis.detect.augment import (
    AugmentConfig,
    PatchSample,
    PatchSums,
    cut_patch,
    encode_patch,
    random_scan_pattern,
)
from rampgis.detect.augment import paste as paste_piece
from rampgis.detect.data import FineRaster, labeled_sources, load_fine, prerender_file
from rampgis.detect.targets import make_targets
from rampgis.evaluate.splits import real_split_paths

__all__ = ["PatchSampler", "SamplerConfig", "Sources", "load_sources"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


@dataclass
class Sources:
    """Pre-rendered training sources and the files they came from."""

    tiles: list[FineRaster] = field(default_factory=list)
    crops: list[FineRaster] = field(default_factory=list)
    real: list[FineRaster] = field(default_factory=list)
    files: dict[str, list[str]] = field(default_factory=dict)


def _cached(path: Path, cache_dir: Path | None, pixel_m: float) -> FineRaster:
    if cache_dir is None:
        return prerender_file(path, pixel_m=pixel_m)
    key = f"{path.parent.parent.name}_{path.parent.name}_{path.stem}_{round(pixel_m * 1000)}mm"
    target = cache_dir / f"{key}.npz"
    if target.exists() and target.stat().st_mtime >= path.stat().st_mtime:
        return load_fine(target)
    fine = prerender_file(path, pixel_m=pixel_m)
    fine.save(target)
    return fine


def load_sources(
    data_dirs,
    *,
    real_dir: str | os.PathLike | None = None,
    cache_dir: str | os.PathLike | None = None,
    pixel_m: float = 0.1,
    progress: bool = False,
) -> Sources:
    """Pre-render (or load from *cache_dir*) every training source.

    Parameters
    ----------
    data_dirs
        ``rampgis synth`` output folders, or folders of them.
    real_dir
        Folder of the real labeled crops (``*.las``); only the train split is used.
    cache_dir
        Where pre-rendered rasters are kept between runs (``None``: no cache).
    pixel_m
        Fine pixel edge, metres.
    """
    from tqdm.auto import tqdm

    cache = None
    if cache_dir is not None:
        cache = Path(cache_dir)
        cache.mkdir(parents=True, exist_ok=True)
    tiles = labeled_sources(data_dirs)
    crops = sorted({c for t in tiles for c in t.parent.glob("crops/*.laz")})
    real = real_split_paths(real_dir)[0] if real_dir is not None else []
    src = Sources(files={"tiles": [str(p) for p in tiles], "crops": [str(p) for p in crops],
                         "real": [str(p) for p in real]})
    jobs = [(pool, p) for pool in ("tiles", "crops", "real") for p in src.files[pool]]
    for pool, p in tqdm(jobs, desc="pre-render", unit="file", disable=not progress):
        getattr(src, pool).append(_cached(Path(p), cache, pixel_m))
    if not src.tiles and not src.crops and not src.real:
        from rampgis.errors import InputDataError

        raise InputDataError(f"no labeled tiles or crops found under {list(map(str, data_dirs))}")
    log.info("sources: %d tiles, %d crops, %d real", len(src.tiles), len(src.crops), len(src.real))
    return src


@dataclass(frozen=True)
class SamplerConfig:
    """Mixture of sample kinds (probabilities) and the patch geometry."""

    patch_px: int = 128
    pixel_m: float = 0.2
    p_island: float = 0.3
    p_paste: float = 0.3
    p_near_ramp: float = 0.7
    p_edge_cut: float = 0.2
    p_real: float = 0.55
    p_negative_island: float = 0.2
    island_m: tuple[float, float] = (4.0, 9.0)
    augment: AugmentConfig = field(default_factory=AugmentConfig)


def _ramp_centres(fine: FineRaster) -> list[tuple[float, float]]:
    out = []
    for k in range(1, fine.n_instances + 1):
        x, y = fine.instance_pixels(k)
        if len(x):
            out.append((float(x.mean()), float(y.mean())))
    return out


def _occupied_centre(fine: FineRaster) -> tuple[float, float]:
    r, c = np.nonzero(fine.count)
    return (fine.x0 + (c.mean() + 0.5) * fine.pixel_m, fine.y1 - (r.mean() + 0.5) * fine.pixel_m)


class PatchSampler:
    """Random training patches from :class:`Sources`.

    Parameters
    ----------
    sources
        The pools.
    config
        Mixture and geometry.
    seed
        Seed of the sampler's generator (the only randomness it uses).
    """

    def __init__(self, sources: Sources, config: SamplerConfig | None = None, *, seed: int = 0):
        self.src = sources
        self.cfg = config or SamplerConfig()
        self.rng = np.random.default_rng(seed)
        self._centres = [_ramp_centres(t) for t in sources.tiles]
        self._pieces = [(f, _occupied_centre(f)) for f in sources.crops + sources.real]
        self._n_real = len(sources.real)

    def _angle(self) -> tuple[float, bool]:
        return float(self.rng.uniform(0, 2 * np.pi)), bool(self.rng.integers(2))

    def _scene(self) -> PatchSums:
        cfg, rng = self.cfg, self.rng
        i = int(rng.integers(len(self.src.tiles)))
        fine = self.src.tiles[i]
        half = cfg.patch_px * cfg.pixel_m / 2
        ramp = None
        if self._centres[i] and rng.random() < cfg.p_near_ramp:
            ramp = self._centres[i][int(rng.integers(len(self._centres[i])))]
            cx = ramp[0] + rng.uniform(-0.8, 0.8) * half
            cy = ramp[1] + rng.uniform(-0.8, 0.8) * half
        else:
            h, w = fine.shape
            cx = fine.x0 + rng.uniform(0, w) * fine.pixel_m
            cy = fine.y1 - rng.uniform(0, h) * fine.pixel_m
        ang, flip = self._angle()
        cut = None
        if ramp is not None and rng.random() < cfg.p_edge_cut:
            # a data edge (tile border) through the ramp: only part of it is seen
            c, s = np.cos(ang), np.sin(ang)
            du, dv = ramp[0] - cx, ramp[1] - cy
            ru, rv = c * du + s * dv, -s * du + c * dv
            ru = -ru if flip else ru
            phi = rng.uniform(0, 2 * np.pi)
            nu, nv = np.cos(phi), np.sin(phi)
            cut = (nu, nv, nu * ru + nv * rv + rng.uniform(-2.0, 2.0))
        return cut_patch(fine, (cx, cy), ang, flip, patch_px=cfg.patch_px, pixel_m=cfg.pixel_m,
                         rng=rng, thin=self._thin(), halfplane=cut,
                         pattern=random_scan_pattern(rng, (cx, cy), cfg.augment))

    def _thin(self) -> float:
        lo, hi = self.cfg.augment.thin_range
        return float(np.exp(self.rng.uniform(np.log(lo), np.log(hi))))

    def _piece(self, target_uv: tuple[float, float]) -> PatchSums | None:
        """A crop (real with probability ``p_real``) placed with its centre at *target_uv*."""
        cfg, rng = self.cfg, self.rng
        if not self._pieces:
            return None
        n_syn = len(self._pieces) - self._n_real
        if self._n_real and (n_syn == 0 or rng.random() < cfg.p_real):
            fine, centre = self._pieces[n_syn + int(rng.integers(self._n_real))]
        else:
            fine, centre = self._pieces[int(rng.integers(n_syn))]
        return self._placed(fine, centre, target_uv)

    def _placed(self, fine, centre, target_uv, *, clip_m: float | None = None) -> PatchSums:
        cfg, rng = self.cfg, self.rng
        ang, flip = self._angle()
        qu, qv = target_uv
        if flip:
            qu = -qu
        c, s = np.cos(ang), np.sin(ang)
        # patch centre in source coordinates so that *centre* lands at target_uv
        cx = centre[0] - (c * qu - s * qv)
        cy = centre[1] - (s * qu + c * qv)
        ps = cut_patch(fine, (cx, cy), ang, flip, patch_px=cfg.patch_px, pixel_m=cfg.pixel_m,
                       rng=rng, thin=self._thin(),
                       pattern=random_scan_pattern(rng, (cx, cy), cfg.augment))
        if clip_m is not None:
            half = cfg.patch_px * cfg.pixel_m / 2
            r = clip_m / 2 / cfg.pixel_m
            c0 = (qu if not flip else -qu) + half
            cc, rr = c0 / cfg.pixel_m, (half - qv) / cfg.pixel_m
            ys, xs = np.ogrid[: cfg.patch_px, : cfg.patch_px]
            keep = (np.abs(xs + 0.5 - cc) <= r) & (np.abs(ys + 0.5 - rr) <= r)
            ps.count = ps.count * keep
            ps.t_sum = ps.t_sum * keep
            ps.h_sum = ps.h_sum * keep
        return ps

    def _negative_island(self, target_uv) -> PatchSums | None:
        """A ramp-free square of a scene, alone."""
        cfg, rng = self.cfg, self.rng
        if not self.src.tiles:
            return None
        size = rng.uniform(*cfg.island_m)
        for _ in range(10):
            fine = self.src.tiles[int(rng.integers(len(self.src.tiles)))]
            h, w = fine.shape
            cx = fine.x0 + rng.uniform(0.1, 0.9) * w * fine.pixel_m
            cy = fine.y1 - rng.uniform(0.1, 0.9) * h * fine.pixel_m
            ps = self._placed(fine, (cx, cy), target_uv, clip_m=size)
            cover = ps.count > 0
            if cover.sum() > 100 and not (ps.mask & cover).any() and not _boxes_hit(ps, cover):
                ps.boxes = np.zeros((0, 4))
                ps.mask[:] = False
                return ps
        return None

    def sample(self) -> PatchSample:
        """One random encoded patch."""
        cfg, rng = self.cfg, self.rng
        half = cfg.patch_px * cfg.pixel_m / 2
        margin = 0.6 * half
        uv = (float(rng.uniform(-margin, margin)), float(rng.uniform(-margin, margin)))
        ps: PatchSums | None = None
        if not self.src.tiles or rng.random() < cfg.p_island:
            if self.src.tiles and rng.random() < cfg.p_negative_island:
                ps = self._negative_island(uv)
            if ps is None:
                ps = self._piece(uv)
        if ps is None:
            ps = self._scene()
            if rng.random() < cfg.p_paste:
                piece = self._piece(uv)
                if piece is not None and not _boxes_hit(ps, piece.count > 0):
                    ps = paste_piece(ps, piece)
        return encode_patch(ps, rng, pixel_m=cfg.pixel_m, aug=cfg.augment)

    def batch(self, n: int, *, out_stride: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """``n`` samples as a float32 image batch in [0, 1] and stacked targets."""
        images, targets = [], []
        for _ in range(n):
            s = self.sample()
            images.append(s.image)
            targets.append(
                make_targets(s.mask, s.boxes, out_stride=out_stride, pixel_size_m=self.cfg.pixel_m)
            )
        x = np.stack(images).astype(np.float32) / 255.0
        return x, {k: np.stack([t[k] for t in targets]) for k in targets[0]}


def _boxes_hit(ps: PatchSums, cover: np.ndarray) -> bool:
    """Whether *cover* touches any of the patch's ramp boxes."""
    for b in ps.boxes:
        c0, r0 = max(int(b[0]), 0), max(int(b[1]), 0)
        c1, r1 = int(np.ceil(b[2])), int(np.ceil(b[3]))
        if cover[r0:r1, c0:c1].any():
            return True
    return False
