"""Render a rampgis inventory as the plugin loads it in QGIS (styled layers) to a PNG.

Runs under QGIS's own Python, headless::

    QT_QPA_PLATFORM=offscreen /usr/bin/python3 qgis_plugin/tools/screenshot.py \\
        RAMPS.gpkg docs/qgis_styled.png [--ramps N] [--size 1400x900]

The layers are added by the plugin's :func:`rampgis_qgis.loading.load_inventory`
(styles from the file's ``layer_styles``); the view is the extent of the first *N*
ramps nearest the first one (default 4) grown by ``--margin`` CRS units, so outlines,
labels and measurement lines show.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gpkg", type=Path)
    ap.add_argument("png", type=Path)
    ap.add_argument("--ramps", type=int, default=4)
    ap.add_argument("--size", default="1400x900")
    ap.add_argument("--margin", type=float, default=3.0,
                    help="Margin around the ramps, in CRS units.")
    args = ap.parse_args(argv)

    from qgis.core import (
        QgsApplication,
        QgsMapRendererParallelJob,
        QgsMapSettings,
        QgsProject,
        QgsRectangle,
    )
    from qgis.PyQt.QtCore import QSize
    from qgis.PyQt.QtGui import QColor

    app = QgsApplication([], False)
    app.initQgis()
    try:
        from rampgis_qgis.loading import load_inventory

        project = QgsProject.instance()
        layers = load_inventory(args.gpkg, project)
        by_name = {lyr.name(): lyr for lyr in layers}
        ramps = by_name["ramps"]
        first = next(iter(ramps.getFeatures())).geometry().centroid().asPoint()
        near = sorted(ramps.getFeatures(),
                      key=lambda f: f.geometry().centroid().asPoint().distance(first))
        ext = QgsRectangle()
        ext.setMinimal()
        for f in near[:args.ramps]:
            ext.combineExtentWith(f.geometry().boundingBox())
        ext.grow(args.margin)
        w, h = (int(v) for v in args.size.lower().split("x"))
        settings = QgsMapSettings()
        order = [n for n in ("corners", "measure_lines", "ramps", "detections", "tiles")
                 if n in by_name]
        settings.setLayers([by_name[n] for n in order])
        settings.setDestinationCrs(ramps.crs())
        settings.setOutputSize(QSize(w, h))
        settings.setBackgroundColor(QColor(255, 255, 255))
        settings.setExtent(ext)
        job = QgsMapRendererParallelJob(settings)
        job.start()
        job.waitForFinished()
        image = job.renderedImage()
        args.png.parent.mkdir(parents=True, exist_ok=True)
        if not image.save(str(args.png), "PNG"):
            print(f"cannot write {args.png}", file=sys.stderr)
            return 2
        print(f"{args.png}: {', '.join(order)} of {args.gpkg}")
    finally:
        app.exitQgis()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
