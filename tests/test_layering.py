"""Package layering: the geometry and the measurements never need a model package."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.parametrize("module", ["rampgis.ramp", "rampgis.boxes", "rampgis.geometry",
                                    "rampgis.measure", "rampgis.measure.process",
                                    "rampgis.rules"])
def test_core_stages_import_no_model_package(module):
    code = (
        f"import sys, {module}\n"
        "bad = sorted(m for m in sys.modules if m == 'torch' or m.startswith("
        "('rampgis.segment', 'rampgis.detect', 'rampgis.models', 'torch.')))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "", f"{module} pulls in {out.stdout.strip()}"


def test_codes_are_shared_data():
    from rampgis.ramp import RAMP_CODES, Component, LabeledRamp
    from rampgis.segment import LabeledRamp as Reexported

    assert Reexported is LabeledRamp
    assert [int(c) for c in Component] == [120, 121, 122, 123, 124, 125] == list(RAMP_CODES)
