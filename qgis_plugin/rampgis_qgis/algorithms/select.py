"""Processing algorithm "Select ramps": the ``rampgis query`` filters, natively in QGIS.

Statuses any-of, failed features any-of (or all) among ``failed_features``, and a ramp is
inside an area (the polygons of a layer, an extent) when its outline's centroid is (on the
boundary counts); every filter given must hold. The selected ramps go to a new layer
and/or become the input layer's selection.
"""

from __future__ import annotations

from collections import deque

from qgis.core import (
    QgsCoordinateReferenceSystem,
    QgsCoordinateTransform,
    QgsFeatureRequest,
    QgsFeatureSink,
    QgsGeometry,
    QgsMapLayerStyle,
    QgsPointXY,
    QgsProcessing,
    QgsProcessingException,
    QgsProcessingLayerPostProcessorInterface,
    QgsProcessingOutputNumber,
    QgsProcessingOutputString,
    QgsProcessingParameterBoolean,
    QgsProcessingParameterEnum,
    QgsProcessingParameterExtent,
    QgsProcessingParameterFeatureSink,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterVectorLayer,
    QgsProcessingUtils,
    QgsProject,
    QgsRectangle,
)

from ..logic.selection import FEATURES, STATUSES, attribute_expression
from .base import RampgisAlgorithm

__all__ = ["SelectRampsAlgorithm", "anchor_point"]

_HELP = """Selects ramps of a rampgis <b>ramps</b> layer with the rules of \
<code>rampgis query</code>: a ramp is kept when its status is one of the <b>statuses</b>, \
it failed one of the <b>failed features</b> (every one of them with <b>All features</b>), \
and its outline's centroid lies in the <b>area</b> polygons and in the <b>extent</b> \
(boundary included). Filters left empty are not applied; every filter given must hold.

The result is a new layer (<b>Selected ramps</b>, styled like the input) and, with \
<b>Select on the input layer</b>, the input layer's selection."""

_BBOX_SEGMENTS = 64  # edges densified to 1/64 of the side, as the library does


def anchor_point(feature, lonlat_to_layer: QgsCoordinateTransform | None) -> QgsGeometry | None:
    """The point a spatial filter tests: outline centroid, else the ramp's ``lon`` / ``lat``."""
    geom = feature.geometry()
    if geom is not None and not geom.isNull() and not geom.isEmpty():
        return geom.centroid()
    if lonlat_to_layer is None:
        return None
    names = feature.fields().names()
    if "lon" not in names or "lat" not in names:
        return None
    try:
        lon, lat = float(feature["lon"]), float(feature["lat"])
    except (TypeError, ValueError):
        return None
    if lon != lon or lat != lat:  # NaN
        return None
    pt = lonlat_to_layer.transform(QgsPointXY(lon, lat))
    return QgsGeometry.fromPointXY(pt)


def _extent_polygon(rect: QgsRectangle, rect_crs, layer_crs, context) -> QgsGeometry:
    geom = QgsGeometry.fromRect(rect)
    side = max(rect.width(), rect.height())
    if side > 0:
        geom = geom.densifyByDistance(side / _BBOX_SEGMENTS)
    if rect_crs.isValid() and layer_crs.isValid() and rect_crs != layer_crs:
        geom.transform(QgsCoordinateTransform(rect_crs, layer_crs, context.transformContext()))
    return geom


#: Post-processors must outlive the algorithm: QGIS runs a clone of it and calls them
#: after the clone is gone. The last few are kept here.
_KEEP_POST_PROCESSORS: deque = deque(maxlen=64)


class _CopyStyle(QgsProcessingLayerPostProcessorInterface):
    """Gives the output layer the input layer's style once it is loaded."""

    def __init__(self, style: QgsMapLayerStyle) -> None:
        super().__init__()
        self.style = style

    def postProcessLayer(self, layer, context, feedback) -> None:  # noqa: N802
        if layer is not None and self.style.isValid():
            self.style.writeToLayer(layer)
            layer.triggerRepaint()


