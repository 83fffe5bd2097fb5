"""Top-down figure of one measured ramp: components, corners, measurement lines, status.

Drawn with matplotlib's object API on an Agg canvas (no pyplot state, no display), in
the tile's local metres with north up.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rampgis.errors import OutputError
from rampgis.measure.frame import CORNER_NAMES
from rampgis.measure.result import Measurements, unit_of
from rampgis.ramp import LabeledRamp

__all__ = ["COMPONENT_COLOURS", "LINE_COLOURS", "plot_ramp"]

#: Point colour per refined component code (others are grey).
COMPONENT_COLOURS: dict[int, str] = {
    120: "#4c72b0", 121: "#8172b2", 122: "#55a868", 123: "#c44e52", 124: "#ccb974",
    125: "#64b5cd",
}
#: Line colour per feature letter.
LINE_COLOURS: dict[str, str] = {
    "A": "#1f3b73", "B": "#e07b00", "C": "#e07b00", "D": "#1b5e20", "E": "#7f0000",
    "F": "#006064", "G": "#00838f", "H": "#37474f", "I": "#6d4c41", "J": "#8d6e63",
    "K": "#6d4c41", "L": "#8d6e63", "M": "#4a148c", "N": "#4a148c",
}
_MAX_POINTS = 60_000


def _label(name: str, value: float | None) -> str:
    unit = "%" if unit_of(name) == "pct" else '"'
    return f"{name} {value:.1f}{unit}" if value is not None else f"{name} -"


def _display_codes(ramp: LabeledRamp, geometry) -> np.ndarray:
    """Refined component codes where the geometry has them, input codes elsewhere."""
    raw = np.asarray(ramp.labels)
    refined = getattr(geometry, "labels", None)
    if refined is None or np.shape(refined) != raw.shape:
        return raw
    codes = np.asarray(refined).copy()
    keep_raw = (codes == 0) & np.isin(raw, (121, 124, 125))
    codes[keep_raw] = raw[keep_raw]
    return codes


def plot_ramp(
    ramp: LabeledRamp,
    geometry,
    measurements: Measurements | None,
    path: str | os.PathLike,
    *,
    verdict=None,
    dpi: int = 130,
) -> Path:
    """Write the top-down figure of a ramp to *path* (PNG) and return the path.

    Parameters
    ----------
    ramp : LabeledRamp
    geometry : RampGeometry or None
        Refined labels colour the points (the input labels otherwise) and its corners
        are marked.
    measurements : Measurements or None
        Lines drawn with their values (none when the ramp was not measured).
    path : path-like
    verdict : Verdict, optional
        Its status goes in the title.

    Raises
    ------
    OutputError
        If the file cannot be written.
    """
    xyz = ramp.xyz_m
    codes = _display_codes(ramp, geometry)
    sel = np.arange(0, len(xyz), max(1, len(xyz) // _MAX_POINTS))

    fig = Figure(figsize=(9, 9), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.scatter(xyz[sel, 0], xyz[sel, 1], s=0.6, c="#d0d0d0", linewidths=0, rasterized=True)
    for code, colour in COMPONENT_COLOURS.items():
        m = sel[codes[sel] == code]
        if len(m):
            ax.scatter(xyz[m, 0], xyz[m, 1], s=0.8, c=colour, linewidths=0, rasterized=True,
                       label=str(code), alpha=0.5 if code in (124, 125) else 0.9)
    if measurements is not None:
        for name, region in measurements.regions.items():
            ring = np.vstack([region, region[:1]])
            ax.plot(ring[:, 0], ring[:, 1], ls="--", lw=1.0, c="k", alpha=0.6)
            ax.text(*region[:, :2].mean(axis=0), name, fontsize=8, alpha=0.6, ha="center")
        for name, line in measurements.lines.items():
            if name[0] in "CK":  # drawn as the B / I line
                continue
            colour = LINE_COLOURS.get(name[0], "k")
            ax.plot(line[:, 0], line[:, 1], lw=1.4, c=colour)
            ax.text(*line[:, :2].mean(axis=0), _label(name, measurements.values.get(name)),
                    fontsize=6.5, color=colour, ha="center", va="bottom")
    corners = getattr(geometry, "corners_m", None)
    if corners is not None:
        for name, c in zip(CORNER_NAMES, np.asarray(corners), strict=True):
            if np.isfinite(c).all():
                ax.plot(c[0], c[1], "o", ms=6, mfc="orange", mec="k")
                ax.annotate(name, c[:2], xytext=(4, 4), textcoords="offset points",
                            fontsize=10, weight="bold")
    status = getattr(verdict, "status", None)
    title = ramp.ramp_id or ramp.source
    if status:
        title += f"  -  {status}"
        failed = getattr(verdict, "failed_features", [])
        if failed:
            title += f" ({','.join(failed)})"
    qc = getattr(geometry, "qc", None)
    if qc is not None and not qc.passed:
        title += "\nQC: " + "; ".join(qc.reasons)[:120]
    ax.set_title(title, fontsize=10)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, local)")
    ax.set_ylabel("y (m, local)")
    ax.legend(loc="upper right", fontsize=7, markerscale=8, title="component", title_fontsize=7)
    out = Path(path)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out)
    except OSError as exc:
        raise OutputError(f"{out}: cannot write the figure ({exc})") from exc
    return out
