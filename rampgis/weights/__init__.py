"""Model weights shipped with rampgis, pinned by hash, with their metadata.

A weights file ``<name>.pt`` is a plain ``torch.save`` of a model's state dict; beside it
``<name>.json`` says what it is and how it was made::

    {"kind": "detector", "sha256": "...", "config": {...constructor arguments...},
     "training": {"data": [...], "seed": 0, "steps": ...}, "metrics": {...},
     "rampgis_version": "...", "torch_version": "...", "created": "..."}

Loading checks the file's sha256 against its JSON and, for the files shipped in this
folder, against the hash pinned in :data:`SHIPPED` (so an edited JSON cannot vouch for an
edited file), and only then calls ``torch.load(weights_only=True)``: no pickled code runs.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import logging
import os
from pathlib import Path

from rampgis.errors import WeightsError

__all__ = [
    "KINDS",
    "SHIPPED",
    "load_weights",
    "read_metadata",
    "save_weights",
    "set_calibration",
    "sha256_file",
    "update_metadata",
    "shipped_path",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

KINDS: tuple[str, ...] = ("detector", "segmenter")
"""The model kinds rampgis knows."""

SHIPPED: dict[str, str] = {
    "detector": "f075bac034b7fb99783e2ce038aad6dbfcb58d56996a40b30df5fb1c1c671788",
    "segmenter": "1925bc39a61907253bb8bd68a78eadfa46124f2876eba9cde6efd743d514503a",
}
"""sha256 of each shipped ``rampgis/weights/<kind>.pt``; a file that differs is refused."""

_HERE = Path(__file__).resolve().parent


def sha256_file(path: str | os.PathLike) -> str:
    """Hex sha256 of a file, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def shipped_path(kind: str) -> Path:
    """Path of the shipped weights of *kind* (which may not exist)."""
    if kind not in KINDS:
        raise WeightsError(f"unknown model kind {kind!r}; expected one of {', '.join(KINDS)}")
    return _HERE / f"{kind}.pt"


def _meta_path(path: Path) -> Path:
    return path.with_suffix(".json")


