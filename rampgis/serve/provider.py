"""A read-only pygeoapi feature provider over one layer of a rampgis inventory.

The layer is read once per file version (path, size and modification time) with
:func:`rampgis.gis.read.read_layer`, reprojected to WGS84 longitude / latitude (CRS84,
the default CRS of OGC API – Features) and kept in memory; an inventory of thousands of
ramps is a few megabytes. Queries follow the OGC API:

- ``properties``: equality on a field (``status=non_compliant``; booleans accept
  ``true``/``false``/``1``/``0``; numbers compare as numbers);
- ``bbox``: WGS84; for ``ramps`` a ramp is inside when its outline's centroid is (the
  rule of ``rampgis query --bbox``), for other layers when its geometry intersects;
- ``offset`` / ``limit`` page through the features in file order, ``sortby`` sorts;
- ``resulttype=hits`` counts.

Writing is refused: ``create``, ``update`` and ``delete`` raise.
"""

from __future__ import annotations

import functools
import json
import logging
import math
from pathlib import Path

import numpy as np
import pandas as pd
from pygeoapi.provider.base import BaseProvider

__all__ = ["InventoryProvider", "load_layer", "ID_FIELDS"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: The identifier of each layer's features (others use their row number ``fid``).
ID_FIELDS: dict[str, str] = {"ramps": "ramp_id", "detections": "det_id", "tiles": "source"}


@functools.lru_cache(maxsize=16)
def _load(path: str, layer: str, size: int, mtime_ns: int):
    from rampgis.gis.read import read_layer

    df = read_layer(path, layer)
    src_crs = df.crs
    wgs = df.to_crs("EPSG:4326") if df.crs is not None else df
    wgs = wgs.reset_index(drop=True)
    wgs.insert(0, "fid", np.arange(1, len(wgs) + 1))
    return wgs, src_crs, df.reset_index(drop=True)


def load_layer(path: str | Path, layer: str):
    """``(wgs84_frame, source_crs, source_frame)`` of *layer*, cached per file version."""
    p = Path(path)
    st = p.stat()
    return _load(str(p.resolve()), layer, st.st_size, st.st_mtime_ns)


def _jsonable(v):
    if v is None:
        return None
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if v is pd.NA or v is pd.NaT:
        return None
    return v


class InventoryProvider(BaseProvider):
    """pygeoapi provider: ``data`` is the GeoPackage, ``table`` the layer name."""

    def __init__(self, provider_def: dict):
        super().__init__(provider_def)
        self.layer = provider_def.get("table") or provider_def.get("layer") or "ramps"
        self.id_field = provider_def.get("id_field") or ID_FIELDS.get(self.layer, "fid")
        self._frame, self._src_crs, self._src = load_layer(self.data, self.layer)
        self.get_fields()

    # ------------------------------------------------------------------ schema

    def get_fields(self) -> dict:
        if not self._fields:
            for name, dtype in self._frame.drop(columns=self._frame.geometry.name).dtypes.items():
                if pd.api.types.is_bool_dtype(dtype):
                    t = "boolean"
                elif pd.api.types.is_integer_dtype(dtype):
                    t = "integer"
                elif pd.api.types.is_numeric_dtype(dtype):
                    t = "number"
                else:
                    t = "string"
                self._fields[str(name)] = {"type": t}
        return self._fields

    # ------------------------------------------------------------------ reading

    def _match(self, name: str, value: str) -> pd.Series:
        from pygeoapi.provider.base import ProviderInvalidQueryError

        col = self._frame[name]
        kind = self._fields.get(name, {}).get("type")
        if kind == "boolean":
            text = str(value).strip().lower()
            if text not in ("true", "false", "1", "0"):
                raise ProviderInvalidQueryError(user_msg=f"{name} is true or false")
            return col.astype(bool) == (text in ("true", "1"))
        if kind in ("integer", "number"):
            try:
                num = float(value)
            except ValueError:
                raise ProviderInvalidQueryError(user_msg=f"{name} is a number") from None
            return pd.Series(np.isclose(col.astype(float).to_numpy(), num, rtol=0,
                                        atol=1e-9), index=col.index)
        return col.astype(object).map(lambda v: v is not None and str(v) == str(value))

    def _selected(self, bbox, properties) -> np.ndarray:
        keep = np.ones(len(self._frame), dtype=bool)
        for name, value in properties or []:
            if name in self._frame.columns:
                keep &= self._match(name, value).fillna(False).to_numpy(dtype=bool)
        if bbox:
            minx, miny, maxx, maxy = (float(v) for v in bbox[:4])
            if self.layer == "ramps" and self._src_crs is not None:
                from rampgis.gis.query import select_ramps

                sel = select_ramps(self._src, bbox_lonlat=(minx, miny, maxx, maxy))
                inside = np.zeros(len(self._src), dtype=bool)
                inside[sel.index.to_numpy()] = True
                keep &= inside
            else:
                from shapely.geometry import box

                keep &= self._frame.geometry.intersects(box(minx, miny, maxx, maxy)) \
                    .to_numpy(dtype=bool)
        return keep

    def _feature(self, i: int, skip_geometry: bool = False,
                 select_properties=()) -> dict:
        row = self._frame.iloc[i]
        geom_name = self._frame.geometry.name
        props = {k: _jsonable(row[k]) for k in self._frame.columns if k != geom_name}
        if select_properties:
            props = {k: v for k, v in props.items()
                     if k in set(select_properties) | {self.id_field}}
        geom = row[geom_name]
        ident = props.get(self.id_field)
        return {
            "type": "Feature",
            "id": ident if ident is not None else int(row["fid"]),
            "geometry": None if skip_geometry or geom is None else json.loads(
                _to_geojson(geom)),
            "properties": props,
        }

    def query(self, offset=0, limit=10, resulttype="results", bbox=None, datetime_=None,
              properties=None, sortby=None, select_properties=None, skip_geometry=False,
              q=None, **kwargs) -> dict:
        """Features of the layer matching *properties* and *bbox*, one page of them."""
        keep = self._selected(bbox, properties)
        idx = np.flatnonzero(keep)
        for s in reversed(sortby or []):
            name = s.get("property")
            if name in self._frame.columns:
                vals = self._frame[name].iloc[idx]
                order = np.argsort(vals.to_numpy(), kind="stable")
                if s.get("order") == "-":
                    order = order[::-1]
                idx = idx[order]
        out = {"type": "FeatureCollection", "features": [], "numberMatched": int(len(idx))}
        if resulttype == "hits":
            return out
        page = idx[int(offset): int(offset) + int(limit)]
        out["features"] = [self._feature(int(i), skip_geometry, select_properties or ())
                           for i in page]
        out["numberReturned"] = len(out["features"])
        return out

    def get(self, identifier, **kwargs) -> dict:
        """One feature by its identifier."""
        from pygeoapi.provider.base import ProviderItemNotFoundError

        col = self._frame[self.id_field].astype(str)
        hits = np.flatnonzero(col.to_numpy() == str(identifier))
        if not len(hits):
            raise ProviderItemNotFoundError(user_msg=f"no {self.layer} item {identifier}")
        return self._feature(int(hits[0]))

    # ------------------------------------------------------------------ writing

    def _read_only(self, *args, **kwargs):
        from pygeoapi.provider.base import ProviderInvalidQueryError

        raise ProviderInvalidQueryError(user_msg="this rampgis inventory is served read-only")

    create = update = delete = _read_only

    def __repr__(self) -> str:
        return f"<InventoryProvider {self.data}:{self.layer}>"


def _to_geojson(geom) -> str:
    import shapely

    return shapely.to_geojson(geom)
