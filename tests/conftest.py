"""Shared fixtures: seeded generators, temp copies, the real crops (skipped when absent)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import typer

from rampgis.evaluate.splits import default_real_dir

REAL_DIR = default_real_dir()


def real_crop_paths() -> list[Path]:
    """Paths of the real labeled crops, or [] when the folder is absent."""
    return sorted(REAL_DIR.glob("*.las")) if REAL_DIR.is_dir() else []


@pytest.fixture
def cli_app():
    """``cli_app(register)``: a typer app holding one subcommand module's commands."""

    def make(register) -> typer.Typer:
        app = typer.Typer()

        @app.callback()
        def _root() -> None:
            """Test root (keeps the command a subcommand)."""

        register(app)
        return app

    return make


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def real_crops() -> list[Path]:
    paths = real_crop_paths()
    if not paths:
        pytest.skip(f"real crops not found in {REAL_DIR}")
    return paths


@pytest.fixture
def real_crop_copy(tmp_path, real_crops) -> Path:
    """One small real crop copied to a temp dir (tests never touch the originals)."""
    src = min(real_crops, key=lambda p: p.stat().st_size)
    dst = tmp_path / src.name
    shutil.copy(src, dst)
    return dst
