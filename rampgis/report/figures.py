"""The two figures of a report page, drawn with matplotlib's object API on Agg canvases.

* :func:`topdown_figure`: the ramp from above, north up, in run-CRS units relative to
  its centre: the stored raster of its points coloured by component when the inventory
  has one (:mod:`rampgis.gis.figures`), else the components shaded from the corners
  ("points not stored"); the outline, the corners P1-P6 and every reference line
  coloured by pass / fail of its value against the rule set's limit.
* :func:`locator_figure`: the ramp highlighted among the ramps (coloured by status) and
  tile footprints within :data:`~rampgis.report.data.LOCATOR_RADIUS_M`, with a scale bar
  and a north arrow. No basemap: nothing online is reachable.

:func:`figure_png` turns either into PNG bytes for the page.
"""

from __future__ import annotations

import importlib
import io
import logging
import math

import numpy as np
from matplotlib import patheffects
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch
from matplotlib.patches import Polygon as MplPolygon

from rampgis.report.data import RampRecord
from rampgis.report.fmt import format_number

__all__ = [
    "PASS_COLOURS",
    "STATUS_COLOURS",
    "component_colours",
    "component_names",
    "line_passes",
    "topdown_figure",
    "locator_figure",
    "figure_png",
    "scale_bar_length",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def _styles():
    from rampgis.gis.styles import PASS_COLORS, STATUS_COLORS

    return ({k: _hex(v) for k, v in STATUS_COLORS.items()},
            {k: _hex(v) for k, v in PASS_COLORS.items()})


#: Marker colour per ramp status and line colour per pass flag (the QGIS styles' colours).
STATUS_COLOURS, _PASS = _styles()
PASS_COLOURS: dict[bool | None, str] = {True: _PASS[1], False: _PASS[0], None: _PASS[None]}

_FALLBACK_NAMES: dict[int, str] = {
    120: "center ramp", 121: "warning surface", 122: "left flare", 123: "right flare",
    124: "landing", 125: "gutter",
}


def _figures_module():
    try:
        return importlib.import_module("rampgis.gis.figures")
    except ModuleNotFoundError as exc:
        if exc.name != "rampgis.gis.figures":
            raise
        return None


def component_colours() -> dict[int, str]:
    """Component code to hex colour (:mod:`rampgis.gis.figures`' when it exists)."""
    mod = _figures_module()
    if mod is not None and hasattr(mod, "COMPONENT_COLOURS"):
        return dict(mod.COMPONENT_COLOURS)
    from rampgis.measure.plot import COMPONENT_COLOURS

    return dict(COMPONENT_COLOURS)


def component_names() -> dict[int, str]:
    """Component code to its name (:mod:`rampgis.gis.figures`' when it exists)."""
    mod = _figures_module()
    if mod is not None and hasattr(mod, "COMPONENT_NAMES"):
        return dict(mod.COMPONENT_NAMES)
    return dict(_FALLBACK_NAMES)


def figure_png(fig: Figure, dpi: int = 150) -> bytes:
    """PNG bytes of *fig* (white background)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, facecolor="white")
    return buf.getvalue()


def _new_figure(size_in: tuple[float, float]) -> Figure:
    fig = Figure(figsize=size_in, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def line_passes(rec: RampRecord, name: str, value: float | None,
                stored: bool | None) -> bool | None:
    """Whether one sub-measurement is inside its limit.

    The value against the rule set's limit (slopes unsigned) when both exist, the
    stored pass flag of its feature otherwise (``None``: not judged).
    """
    rule = rec.rules.features.get(name[0])
    if rule is None:
        return None
    if value is None:
        return stored
    if rule.max is not None:
        return abs(value) <= rule.max
    return value >= rule.min  # type: ignore[operator]


def _halo(width: float = 2.0) -> list:
    return [patheffects.withStroke(linewidth=width, foreground="white")]


def _component_polygons(rec: RampRecord) -> dict[int, np.ndarray]:
    """Center ramp and flares (codes 120, 122, 123) as polygons from the corners."""
    c = {k: np.asarray(v[:2]) for k, v in rec.corners.items()}
    out = {}
    if all(k in c for k in ("P1", "P2", "P3", "P4")):
        out[120] = np.array([c["P1"], c["P2"], c["P3"], c["P4"]])
        if "P5" in c:
            out[122] = np.array([c["P5"], c["P4"], c["P1"]])
        if "P6" in c:
            out[123] = np.array([c["P3"], c["P6"], c["P2"]])
    return out


def _other_colour() -> str:
    mod = _figures_module()
    return str(getattr(mod, "OTHER_COLOUR", "#b0b0b0"))


def _zoom_to_ramp(ax, rec: RampRecord, x0: float, y0: float) -> None:
    """Axis limits around the ramp's vectors (corners, lines, outline) with a margin of
    15 % and at least 0.5 m; the raster beyond them is cut off."""
    pts = [np.asarray(c[:2]) for c in rec.corners.values()]
    pts += [p for ln in rec.lines for p in ln.xy]
    if rec.outline is not None:
        pts += list(np.asarray(rec.outline.exterior.coords)[:, :2])
    if not pts:
        ax.margins(0.05)
        return
    xy = np.asarray(pts, dtype=float) - (x0, y0)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = np.maximum(0.15 * (hi - lo).max(), 0.5 / rec.unit_m)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)


def topdown_figure(rec: RampRecord, size_in: tuple[float, float] = (4.6, 3.3)) -> Figure:
    """The ramp from above (north up), relative to its centre, in run-CRS units.

    Parameters
    ----------
    rec : RampRecord
        Its ``figure`` (a :class:`rampgis.gis.figures.RampFigure`) is drawn under the
        vectors when present.
    size_in : (float, float)
        Figure size in inches.
    """
    fig = _new_figure(size_in)
    ax = fig.add_subplot(1, 1, 1)
    x0, y0 = rec.centre_xy or (0.0, 0.0)
    unit = rec.crs_unit
    colours = component_colours()
    names = component_names()
    handles: list = []

    if rec.figure is not None:
        xmin, ymin, xmax, ymax = (float(v) for v in rec.figure.extent)
        ax.imshow(rec.figure.image(), extent=(xmin - x0, xmax - x0, ymin - y0, ymax - y0),
                  origin="upper", interpolation="nearest", zorder=1)
        handles += [Patch(color=colours[k], label=names.get(k, str(k)))
                    for k in sorted(colours)]
        handles.append(Patch(color=_other_colour(), label="other points"))
        note = "points by component"
    else:
        for code, poly in _component_polygons(rec).items():
            ax.add_patch(MplPolygon(poly - (x0, y0), closed=True, fc=colours.get(code, "#ddd"),
                                    ec="none", alpha=0.35, zorder=1))
            handles.append(Patch(color=colours.get(code, "#ddd"), alpha=0.35,
                                 label=names.get(code, str(code))))
        note = "points not stored: components from the corners"
    if rec.outline is not None:
        ring = np.asarray(rec.outline.exterior.coords)[:, :2] - (x0, y0)
        ax.plot(ring[:, 0], ring[:, 1], c="#333333", lw=0.8, zorder=2)

    # lines sharing one geometry (B and C, I and K, J and L) get one label
    groups: dict[tuple, list] = {}
    for ln in rec.lines:
        key = tuple(np.round(ln.xy, 3).ravel())
        groups.setdefault(key, []).append(ln)
    for members in groups.values():
        xy = members[0].xy - (x0, y0)
        verdicts = [line_passes(rec, m.feature, m.value, m.passed) for m in members]
        ok = False if False in verdicts else (True if True in verdicts else None)
        ax.plot(xy[:, 0], xy[:, 1], c=PASS_COLOURS[ok], lw=1.3, zorder=3,
                solid_capstyle="butt")
        label = "/".join(sorted(m.feature for m in members))
        mid = xy.mean(axis=0)
        ax.text(mid[0], mid[1], label, fontsize=4.6, ha="center", va="center",
                color="#202020", zorder=5, path_effects=_halo(1.5))
    for name in sorted(rec.corners):
        x, y = rec.corners[name][0] - x0, rec.corners[name][1] - y0
        ax.plot(x, y, "o", ms=4, mfc="#ffb000", mec="k", mew=0.6, zorder=6)
        ax.annotate(name, (x, y), xytext=(3, 3), textcoords="offset points", fontsize=7,
                    weight="bold", zorder=7, path_effects=_halo())

    handles += [Line2D([], [], c=PASS_COLOURS[True], lw=1.5, label="within limit"),
                Line2D([], [], c=PASS_COLOURS[False], lw=1.5, label="outside limit"),
                Line2D([], [], c=PASS_COLOURS[None], lw=1.5, label="not judged")]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=5.5,
              frameon=False, borderaxespad=0.0)
    _zoom_to_ramp(ax, rec, x0, y0)
    ax.set_aspect("equal", adjustable="box")
    ax.tick_params(labelsize=6)
    ax.set_xlabel(f"easting − {format_number(x0, 1)} ({unit})", fontsize=6)
    ax.set_ylabel(f"northing − {format_number(y0, 1)} ({unit})", fontsize=6)
    ax.grid(True, lw=0.3, alpha=0.4)
    ax.set_title(f"top-down, north up ({note})", fontsize=7)
    return fig


def scale_bar_length(span: float) -> float:
    """A round scale-bar length (1, 2, 2.5 or 5 times a power of ten) of about a quarter
    of *span*.

    >>> scale_bar_length(300.0), scale_bar_length(984.0), scale_bar_length(4.0)
    (50.0, 200.0, 1.0)
    """
    target = span / 4.0
    if not math.isfinite(target) or target <= 0:
        return 1.0
    base = 10.0 ** math.floor(math.log10(target))
    best = base
    for k in (1.0, 2.0, 2.5, 5.0, 10.0):
        if k * base <= target:
            best = k * base
    return best


def _north_arrow(ax) -> None:
    ax.annotate("N", xy=(0.94, 0.95), xytext=(0.94, 0.80), xycoords="axes fraction",
                ha="center", va="center", fontsize=7, weight="bold",
                arrowprops={"arrowstyle": "-|>", "lw": 0.8, "color": "k"})


def locator_figure(rec: RampRecord, radius_m: float = 150.0,
                   size_in: tuple[float, float] = (2.9, 2.9)) -> Figure:
    """The ramp among its neighbours within *radius_m*, with a scale bar (no basemap)."""
    fig = _new_figure(size_in)
    ax = fig.add_subplot(1, 1, 1)
    r = radius_m / rec.unit_m
    if rec.centre_xy is None:
        ax.text(0.5, 0.5, "no location", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
        return fig
    x0, y0 = rec.centre_xy
    for foot in rec.tile_footprints:
        ring = np.asarray(foot.exterior.coords)[:, :2] - (x0, y0)
        ax.add_patch(MplPolygon(ring, closed=True, fc="#f4f4f4", ec="#b0b0b0", lw=0.5,
                                ls="--", zorder=0))
    statuses = sorted({n.status for n in rec.neighbours} | {rec.status})
    for st in statuses:
        pts = np.array([(n.x - x0, n.y - y0) for n in rec.neighbours if n.status == st])
        if len(pts):
            ax.scatter(pts[:, 0], pts[:, 1], s=12, c=STATUS_COLOURS.get(st, "#000000"),
                       edgecolors="k", linewidths=0.3, zorder=2)
    ax.add_patch(Circle((0, 0), r * 0.06, fc="none", ec="k", lw=1.0, zorder=3))
    ax.scatter([0], [0], s=70, marker="*", c=STATUS_COLOURS.get(rec.status, "#000000"),
               edgecolors="k", linewidths=0.6, zorder=4)
    handles = [Line2D([], [], marker="o", ls="", ms=4, mfc=STATUS_COLOURS.get(st, "#000"),
                      mec="k", mew=0.3, label=st) for st in statuses]
    handles.insert(0, Line2D([], [], marker="*", ls="", ms=7, mfc="white", mec="k",
                             label="this ramp"))
    ax.legend(handles=handles, loc="lower right", fontsize=5, framealpha=0.85)
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    # scale bar, lower left, in ground metres
    bar_m = scale_bar_length(2 * radius_m)
    bx, by = -r * 0.9, -r * 0.88
    ax.plot([bx, bx + bar_m / rec.unit_m], [by, by], c="k", lw=2.0, solid_capstyle="butt")
    ax.text(bx + bar_m / rec.unit_m / 2, by + r * 0.04, f"{bar_m:g} m", ha="center",
            va="bottom", fontsize=6)
    _north_arrow(ax)
    n = len(rec.neighbours)
    ax.set_title(f"within {radius_m:g} m: {n} other ramp{'s' if n != 1 else ''}", fontsize=7)
    return fig
