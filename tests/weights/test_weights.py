"""Weights files: hash-checked, kind-checked, loaded without running pickled code."""

from __future__ import annotations

import json

import pytest
import torch

import rampgis.weights as w
from rampgis.errors import WeightsError


@pytest.fixture
def saved(tmp_path):
    model = torch.nn.Sequential(torch.nn.Conv2d(2, 4, 3), torch.nn.ReLU(), torch.nn.Conv2d(4, 1, 1))
    torch.manual_seed(0)
    path = w.save_weights(
        model.state_dict(),
        tmp_path / "det.pt",
        kind="detector",
        config={"in_channels": 2},
        training={"seed": 0, "steps": 1},
        metrics={"loss": 1.0},
    )
    return model, path


def test_round_trip_keeps_tensors_and_metadata(saved):
    model, path = saved
    state, meta = w.load_weights(path, kind="detector")
    assert meta["kind"] == "detector" and meta["config"] == {"in_channels": 2}
    assert meta["sha256"] == w.sha256_file(path)
    for k, v in model.state_dict().items():
        assert torch.equal(state[k], v)


def test_tampered_file_is_refused(saved):
    _, path = saved
    data = bytearray(path.read_bytes())
    data[-20] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(WeightsError, match="altered or is corrupt"):
        w.load_weights(path, kind="detector")


def test_wrong_kind_and_missing_metadata(saved, tmp_path):
    _, path = saved
    with pytest.raises(WeightsError, match="expected segmenter"):
        w.load_weights(path, kind="segmenter")
    path.with_suffix(".json").unlink()
    with pytest.raises(WeightsError, match="no metadata"):
        w.load_weights(path, kind="detector")
    with pytest.raises(WeightsError, match="no such weights file"):
        w.load_weights(tmp_path / "nope.pt", kind="detector")


def test_pickled_code_is_not_loaded(tmp_path):
    class Evil:
        def __reduce__(self):
            return (print, ("ran pickled code",))

    path = tmp_path / "evil.pt"
    torch.save({"x": Evil()}, path)
    meta = {"kind": "detector", "sha256": w.sha256_file(path)}
    path.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(WeightsError, match="not a loadable weights file"):
        w.load_weights(path, kind="detector")


def test_pinned_hash_beats_edited_metadata(saved, monkeypatch):
    _, path = saved
    monkeypatch.setattr(w, "shipped_path", lambda kind: path.resolve())
    monkeypatch.setattr(w, "SHIPPED", {"detector": "0" * 64})
    with pytest.raises(WeightsError, match="pinned hash"):
        w.load_weights("detector", kind="detector")
    monkeypatch.setattr(w, "SHIPPED", {"detector": w.sha256_file(path)})
    state, _ = w.load_weights("detector", kind="detector")
    assert state


def test_unknown_kind_and_absent_shipped(monkeypatch, tmp_path):
    with pytest.raises(WeightsError, match="unknown model kind"):
        w.shipped_path("classifier")
    monkeypatch.setattr(w, "SHIPPED", {})
    with pytest.raises(WeightsError, match="rampgis train detector"):
        w.load_weights("detector", kind="detector")


def test_metadata_updates_keep_the_file_and_refuse_its_identity(saved):
    _, path = saved
    digest = w.sha256_file(path)
    w.update_metadata(path, {"note": "x"})
    w.set_calibration(path, {"threshold": 0.5})
    meta = w.read_metadata(path)
    assert meta["note"] == "x" and meta["calibration"] == {"threshold": 0.5}
    w.set_calibration(path, None)
    w.update_metadata(path, {"note": None})
    meta = w.read_metadata(path)
    assert "calibration" not in meta and "note" not in meta
    assert w.sha256_file(path) == digest
    w.load_weights(path, kind=meta["kind"])  # still loads: the hash is untouched
    for key in ("kind", "sha256"):
        with pytest.raises(WeightsError, match="describe the .pt file"):
            w.update_metadata(path, {key: "y"})
