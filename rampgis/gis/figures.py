"""Top-down figures of each ramp's points by component, stored in the inventory.

The points of a ramp do not go into the GeoPackage (millions per city), but what a
report page, a web-map popup or a reviewer needs of them does: a small top-down raster
of the crop's points coloured by component (:data:`COMPONENT_COLOURS`, transparent where
there are no points), with its extent in the run CRS so the vector layers (corners,
measurement lines, outline) draw on top of it. It is stored as a base64 PNG in the
attribute table ``ramp_figures`` (``ramp_id``, ``source``, ``xmin`` … ``ymax``,
``width_px``, ``height_px``, ``png_base64``); base64 text, because GDAL writes Python
bytes as text, and because a browser shows it as a ``data:`` URI as it is.

Examples
--------
>>> import numpy as np
>>> xy = np.array([[0.0, 0.0], [2.0, 1.0], [1.0, 0.5]])
>>> fig = render_figure(xy, np.array([120, 121, 2]), max_px=40)
>>> fig.extent, fig.image().shape
((0.0, 0.0, 2.0, 1.0), (20, 40, 4))
"""

from __future__ import annotations

import base64
import io
import logging
import sqlite3
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rampgis.errors import GeoPackageError

__all__ = ["COMPONENT_COLOURS", "COMPONENT_NAMES", "OTHER_COLOUR", "FIGURE_LAYER",
           "FIGURE_FIELDS", "DEFAULT_MAX_PX", "RampFigure", "render_figure",
           "figure_of_result", "read_figure", "read_figures"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Colour of each component code (docs/design.md) in figures, reports and maps.
COMPONENT_COLOURS: dict[int, str] = {
    120: "#1f77b4",  # center ramp
    121: "#ffbf00",  # detectable warning surface
    122: "#2ca02c",  # left flare
    123: "#9467bd",  # right flare
    124: "#17becf",  # top landing
    125: "#8c564b",  # gutter
}

#: Name of each component code.
COMPONENT_NAMES: dict[int, str] = {
    120: "center ramp", 121: "warning surface", 122: "left flare", 123: "right flare",
    124: "top landing", 125: "gutter",
}

#: Colour of points of any other class (ground, road, curb face...).
OTHER_COLOUR = "#b0b0b0"

#: The attribute table holding the figures, and its fields.
FIGURE_LAYER = "ramp_figures"
FIGURE_FIELDS: tuple[str, ...] = ("ramp_id", "source", "xmin", "ymin", "xmax", "ymax",
                                  "width_px", "height_px", "png_base64")

#: Longer side of a stored figure, in pixels.
DEFAULT_MAX_PX = 320


def _rgba(hex_colour: str) -> tuple[int, int, int, int]:
    h = hex_colour.lstrip("#")
    return int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16), 255


@dataclass(frozen=True)
class RampFigure:
    """A top-down raster of one ramp's points by component.

    Attributes
    ----------
    png : bytes
        The PNG (RGBA; row 0 is the north edge, ``ymax``).
    extent : (float, float, float, float)
        ``(xmin, ymin, xmax, ymax)`` of the raster in the run CRS.
    """

    png: bytes
    extent: tuple[float, float, float, float]

    def image(self) -> np.ndarray:
        """The raster as an ``(H, W, 4)`` uint8 array (draw with ``origin="upper"``)."""
        from PIL import Image

        with Image.open(io.BytesIO(self.png)) as im:
            return np.asarray(im.convert("RGBA"), dtype=np.uint8)

    @property
    def shape_px(self) -> tuple[int, int]:
        """``(height, width)`` of the raster in pixels (read from the PNG's header)."""
        from PIL import Image

        with Image.open(io.BytesIO(self.png)) as im:
            return im.height, im.width

    @property
    def base64(self) -> str:
        """The PNG as base64 text (``data:image/png;base64,`` + this shows it in a browser)."""
        return base64.b64encode(self.png).decode("ascii")