class SelectRampsAlgorithm(RampgisAlgorithm):
    """Ramps by status, failed feature and area, as ``rampgis query`` selects them."""

    INPUT = "INPUT"
    STATUS = "STATUS"
    FEATURES = "FEATURES"
    ALL_FEATURES = "ALL_FEATURES"
    WITHIN = "WITHIN"
    EXTENT = "EXTENT"
    SELECT = "SELECT_ON_INPUT"
    OUTPUT = "OUTPUT"

    _name = "selectramps"
    _display = "Select ramps"
    _help = _HELP

    def __init__(self) -> None:
        super().__init__()
        self._select: tuple[str, list[int]] | None = None
        self._style: QgsMapLayerStyle | None = None

    def initAlgorithm(self, config=None) -> None:  # noqa: D102, N802
        self.addParameter(QgsProcessingParameterVectorLayer(
            self.INPUT, "Ramps layer (rampgis inventory)", [QgsProcessing.TypeVectorPolygon]))
        self.addParameter(QgsProcessingParameterEnum(
            self.STATUS, "Statuses (any of)", options=list(STATUSES), allowMultiple=True,
            optional=True))
        self.addParameter(QgsProcessingParameterEnum(
            self.FEATURES, "Failed features (any of)", options=list(FEATURES),
            allowMultiple=True, optional=True))
        self.addParameter(QgsProcessingParameterBoolean(
            self.ALL_FEATURES, "All features: every listed feature failed", defaultValue=False))
        self.addParameter(QgsProcessingParameterFeatureSource(
            self.WITHIN, "Within the polygons of", [QgsProcessing.TypeVectorPolygon],
            optional=True))
        self.addParameter(QgsProcessingParameterExtent(
            self.EXTENT, "Within the extent (e.g. the map canvas extent)", optional=True))
        self.addParameter(QgsProcessingParameterBoolean(
            self.SELECT, "Select on the input layer", defaultValue=False))
        self.addParameter(QgsProcessingParameterFeatureSink(
            self.OUTPUT, "Selected ramps", QgsProcessing.TypeVectorPolygon, optional=True,
            createByDefault=True))
        self.addOutput(QgsProcessingOutputNumber("COUNT", "Ramps selected"))
        self.addOutput(QgsProcessingOutputString("RAMP_IDS", "ramp_id of the selected ramps "
                                                 "(comma-separated)"))

    def prepareAlgorithm(self, parameters, context, feedback) -> bool:  # noqa: N802, D102
        layer = self.parameterAsVectorLayer(parameters, self.INPUT, context)
        self._style = None
        if layer is not None:
            style = QgsMapLayerStyle()
            style.readFromLayer(layer)
            self._style = style
        return True

    def _area(self, parameters, context, layer_crs) -> QgsGeometry | None:
        source = self.parameterAsSource(parameters, self.WITHIN, context)
        if source is None:
            return None
        xform = QgsCoordinateTransform(source.sourceCrs(), layer_crs, context.transformContext())
        parts = []
        for f in source.getFeatures():
            g = f.geometry()
            if g is None or g.isNull() or g.isEmpty():
                continue
            g = QgsGeometry(g)
            if source.sourceCrs().isValid() and source.sourceCrs() != layer_crs:
                g.transform(xform)
            parts.append(g)
        if not parts:
            raise QgsProcessingException("no polygon in the area layer")
        return QgsGeometry.unaryUnion(parts)

    def processAlgorithm(self, parameters, context, feedback):  # noqa: D102, N802
        layer = self.parameterAsVectorLayer(parameters, self.INPUT, context)
        if layer is None:
            raise QgsProcessingException("no ramps layer")
        missing = [f for f in ("status", "failed_features") if layer.fields().indexOf(f) < 0]
        if missing:
            raise QgsProcessingException(f"{layer.name()} is not a rampgis ramps layer "
                                         f"(no field {', '.join(missing)})")
        statuses = [STATUSES[i] for i in self.enums_given(parameters, self.STATUS, context)]
        features = [FEATURES[i] for i in self.enums_given(parameters, self.FEATURES, context)]
        expr = attribute_expression(statuses, features,
                                    self.parameterAsBoolean(parameters, self.ALL_FEATURES,
                                                            context))
        crs = layer.crs()
        areas: list[QgsGeometry] = []
        area = self._area(parameters, context, crs)
        if area is not None:
            areas.append(area)
        rect = self.parameterAsExtent(parameters, self.EXTENT, context)
        if not rect.isNull():
            rect_crs = self.parameterAsExtentCrs(parameters, self.EXTENT, context)
            areas.append(_extent_polygon(rect, rect_crs, crs, context))
        if areas and crs.isGeographic():
            raise QgsProcessingException(f"the ramps layer is in a geographic CRS "
                                         f"({crs.description()}); spatial filters need the "
                                         "projected CRS rampgis writes")
        feedback.pushInfo(f"filter: {expr or 'none'}; {len(areas)} area filter(s)")
        request = QgsFeatureRequest()
        if expr:
            request.setFilterExpression(expr)
            request.setExpressionContext(self.createExpressionContext(parameters, context))
        lonlat = QgsCoordinateTransform(QgsCoordinateReferenceSystem("EPSG:4326"), crs,
                                        context.transformContext()) if areas else None
        engines = []
        for a in areas:
            eng = QgsGeometry.createGeometryEngine(a.constGet())
            eng.prepareGeometry()
            engines.append(eng)
        sink, dest_id = self.parameterAsSink(parameters, self.OUTPUT, context, layer.fields(),
                                             layer.wkbType(), crs)
        total = max(layer.featureCount(), 1)
        ids, ramp_ids = [], []
        has_id = layer.fields().indexOf("ramp_id") >= 0
        for n, feat in enumerate(layer.getFeatures(request)):
            if feedback.isCanceled():
                break
            if engines:
                pt = anchor_point(feat, lonlat)
                if pt is None or not all(e.intersects(pt.constGet()) for e in engines):
                    continue
            ids.append(feat.id())
            if has_id:
                ramp_ids.append(str(feat["ramp_id"]))
            if sink is not None:
                sink.addFeature(feat, QgsFeatureSink.FastInsert)
            feedback.setProgress(100.0 * (n + 1) / total)
        feedback.pushInfo(f"{len(ids)} ramp(s) selected")
        if self.parameterAsBoolean(parameters, self.SELECT, context):
            self._select = (layer.id(), ids)
        else:
            self._select = None
        results = {"COUNT": len(ids), "RAMP_IDS": ",".join(ramp_ids)}
        if sink is not None:
            results[self.OUTPUT] = dest_id
            if self._style is not None and context.willLoadLayerOnCompletion(dest_id):
                post = _CopyStyle(self._style)
                _KEEP_POST_PROCESSORS.append(post)
                context.layerToLoadOnCompletionDetails(dest_id).setPostProcessor(post)
        return results

    def postProcessAlgorithm(self, context, feedback):  # noqa: D102, N802
        if self._select is not None:
            layer_id, ids = self._select
            layer = QgsProcessingUtils.mapLayerFromString(layer_id, context)
            if layer is None and context.project() is not None:
                layer = context.project().mapLayer(layer_id)
            if layer is None:
                layer = QgsProject.instance().mapLayer(layer_id)
            if layer is not None:
                layer.selectByIds(ids)
        return {}
