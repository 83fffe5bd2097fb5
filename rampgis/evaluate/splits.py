"""Fixed train / held-out split of the real labeled crops.

The 21 real crops are few, so every model and benchmark uses one split: the held-out
crops are every third of the sorted file stems, starting at the first. No model is
trained on them; numbers reported "on held-out real crops" are on these only.

Examples
--------
>>> train, held = real_split(["c.las", "a.las", "b.las", "d.las"])
>>> train, held
(['b', 'c'], ['a', 'd'])
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

__all__ = ["default_real_dir", "is_heldout", "real_split", "real_split_paths"]


def _stem(name: str | os.PathLike) -> str:
    return Path(name).stem


def real_split(names: Iterable[str | os.PathLike]) -> tuple[list[str], list[str]]:
    """``(train, heldout)`` stems of the given crop file names (or paths)."""
    stems = sorted({_stem(n) for n in names})
    held = stems[::3]
    train = [s for s in stems if s not in set(held)]
    return train, held


def real_split_paths(real_dir: str | os.PathLike) -> tuple[list[Path], list[Path]]:
    """``(train, heldout)`` paths of the LAS/LAZ crops in *real_dir* (sorted; none if absent)."""
    folder = Path(real_dir)
    paths = sorted(folder.glob("*.las")) + sorted(folder.glob("*.laz")) if folder.is_dir() else []
    train, held = (set(part) for part in real_split(paths))
    return [p for p in paths if p.stem in train], [p for p in paths if p.stem in held]


def is_heldout(name: str | os.PathLike, all_names: Iterable[str | os.PathLike]) -> bool:
    """Whether *name* is in the held-out part of the split of *all_names*."""
    return _stem(name) in real_split(all_names)[1]


def default_real_dir() -> Path:
    """Where the real labeled crops are looked for: ``$RAMPGIS_REAL_DATA`` if set, else
    ``shared/data/real_ramps`` beside the source checkout (which may not exist)."""
    env = os.environ.get("RAMPGIS_REAL_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real_ramps"