def render_figure(xy: np.ndarray, codes: np.ndarray, *, max_px: int = DEFAULT_MAX_PX,
                  extent: tuple[float, float, float, float] | None = None) -> RampFigure:
    """Rasterise points coloured by component code into a :class:`RampFigure`.

    Parameters
    ----------
    xy : (N, 2) array
        Point coordinates in the run CRS.
    codes : (N,) int array
        Classification of each point; ramp components get :data:`COMPONENT_COLOURS`,
        every other code :data:`OTHER_COLOUR`.
    max_px : int
        Pixels along the longer side (square pixels).
    extent : (xmin, ymin, xmax, ymax), optional
        The area drawn (default: the points' bounds).

    Returns
    -------
    RampFigure
        Where several classes fall in one pixel, the ramp component of the most points
        wins over other classes.
    """
    from PIL import Image

    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    codes = np.asarray(codes).reshape(-1)
    if len(xy) != len(codes):
        raise ValueError(f"{len(xy)} points but {len(codes)} codes")
    ok = np.isfinite(xy).all(axis=1)
    xy, codes = xy[ok], codes[ok]
    if extent is None:
        if not len(xy):
            raise ValueError("no finite points to draw")
        extent = (float(xy[:, 0].min()), float(xy[:, 1].min()),
                  float(xy[:, 0].max()), float(xy[:, 1].max()))
    xmin, ymin, xmax, ymax = (float(v) for v in extent)
    span = max(xmax - xmin, ymax - ymin)
    if not span > 0:
        raise ValueError(f"empty extent {extent}")
    px = span / max_px
    w = max(1, int(np.ceil((xmax - xmin) / px - 1e-9)))
    h = max(1, int(np.ceil((ymax - ymin) / px - 1e-9)))
    col = np.clip(((xy[:, 0] - xmin) / px).astype(np.int64), 0, w - 1)
    row = np.clip(((ymax - xy[:, 1]) / px).astype(np.int64), 0, h - 1)
    palette = [*COMPONENT_COLOURS]
    cls = np.full(len(codes), len(palette), dtype=np.int64)  # "other"
    for i, code in enumerate(palette):
        cls[codes == code] = i
    counts = np.zeros((len(palette) + 1, h * w), dtype=np.int32)
    np.add.at(counts, (cls, row * w + col), 1)
    ramp_counts = counts[:-1]
    best = np.where(ramp_counts.max(axis=0) > 0, ramp_counts.argmax(axis=0),
                    np.where(counts[-1] > 0, len(palette), -1))
    # a palette PNG: index 0 transparent, then the components, then "other"
    index = (best + 1).astype(np.uint8).reshape(h, w)
    palette_rgb = [0, 0, 0]
    for hex_colour in [*(COMPONENT_COLOURS[c] for c in palette), OTHER_COLOUR]:
        palette_rgb += list(_rgba(hex_colour)[:3])
    image = Image.fromarray(index, mode="P")
    image.putpalette(palette_rgb)
    buf = io.BytesIO()
    image.save(buf, format="PNG", transparency=0, optimize=True)
    return RampFigure(png=buf.getvalue(), extent=(xmin, ymin, xmax, ymax))


def figure_of_result(result, *, max_px: int = DEFAULT_MAX_PX) -> RampFigure | None:
    """The figure of a measured ramp's crop (``None`` when it has no points).

    *result* is a :class:`~rampgis.measure.process.RampResult`; its crop's points are
    drawn in the run CRS with the labels they were measured with.
    """
    ramp = getattr(result, "ramp", None)
    if ramp is None or not len(ramp.tile):
        return None
    xyz = ramp.tile.to_crs_coords(ramp.xyz_m)
    return render_figure(xyz[:, :2], ramp.labels, max_px=max_px)


def _from_row(row) -> RampFigure:
    return RampFigure(png=base64.b64decode(row[4]),
                      extent=(float(row[0]), float(row[1]), float(row[2]), float(row[3])))


def read_figures(path: str | Path, ramp_ids=None) -> dict[str, RampFigure]:
    """Figures of the inventory at *path* by ``ramp_id`` (all, or those of *ramp_ids*).

    A file without a ``ramp_figures`` table (written before figures were stored) gives
    an empty mapping.

    Raises
    ------
    GeoPackageError
        If *path* is not a readable GeoPackage.
    """
    from rampgis.gis.read import gpkg_version

    p = Path(path)
    gpkg_version(p)
    try:
        con = sqlite3.connect(f"file:{p}?mode=ro", uri=True)
        try:
            if con.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?",
                           (FIGURE_LAYER,)).fetchone() is None:
                return {}
            sql = (f'SELECT ramp_id, xmin, ymin, xmax, ymax, png_base64 FROM "{FIGURE_LAYER}"'
                   " WHERE png_base64 IS NOT NULL")
            params: tuple = ()
            if ramp_ids is not None:
                ids = [str(r) for r in ramp_ids]
                if not ids:
                    return {}
                sql += f" AND ramp_id IN ({','.join('?' * len(ids))})"
                params = tuple(ids)
            rows = con.execute(sql, params).fetchall()
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise GeoPackageError(f"{p}: cannot read {FIGURE_LAYER}: {exc}") from exc
    return {str(r[0]): _from_row(r[1:]) for r in rows}


def read_figure(path: str | Path, ramp_id: str) -> RampFigure | None:
    """The stored figure of one ramp, ``None`` when there is none."""
    return read_figures(path, [ramp_id]).get(str(ramp_id))
