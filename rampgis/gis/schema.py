"""What a run hands to the GeoPackage writer, and the layers and fields it writes.

:class:`TileResult` is everything one tile contributes to the inventory; its
:class:`RampRow` entries are the measured (or ``qc_failed``) ramps of that tile. The
constants below are the GeoPackage contract of ``docs/design.md``: layer names, geometry
types and field names, in the order they are written.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from rampgis.rules import FEATURES, SUBFEATURES

if TYPE_CHECKING:  # pragma: no cover
    from shapely.geometry import Polygon

    from rampgis.gis.figures import RampFigure
    from rampgis.measure.process import RampResult

__all__ = [
    "RampRow",
    "TileResult",
    "TILE_STATUSES",
    "LAYERS",
    "SOURCE_LAYERS",
    "ATTRIBUTE_LAYERS",
    "GEOMETRY_TYPES",
    "LAYER_FIELDS",
    "RAMP_FIELDS",
    "VALUE_FIELDS",
    "SE_FIELDS",
    "PASS_FIELDS",
    "FIELD_KINDS",
]

#: Status of a finished tile in the ``tiles`` layer.
TILE_STATUSES: tuple[str, ...] = ("done", "failed")


@dataclass
class RampRow:
    """One measured (or ``qc_failed``) ramp of a tile.

    Attributes
    ----------
    ramp_id : str
        Stable identifier derived from the ramp's location.
    source : str
        File name of the tile that owns the ramp.
    detection_score : float or None
        Score of the detection the ramp was cropped from (``None`` for labeled input).
    result : rampgis.measure.process.RampResult
        From :func:`rampgis.measure.process.process_ramp`; its ``record`` (the JSON
        record of ``rampgis measure``) gives every field written.
    det_id : str or None
        The detection the ramp came from.
    figure : rampgis.gis.figures.RampFigure or None
        Its top-down figure; ``None`` draws one from ``result``'s crop when written.
    """

    ramp_id: str
    source: str
    detection_score: float | None
    result: RampResult
    det_id: str | None = None
    figure: RampFigure | None = None


@dataclass
class TileResult:
    """Everything one tile contributes to the inventory.

    Attributes
    ----------
    source : str
        Tile file name, the unique key of the ``tiles`` layer.
    n_points : int
    footprint : shapely Polygon or None
        Extent of the tile's points, in the run CRS.
    status : str
        ``"done"`` or ``"failed"``.
    error : str or None
        Why the tile failed.
    elapsed_s : float
        Wall time spent on the tile.
    ramps : list of RampRow
    detections : list of dict
        ``{"det_id", "score", "ramp_id", "geometry"}`` with a Polygon in the run CRS.
    stage_s : dict of str to float
        Seconds per stage (not written to a layer; for the run's timing report).
    """

    source: str
    n_points: int
    footprint: Polygon | None
    status: str
    error: str | None
    elapsed_s: float
    ramps: list[RampRow]
    detections: list[dict]
    stage_s: dict[str, float] = field(default_factory=dict)


#: Form values, their standard errors and the per-feature pass flags.
VALUE_FIELDS: tuple[str, ...] = SUBFEATURES
SE_FIELDS: tuple[str, ...] = tuple(f"{k}_se" for k in SUBFEATURES)
PASS_FIELDS: tuple[str, ...] = tuple(f"{f}_pass" for f in FEATURES)

#: Fields of the ``ramps`` layer, in order.
RAMP_FIELDS: tuple[str, ...] = (
    "ramp_id", "source", "detection_score", "status", "qc_pass", "qc_reasons",
    "density_pts_m2", "failed_features", "rules",
    *VALUE_FIELDS, *SE_FIELDS, *PASS_FIELDS,
    "lon", "lat", "rampgis_version", "processed_at",
)

#: Every layer of the contract, in the order a tile's rows are written (``tiles`` last:
#: its row marks the tile finished). ``field_visits`` is written by ``plan``.
LAYERS: tuple[str, ...] = (
    "ramps", "corners", "measure_lines", "detections", "ramp_figures", "tiles",
    "field_visits",
)

#: Layers whose rows belong to a tile through their ``source`` column.
SOURCE_LAYERS: tuple[str, ...] = ("ramps", "corners", "measure_lines", "detections",
                                   "ramp_figures")

#: Layers without geometry (GeoPackage attribute tables).
ATTRIBUTE_LAYERS: tuple[str, ...] = ("ramp_figures",)

GEOMETRY_TYPES: dict[str, str | None] = {
    "ramps": "Polygon",
    "corners": "Point Z",
    "measure_lines": "LineString Z",
    "detections": "Polygon",
    "ramp_figures": None,
    "tiles": "Polygon",
    "field_visits": "Point",
}

LAYER_FIELDS: dict[str, tuple[str, ...]] = {
    "ramps": RAMP_FIELDS,
    "corners": ("ramp_id", "name", "source"),
    "measure_lines": ("ramp_id", "feature", "value", "unit", "pass", "source"),
    "detections": ("det_id", "source", "score", "ramp_id"),
    "ramp_figures": ("ramp_id", "source", "xmin", "ymin", "xmax", "ymax", "width_px",
                     "height_px", "png_base64"),
    "tiles": ("source", "n_points", "status", "error", "elapsed_s"),
    "field_visits": ("ramp_id", "visit_order", "day", "features_to_check"),
}

#: Storage kind of every field: ``"str"`` (TEXT), ``"float"`` (REAL, NULL allowed),
#: ``"int"`` (INTEGER, NULL allowed) or ``"bool"`` (INTEGER 0/1 with the boolean subtype).
FIELD_KINDS: dict[str, dict[str, str]] = {
    "ramps": {
        "ramp_id": "str", "source": "str", "detection_score": "float", "status": "str",
        "qc_pass": "bool", "qc_reasons": "str", "density_pts_m2": "float",
        "failed_features": "str", "rules": "str",
        **{k: "float" for k in VALUE_FIELDS}, **{k: "float" for k in SE_FIELDS},
        **{k: "int" for k in PASS_FIELDS},
        "lon": "float", "lat": "float", "rampgis_version": "str", "processed_at": "str",
    },
    "corners": {"ramp_id": "str", "name": "str", "source": "str"},
    "measure_lines": {"ramp_id": "str", "feature": "str", "value": "float", "unit": "str",
                      "pass": "int", "source": "str"},
    "detections": {"det_id": "str", "source": "str", "score": "float", "ramp_id": "str"},
    "ramp_figures": {"ramp_id": "str", "source": "str", "xmin": "float", "ymin": "float",
                     "xmax": "float", "ymax": "float", "width_px": "int", "height_px": "int",
                     "png_base64": "str"},
    "tiles": {"source": "str", "n_points": "int", "status": "str", "error": "str",
              "elapsed_s": "float"},
    "field_visits": {"ramp_id": "str", "visit_order": "int", "day": "int",
                     "features_to_check": "str"},
}
