"""Fixtures of the report tests: one small inventory with every status, reported once."""

from __future__ import annotations

import logging
import re
import shutil
from pathlib import Path

import pypdf
import pytest
from typer.testing import CliRunner

from rampgis.cli.report import register

#: 6 ramps of seed 2: two non_compliant, one each of qc_failed, compliant, review, and a
#: review with failed widths inside the margin (NULL warning-surface values on some).
N_RAMPS, SEED = 6, 2

_runner = CliRunner()


@pytest.fixture(scope="session")
def report_app():
    import typer

    app = typer.Typer()

    @app.callback()
    def _root() -> None:
        """Test root (keeps report a subcommand)."""

    register(app)
    return app


@pytest.fixture(scope="session")
def invoke(report_app):
    """``invoke([...])``: run ``rampgis report ...`` (without the word report)."""

    def run(args: list[str]):
        try:
            return _runner.invoke(report_app, ["report", *map(str, args)])
        finally:
            logger = logging.getLogger("rampgis")
            for h in [h for h in logger.handlers if getattr(h, "_rampgis_cli", False)]:
                logger.removeHandler(h)

    return run


@pytest.fixture(scope="session")
def small_gpkg(make_inventory) -> Path:
    """The shared small inventory (read only; copy it with :func:`copy_gpkg` to change it)."""
    return make_inventory(n_ramps=N_RAMPS, seed=SEED)


@pytest.fixture
def copy_gpkg(tmp_path, small_gpkg):
    def copy(name: str = "copy.gpkg") -> Path:
        dst = tmp_path / name
        shutil.copy(small_gpkg, dst)
        return dst

    return copy


@pytest.fixture(scope="session")
def all_report(small_gpkg, tmp_path_factory, invoke):
    """``report --all`` of the small inventory, once: (result, out folder)."""
    out = tmp_path_factory.mktemp("report_all") / "reports"
    res = invoke([small_gpkg, "--all", "-o", out, "--no-progress"])
    return res, out


def _set_rules_field(path: Path, rules: str) -> None:
    # through GDAL: the GeoPackage's R-tree triggers need its spatial SQL functions
    import pyogrio

    from rampgis.gis.read import read_ramps

    ramps = read_ramps(path)
    ramps["rules"] = rules
    pyogrio.write_dataframe(ramps, path, layer="ramps", driver="GPKG")


def _pdf_pages(path: Path) -> list[str]:
    reader = pypdf.PdfReader(path)
    return [re.sub(r"\s+", " ", p.extract_text() or "") for p in reader.pages]


def _one_line_error(result) -> str:
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    lines = [ln for ln in result.output.strip().splitlines() if ln.strip()]
    err = [ln for ln in lines if ln.startswith("error:")]
    assert len(err) == 1, lines
    assert all(ln.startswith(("error:", "WARNING ")) for ln in lines), lines
    return err[0]


@pytest.fixture(scope="session")
def set_rules_field():
    """``set_rules_field(path, rules)``: rewrite every ramp's ``rules`` field (as if the
    run had used *rules*)."""
    return _set_rules_field


@pytest.fixture(scope="session")
def pdf_pages():
    """``pdf_pages(path)``: extracted text of every page, whitespace collapsed."""
    return _pdf_pages


@pytest.fixture(scope="session")
def one_line_error():
    """``one_line_error(result)``: the single ``error:`` line of a command that failed
    with exit code 2 and no traceback."""
    return _one_line_error
