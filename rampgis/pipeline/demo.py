"""The end-to-end demo: a synthetic neighbourhood, assessed, mapped and checked against truth.

:func:`run_demo` is what ``rampgis demo`` runs: it scans a few adjacent synthetic tiles
(:func:`rampgis.synth.generate.generate_scene`), assesses their *unlabeled* copies with the
shipped detector and segmenter (:func:`rampgis.pipeline.assess`) into ``ramps.gpkg``,
draws ``ramps_map.png`` and compares the statuses found with ``truth.gpkg``.
"""

from __future__ import annotations

import logging
import os
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from rampgis.errors import InputDataError

__all__ = [
    "DEFAULT_TILES",
    "DEFAULT_SEED",
    "DEFAULT_TILE_SIZE_M",
    "STATUS_ORDER",
    "STATUS_COLORS",
    "MATCH_DISTANCE_M",
    "DemoResult",
    "TruthComparison",
    "compare_with_truth",
    "status_counts",
    "draw_map",
    "run_demo",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Tiles of the default neighbourhood (a 2 x 2 block of 60 m tiles: five ramps with seed 7).
DEFAULT_TILES = 4
#: Seed of the default neighbourhood.
DEFAULT_SEED = 7
#: Tile edge of the demo, metres.
DEFAULT_TILE_SIZE_M = 60.0
#: Order in which ramp statuses are listed.
STATUS_ORDER: tuple[str, ...] = ("compliant", "non_compliant", "review", "qc_failed")
#: Map colour of each ramp status.
STATUS_COLORS: dict[str, str] = {
    "compliant": "#2ca02c",
    "non_compliant": "#d62728",
    "review": "#ff7f0e",
    "qc_failed": "#7f7f7f",
}
#: A found ramp matches a truth ramp when their outlines overlap or their centres lie
#: within this distance (metres).
MATCH_DISTANCE_M = 2.0

_TRUTH_LAYER = "truth_ramps"


@dataclass(frozen=True)
class TruthComparison:
    """Found ramps against the designed ones, matched by location.

    Attributes
    ----------
    n_truth : int
        Ramps in ``truth.gpkg``.
    n_found : int
        Truth ramps matched by a found ramp.
    n_extra : int
        Found ramps matching no truth ramp.
    n_agree : int
        Matched pairs whose statuses are equal.
    pairs : list of (str, str, str, str)
        ``(found ramp_id, truth ramp_id, found status, truth status)`` per match.
    """

    n_truth: int
    n_found: int
    n_extra: int
    n_agree: int
    pairs: list[tuple[str, str, str, str]] = field(default_factory=list)

    def line(self) -> str:
        """The comparison as one text line."""
        agree = (f"{self.n_agree}/{self.n_found} ({100.0 * self.n_agree / self.n_found:.0f} %)"
                 if self.n_found else "0/0")
        return (f"vs truth: found {self.n_found}/{self.n_truth} truth ramps, "
                f"{self.n_extra} extra detection(s); status agrees {agree} of the matched")


@dataclass(frozen=True)
class DemoResult:
    """What :func:`run_demo` wrote and found.

    Attributes
    ----------
    out_dir : Path
    gpkg : Path
        The inventory (``ramps.gpkg``).
    map_png : Path
        The static map (``ramps_map.png``).
    map_html : Path
        The offline web map (``ramps_map.html``), linking each ramp's report.
    reports_dir : Path
        One PDF report page per ramp (``reports/<ramp_id>.pdf``, ``all.pdf``).
    truth_gpkg : Path
        The designed ramps (``truth.gpkg``, layer ``truth_ramps``).
    tiles : list of Path
        The tiles that were assessed.
    counts : dict of str to int
        Ramps of the GeoPackage by status (every status of :data:`STATUS_ORDER`).
    truth : TruthComparison
    summary : RunSummary
        What the assess run did.
    synth_s, assess_s, map_s, elapsed_s : float
        Seconds per step and in all.
    """

    out_dir: Path
    gpkg: Path
    map_png: Path
    map_html: Path
    reports_dir: Path
    truth_gpkg: Path
    tiles: list[Path]
    counts: dict[str, int]
    truth: TruthComparison
    summary: object
    synth_s: float
    assess_s: float
    map_s: float
    elapsed_s: float

    @property
    def exit_code(self) -> int:
        """The assess run's exit code (1 when a tile failed)."""
        return int(getattr(self.summary, "exit_code", 0))

    def status_line(self) -> str:
        """The ramps by status as one text line."""
        n = sum(self.counts.values())
        parts = ", ".join(f"{self.counts.get(s, 0)} {s}" for s in STATUS_ORDER)
        return f"ramps: {n} ({parts})"

    def lines(self) -> list[str]:
        """Where to look and what was found, as text lines."""
        return [
            f"inventory: {self.gpkg} (layers ramps, corners, measure_lines, detections, "
            "ramp_figures, tiles)",
            f"map:       {self.map_png} (static), {self.map_html} (web map, offline)",
            f"reports:   {self.reports_dir} (one PDF page per ramp)",
            f"truth:     {self.truth_gpkg} (layer {_TRUTH_LAYER})",
            self.status_line(),
            self.truth.line(),
            f"time {self.elapsed_s:.1f}s (synth {self.synth_s:.1f}s, assess {self.assess_s:.1f}s, "
            f"map {self.map_s:.1f}s)",
        ]


def status_counts(ramps) -> dict[str, int]:
    """Ramps by status, every status of :data:`STATUS_ORDER` present (others appended).

    Parameters
    ----------
    ramps : GeoDataFrame
        A ``ramps`` layer.

    Returns
    -------
    dict of str to int
    """
    c = Counter(str(s) for s in ramps["status"]) if len(ramps) else Counter()
    out = {s: int(c.pop(s, 0)) for s in STATUS_ORDER}
    out.update({s: int(n) for s, n in sorted(c.items())})
    return out


def _unit_m(crs) -> float:
    try:
        return float(crs.axis_info[0].unit_conversion_factor)
    except (AttributeError, IndexError, TypeError):
        return 1.0


def compare_with_truth(ramps, truth, *, max_distance_m: float = MATCH_DISTANCE_M
                       ) -> TruthComparison:
    """Match found ramps to truth ramps by location and compare their statuses.

    Pairs are taken greedily by centre distance; a pair counts when the outlines
    overlap or the centres lie within *max_distance_m*; each ramp is used once.

    Parameters
    ----------
    ramps : GeoDataFrame
        The ``ramps`` layer of an inventory.
    truth : GeoDataFrame
        The ``truth_ramps`` layer (reprojected to the ramps' CRS when it differs).
    max_distance_m : float
        Largest centre distance of a match, metres.

    Returns
    -------
    TruthComparison
    """
    if len(ramps) and len(truth) and ramps.crs is not None and truth.crs is not None \
            and truth.crs != ramps.crs:
        truth = truth.to_crs(ramps.crs)
    tol = max_distance_m / _unit_m(ramps.crs if ramps.crs is not None else truth.crs)
    cands = []
    for i, g in enumerate(ramps.geometry):
        if g is None or g.is_empty:  # no outline (e.g. qc_failed): its lon / lat point
            g = _lonlat_point(ramps.iloc[i], ramps.crs)
            if g is None:
                continue
        c = g.centroid
        for j, h in enumerate(truth.geometry):
            d = c.distance(h.centroid)
            if d <= tol or g.intersects(h):
                cands.append((d, i, j))
    used_r, used_t, pairs = set(), set(), []
    for _, i, j in sorted(cands):
        if i in used_r or j in used_t:
            continue
        used_r.add(i)
        used_t.add(j)
        pairs.append((str(ramps["ramp_id"].iloc[i]), str(truth["ramp_id"].iloc[j]),
                      str(ramps["status"].iloc[i]), str(truth["status"].iloc[j])))
    return TruthComparison(
        n_truth=len(truth), n_found=len(pairs), n_extra=len(ramps) - len(pairs),
        n_agree=sum(1 for p in pairs if p[2] == p[3]), pairs=pairs,
    )


def _lonlat_point(row, crs):
    """The ramp's ``lon`` / ``lat`` as a point in *crs*, or ``None`` when unknown."""
    import math

    from pyproj import Transformer
    from shapely.geometry import Point

    lon, lat = row.get("lon"), row.get("lat")
    if crs is None or lon is None or lat is None or not (math.isfinite(lon)
                                                         and math.isfinite(lat)):
        return None
    x, y = Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform(lon, lat)
    return Point(x, y)


def draw_map(ramps, tiles, out_png: str | os.PathLike, *, truth=None, labels: bool = True,
             title: str | None = None, dpi: int = 150) -> Path:
    """Draw ramps coloured by status over the tile footprints into a PNG.

    Parameters
    ----------
    ramps : GeoDataFrame
        The ``ramps`` layer.
    tiles : GeoDataFrame
        The ``tiles`` layer (footprints).
    out_png : path
    truth : GeoDataFrame, optional
        Truth outlines, drawn as thin dotted black lines.
    labels : bool
        Write each ramp's ``ramp_id`` next to it.
    title : str, optional
    dpi : int

    Returns
    -------
    Path
        *out_png*.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.patches import Polygon as MplPolygon

    out_png = Path(out_png)
    fig = Figure(figsize=(9, 9))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)

    def rings(geom):
        parts = getattr(geom, "geoms", [geom])
        return [list(p.exterior.coords) for p in parts if not p.is_empty]

    for g, src in zip(tiles.geometry, tiles["source"], strict=True):
        if g is None or g.is_empty:
            continue
        for ring in rings(g):
            ax.add_patch(MplPolygon(ring, closed=True, fill=False, ec="#4a6fa5", lw=1.0,
                                    ls="--", zorder=1))
        c = g.centroid
        ax.annotate(str(src).removesuffix(".laz"), (c.x, c.y), ha="center", va="center",
                    fontsize=7, color="#4a6fa5", alpha=0.8, zorder=1)
    if truth is not None:
        for g in truth.geometry:
            for ring in rings(g):
                ax.add_patch(MplPolygon(ring, closed=True, fill=False, ec="black", lw=0.8,
                                        ls=":", zorder=2))
    counts = status_counts(ramps)
    for g, status, rid in zip(ramps.geometry, ramps["status"], ramps["ramp_id"], strict=True):
        color = STATUS_COLORS.get(str(status), "#9467bd")
        for ring in rings(g):
            ax.add_patch(MplPolygon(ring, closed=True, fc=color, ec=color, alpha=0.55, lw=2.0,
                                    zorder=3))
        c = g.centroid
        ax.plot([c.x], [c.y], marker="o", ms=9, mfc=color, mec="black", mew=0.6, zorder=4)
        if labels:
            ax.annotate(str(rid), (c.x, c.y), xytext=(6, 6), textcoords="offset points",
                        fontsize=7, zorder=5)
    handles = [Patch(fc=STATUS_COLORS.get(s, "#9467bd"), ec="black", lw=0.5,
                     label=f"{s} ({counts[s]})") for s in counts]
    handles.append(Line2D([], [], color="#4a6fa5", ls="--", label=f"tile ({len(tiles)})"))
    if truth is not None:
        handles.append(Line2D([], [], color="black", ls=":", label=f"truth ({len(truth)})"))
    ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)
    bounds = [f.total_bounds for f in (tiles, ramps) if len(f)]
    if bounds:
        xmin = min(b[0] for b in bounds)
        ymin = min(b[1] for b in bounds)
        xmax = max(b[2] for b in bounds)
        ymax = max(b[3] for b in bounds)
        pad = 0.03 * max(xmax - xmin, ymax - ymin, 1.0)
        ax.set_xlim(xmin - pad, xmax + pad)
        ax.set_ylim(ymin - pad, ymax + pad)
    ax.set_aspect("equal")
    crs = ramps.crs if ramps.crs is not None else tiles.crs
    unit = "units"
    name = ""
    if crs is not None:
        try:
            unit = crs.axis_info[0].unit_name
        except (AttributeError, IndexError):
            pass
        name = crs.to_string()
    ax.set_xlabel(f"easting ({unit}) {name}".strip())
    ax.set_ylabel(f"northing ({unit})")
    ax.ticklabel_format(useOffset=False, style="plain")
    ax.tick_params(labelsize=7)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_title(title or f"{sum(counts.values())} curb ramps by status")
    fig.tight_layout()
    fig.savefig(out_png, dpi=dpi)
    return out_png


def run_demo(
    out_dir: str | os.PathLike,
    *,
    n_tiles: int = DEFAULT_TILES,
    seed: int = DEFAULT_SEED,
    workers: int | None = None,
    progress: bool = True,
    labeled: bool = False,
    tile_size_m: float = DEFAULT_TILE_SIZE_M,
    scanner=None,
) -> DemoResult:
    """Scan a synthetic neighbourhood, assess it, map it and compare it with the truth.

    Writes into *out_dir*: the synthetic scene (``tile_NNN.laz``,
    ``tile_NNN_unlabeled.laz``, ``truth.gpkg``, ``ramps.json``, ``crops/``), the
    inventory ``ramps.gpkg`` (always rewritten), the map ``ramps_map.png``, the offline
    web map ``ramps_map.html`` and the reports ``reports/<ramp_id>.pdf``.

    Parameters
    ----------
    out_dir
        Output folder (created if missing).
    n_tiles
        Adjacent tiles of the scene.
    seed
        Seed of the scene and scan.
    workers
        Processes of the assess run (default: the CPU count).
    progress
        Show progress bars.
    labeled
        Assess the *labeled* tiles with their classification as labels (no model runs)
        instead of the unlabeled ones with the shipped detector and segmenter.
    tile_size_m
        Tile edge, metres.
    scanner : ScannerConfig, optional
        Scanner parameters of the scene (default: the generator's).

    Returns
    -------
    DemoResult

    Raises
    ------
    InputDataError, CRSError, OutputError
        Bad arguments or an unwritable folder.
    """
    import geopandas as gpd

    from rampgis.gis.read import read_layer, read_ramps
    from rampgis.pipeline.run import assess
    from rampgis.synth.generate import generate_scene

    if workers is not None and workers < 1:
        raise InputDataError(f"--workers must be at least 1, got {workers}")
    t0 = time.perf_counter()
    out = Path(out_dir)
    scene = generate_scene(out, n_tiles=int(n_tiles), seed=int(seed),
                           tile_size_m=float(tile_size_m), progress=progress, scanner=scanner)
    t1 = time.perf_counter()
    tiles = list(scene.tiles if labeled else scene.unlabeled_tiles)
    gpkg = out / "ramps.gpkg"
    summary = assess(tiles, gpkg, workers=workers, labels_from_classification=bool(labeled),
                     overwrite=True, progress=progress)
    t2 = time.perf_counter()
    ramps = read_ramps(gpkg)
    footprints = read_layer(gpkg, "tiles")
    truth = gpd.read_file(scene.truth_gpkg, layer=_TRUTH_LAYER)
    comparison = compare_with_truth(ramps, truth)
    png = draw_map(ramps, footprints, out / "ramps_map.png", truth=truth,
                   title=f"rampgis demo: {len(tiles)} tile(s), seed {seed}, "
                         f"{len(ramps)} ramp(s) found")
    from rampgis.report import report_all
    from rampgis.webmap.build import build_map

    reports = out / "reports"
    report_all(gpkg, reports, progress=progress)
    html = build_map(gpkg, out / "ramps_map.html", reports_dir=reports)
    t3 = time.perf_counter()
    log.info("demo: %s", comparison.line())
    return DemoResult(
        out_dir=out, gpkg=gpkg, map_png=png, map_html=html, reports_dir=reports,
        truth_gpkg=scene.truth_gpkg, tiles=tiles,
        counts=status_counts(ramps), truth=comparison, summary=summary,
        synth_s=t1 - t0, assess_s=t2 - t1, map_s=t3 - t2, elapsed_s=t3 - t0,
    )
