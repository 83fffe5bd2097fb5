"""Synthetic curb ramps and street scenes with exactly known (designed) measurements.

* :mod:`~rampgis.synth.design`: parametric ramp designs and their random draw;
* :mod:`~rampgis.synth.ramp_model`: the analytic surfaces of one ramp;
* :mod:`~rampgis.synth.truth`: the designed form values (the truth);
* :mod:`~rampgis.synth.crop`: labeled point crops of one ramp (no scanner);
* :mod:`~rampgis.synth.street` / :mod:`~rampgis.synth.surfaces`: street scenes of
  several intersections (layout, then the scene object);
* :mod:`~rampgis.synth.styles` / :mod:`~rampgis.synth.features`: street styles (named
  street worlds) and their ground features (markings, manholes, tree grates, bus pads,
  raised crosswalks, flareless curb cuts, depressed alley curbs).
"""

from rampgis.synth.crop import sample_ramp_crop
from rampgis.synth.design import RampDesign, design_from_params, sample_design, to_params_json
from rampgis.synth.materials import MATERIAL_REFLECTANCE, Material
from rampgis.synth.ramp_model import RampModel
from rampgis.synth.styles import STREET_STYLES, StreetStyle, street_style
from rampgis.synth.surfaces import StreetScene, build_street_scene
from rampgis.synth.truth import RampTruth, ramp_truth, truth_record

__all__ = [
    "RampDesign",
    "sample_design",
    "to_params_json",
    "design_from_params",
    "RampModel",
    "RampTruth",
    "ramp_truth",
    "truth_record",
    "sample_ramp_crop",
    "StreetScene",
    "build_street_scene",
    "StreetStyle",
    "STREET_STYLES",
    "street_style",
    "Material",
    "MATERIAL_REFLECTANCE",
]
