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


# --------------------------------------------------------------------- inventories

#: Ramps in the shared synthetic inventory (a Davis-like street grid, EPSG:32610).
CITY_N_RAMPS = 60


@pytest.fixture(scope="session")
def inventory_templates():
    """The measured template ramps every synthetic inventory copies (about 15 s, once)."""
    from rampgis.synth.inventory import template_results

    return template_results("EPSG:32610")


@pytest.fixture(scope="session")
def make_inventory(tmp_path_factory, inventory_templates):
    """``make_inventory(n_ramps=…, seed=…, **kw)``: a synthetic inventory GeoPackage path
    (made from the shared templates; a fresh file per call, never shared)."""
    from rampgis.synth.inventory import synthetic_inventory

    counter = iter(range(1_000_000))

    def make(n_ramps: int = CITY_N_RAMPS, seed: int = 0, **kw) -> Path:
        d = tmp_path_factory.mktemp("inventory")
        return synthetic_inventory(d / f"city_{next(counter)}.gpkg", n_ramps=n_ramps,
                                   seed=seed, templates=inventory_templates, **kw)

    return make


@pytest.fixture(scope="session")
def city_gpkg_master(make_inventory) -> Path:
    """The shared 60-ramp inventory; read it only (copy it with ``city_gpkg`` to write)."""
    return make_inventory()


@pytest.fixture
def city_gpkg(tmp_path, city_gpkg_master) -> Path:
    """A private copy of the 60-ramp synthetic inventory."""
    dst = tmp_path / "city.gpkg"
    shutil.copy(city_gpkg_master, dst)
    return dst
