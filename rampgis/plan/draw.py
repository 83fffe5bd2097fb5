"""A map of a field-visit plan: each day's route in its colour, ramps marked by status.

matplotlib (Agg) is imported inside :func:`draw_plan`.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from rampgis.errors import OutputError
from rampgis.plan.visits import PlanResult, ramps_text

__all__ = ["STATUS_MARKERS", "draw_plan"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Marker of a visited ramp by status.
STATUS_MARKERS: dict[str, str] = {"non_compliant": "X", "review": "o", "qc_failed": "s",
                                  "compliant": "^"}


def draw_plan(result: PlanResult, png_path: str | Path, ramps=None, *,
              title: str | None = None, number: bool = True, dpi: int = 150) -> Path:
    """Draw *result* to a PNG.

    Parameters
    ----------
    result : PlanResult
    png_path : str or Path
    ramps : GeoDataFrame, optional
        The inventory's ramps: their outlines are drawn in grey underneath, and ramps
        not visited as small grey dots.
    title : str, optional
        Default: ramps, days and kilometres of the plan.
    number : bool
        Write each ramp's visit order beside it.
    dpi : int

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    png_path = Path(png_path)
    fig, ax = plt.subplots(figsize=(11.5, 8))
    try:
        if ramps is not None and len(ramps):
            ramps = ramps.to_crs(result.crs) if ramps.crs is not None else ramps
            ramps.boundary.plot(ax=ax, color="0.6", linewidth=0.6, zorder=1)
            visited = set(result.visits["ramp_id"].astype(str))
            rest = ramps[~ramps["ramp_id"].astype(str).isin(visited)]
            if len(rest):
                c = rest.geometry.centroid
                ax.scatter(c.x, c.y, s=8, color="0.65", zorder=2, label="not visited")
        cmap = plt.get_cmap("tab10" if result.n_days <= 10 else "tab20")
        handles = []
        for k, r in enumerate(result.routes.itertuples()):
            colour = cmap(k % cmap.N)
            xs, ys = np.asarray(r.geometry.coords).T
            ax.plot(xs, ys, "-", color=colour, linewidth=1.6, alpha=0.85, zorder=3)
            day = result.visits[result.visits["day"] == r.day]
            for status, marker in STATUS_MARKERS.items():
                sel = day[day["status"] == status]
                if len(sel):
                    ax.scatter(sel.geometry.x, sel.geometry.y, marker=marker, s=42,
                               color=colour, edgecolor="k", linewidth=0.5, zorder=4)
            if number:
                for v in day.itertuples():
                    ax.annotate(str(v.visit_order), (v.geometry.x, v.geometry.y),
                                xytext=(3, 3), textcoords="offset points", fontsize=6,
                                color="k", zorder=5)
            handles.append(Line2D([], [], color=colour, linewidth=2,
                                  label=f"day {r.day}: {ramps_text(r.n_ramps)}, "
                                        f"{r.length_m / 1000:.1f} km, "
                                        f"{r.duration_min / 60:.1f} h"))
        present = set(result.visits["status"].astype(str))
        for status, marker in STATUS_MARKERS.items():
            if status in present:
                handles.append(Line2D([], [], marker=marker, linestyle="", color="0.3",
                                      markeredgecolor="k", label=status))
        sx, sy = result.start_xy
        ax.scatter([sx], [sy], marker="*", s=260, color="gold", edgecolor="k", zorder=6)
        handles.append(Line2D([], [], marker="*", linestyle="", color="gold",
                              markeredgecolor="k", markersize=12, label="start"))
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
                  framealpha=0.9, borderaxespad=0.0)
        ax.set_aspect("equal")
        unit = result.crs.axis_info[0].unit_name if result.crs is not None else ""
        ax.set_xlabel(f"easting ({unit})")
        ax.set_ylabel(f"northing ({unit})")
        ax.ticklabel_format(useOffset=False, style="plain")
        ax.set_title(title or (f"Field visits: {result.n_visits} ramps in {result.n_days} "
                               f"days, {result.total_length_m / 1000:.1f} km "
                               f"({result.crs.name if result.crs is not None else ''})"),
                     fontsize=10)
        ax.grid(True, linewidth=0.3, alpha=0.5)
        fig.tight_layout()
        try:
            png_path.parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(png_path, dpi=dpi)
        except OSError as exc:
            raise OutputError(f"{png_path}: cannot write the map: {exc}") from exc
    finally:
        plt.close(fig)
    return png_path