def save_weights(
    state_dict: dict,
    path: str | os.PathLike,
    *,
    kind: str,
    config: dict,
    training: dict,
    metrics: dict,
) -> Path:
    """Write a state dict and its metadata JSON beside it.

    Parameters
    ----------
    state_dict
        ``model.state_dict()`` (tensors only, so it loads with ``weights_only=True``).
    path
        Output ``.pt`` path; the metadata goes to the same name with ``.json``.
    kind
        One of :data:`KINDS`.
    config
        JSON-serialisable constructor arguments of the model.
    training
        How it was trained (data, seed, steps, ...).
    metrics
        What it scored (loss, held-out metrics, ...).

    Returns
    -------
    Path
        The ``.pt`` path.
    """
    import torch

    from rampgis import __version__

    if kind not in KINDS:
        raise WeightsError(f"unknown model kind {kind!r}; expected one of {', '.join(KINDS)}")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.detach().cpu().contiguous() for k, v in state_dict.items()}
    torch.save(tensors, out)
    meta = {
        "kind": kind,
        "sha256": sha256_file(out),
        "size_bytes": out.stat().st_size,
        "config": config,
        "training": training,
        "metrics": metrics,
        "rampgis_version": __version__,
        "torch_version": torch.__version__,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    _meta_path(out).write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    log.info("wrote %s weights %s (sha256 %s)", kind, out, meta["sha256"][:12])
    return out


def read_metadata(path: str | os.PathLike) -> dict:
    """The metadata JSON of a weights file (no hash check)."""
    meta_path = _meta_path(Path(path))
    if not meta_path.is_file():
        raise WeightsError(f"{path}: no metadata file {meta_path.name} beside it")
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise WeightsError(f"{meta_path}: unreadable metadata ({exc})") from exc
    if not isinstance(meta, dict) or "sha256" not in meta or "kind" not in meta:
        raise WeightsError(f"{meta_path}: metadata lacks 'kind' or 'sha256'")
    return meta


def update_metadata(path: str | os.PathLike, changes: dict) -> Path:
    """Set top-level fields of a weights file's JSON metadata (``None`` removes one).

    ``kind`` and ``sha256`` cannot be changed: they describe the ``.pt`` file, which this
    never touches.
    """
    if {"kind", "sha256"} & set(changes):
        raise WeightsError(f"{path}: 'kind' and 'sha256' describe the .pt file; retrain instead")
    meta = read_metadata(path)
    for key, value in changes.items():
        if value is None:
            meta.pop(key, None)
        else:
            meta[key] = value
    meta_path = _meta_path(Path(path))
    tmp = meta_path.with_suffix(".json.tmp")
    try:
        tmp.write_text(json.dumps(meta, indent=1) + "\n")
        os.replace(tmp, meta_path)
    except OSError as exc:
        raise WeightsError(f"{meta_path}: cannot write ({exc})") from exc
    return meta_path


def set_calibration(path: str | os.PathLike, calibration: dict | None) -> Path:
    """Store (or, with ``None``, remove) a score calibration in a weights file's metadata.

    The ``.pt`` file and its sha256 are unchanged: a calibration maps the network's raw
    scores, it is not part of the network.
    """
    return update_metadata(path, {"calibration": None if calibration is None
                                  else dict(calibration)})


def _resolve(path_or_kind: str | os.PathLike, kind: str) -> tuple[Path, str | None]:
    if isinstance(path_or_kind, str) and path_or_kind in KINDS and not Path(path_or_kind).exists():
        if path_or_kind != kind:
            raise WeightsError(f"asked for {kind} weights but named {path_or_kind!r}")
        path = shipped_path(kind)
        pinned = SHIPPED.get(kind)
        if pinned is None or not path.is_file():
            raise WeightsError(
                f"no shipped {kind} weights in this install ({path}); train them with "
                f"`rampgis train {kind} --data DIR --out {kind}.pt` and pass --weights"
            )
        return path, pinned
    path = Path(path_or_kind)
    if path.resolve() == shipped_path(kind):
        return path, SHIPPED.get(kind)
    return path, None


def load_weights(
    path_or_kind: str | os.PathLike, *, kind: str, map_location: str = "cpu"
) -> tuple[dict, dict]:
    """Load a state dict after checking its kind and sha256.

    Parameters
    ----------
    path_or_kind
        A ``.pt`` path, or a kind name (``"detector"``, ``"segmenter"``) for the shipped file.
    kind
        The kind the caller expects.
    map_location
        Passed to :func:`torch.load`.

    Returns
    -------
    (state_dict, meta)

    Raises
    ------
    WeightsError
        Missing file or metadata, wrong kind, hash mismatch (altered or corrupt file), or a
        file ``torch.load(weights_only=True)`` refuses.
    """
    import torch

    path, pinned = _resolve(path_or_kind, kind)
    if not path.is_file():
        raise WeightsError(
            f"{path}: no such weights file; train one with `rampgis train {kind} ...`"
        )
    meta = read_metadata(path)
    if meta["kind"] != kind:
        raise WeightsError(f"{path}: holds {meta['kind']} weights, expected {kind}")
    digest = sha256_file(path)
    if digest != meta["sha256"] or (pinned is not None and digest != pinned):
        raise WeightsError(
            f"{path}: sha256 {digest[:12]}... does not match its "
            f"{'pinned hash' if pinned is not None and digest != pinned else 'metadata'}; "
            "the file was altered or is corrupt — reinstall rampgis or retrain it"
        )
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # torch raises several unrelated types for a bad file
        raise WeightsError(f"{path}: not a loadable weights file ({exc})") from exc
    if not isinstance(state, dict):
        raise WeightsError(f"{path}: expected a state dict, found {type(state).__name__}")
    return state, meta
