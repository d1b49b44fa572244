"""Building footprints: read GeoJSON / shapefile / CSV-of-polygons, repair, report.

Open-data footprints are not validated (the seed paper, section 5.3): rings are
self-intersecting, duplicated, not closed, have a handful of vertices or none.
Every such problem is repaired when it can be (``shapely.make_valid``, parts split,
slivers dropped) and always *reported* in :attr:`FootprintSet.problems`; a file
with no usable polygon at all raises :class:`~pcrecon.errors.CorruptFile`.
Nothing here crashes on a bad polygon.

Supported inputs
----------------
``.geojson`` / ``.json``
    FeatureCollection, Feature or bare geometry; Polygon and MultiPolygon.
``.csv``
    One polygon per row, in a column named ``polygon`` (JSON list of ``[x, y]``
    pairs, as in the BAG demo file), ``wkt`` or ``geometry`` (WKT).
``.shp``
    Through the ``pyshp`` reader (``import shapefile``) when it is installed.
``.wkt``
    One WKT polygon per line.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from pcrecon.errors import CorruptFile, InputFileNotFound, MissingDependency, UnsupportedFormat

#: polygons smaller than this (m^2) after repair are slivers and are dropped.
MIN_AREA = 0.5


@dataclass(frozen=True)
class Footprint:
    """One repaired building footprint.

    Attributes
    ----------
    index : int
        Position in :attr:`FootprintSet.footprints` (the building id used everywhere).
    name : str
        Identifier from the file (``id`` property, row number, ...); parts of a
        split multipolygon get ``name#k``.
    polygon : shapely.Polygon
        Valid polygon in the cloud's global XY (metres), may have holes.
    repaired : bool
        Whether the input geometry had to be changed.
    """

    index: int
    name: str
    polygon: object
    repaired: bool = False

    @property
    def exterior(self) -> np.ndarray:
        """Exterior ring vertices, (k, 2) float64, closed ring without the repeat."""
        return np.asarray(self.polygon.exterior.coords)[:-1]


@dataclass(frozen=True)
class FootprintSet:
    """Footprints plus the list of problems found while reading them."""

    footprints: tuple[Footprint, ...]
    problems: tuple[str, ...] = ()
    source: str | None = None

    def __len__(self) -> int:
        return len(self.footprints)

    def polygons(self) -> list:
        return [f.polygon for f in self.footprints]

    def bounds(self) -> np.ndarray:
        """(2, 2) float64 ``[[xmin, ymin], [xmax, ymax]]`` of all footprints."""
        b = np.array([f.polygon.bounds for f in self.footprints])
        return np.array([[b[:, 0].min(), b[:, 1].min()], [b[:, 2].max(), b[:, 3].max()]])

    def translated(self, dx: float, dy: float) -> "FootprintSet":
        """Same footprints shifted by (dx, dy) metres (to a cloud's local frame)."""
        import shapely

        fps = tuple(
            Footprint(f.index, f.name, shapely.transform(f.polygon, lambda c: c + [dx, dy]), f.repaired)
            for f in self.footprints
        )
        return FootprintSet(fps, self.problems, self.source)


# --------------------------------------------------------------------------- repair
def repair_polygon(geom, name: str = "?", min_area: float = MIN_AREA) -> tuple[list, list[str]]:
    """Make one input geometry into zero or more valid polygons.

    Parameters
    ----------
    geom : shapely geometry or None
    name : str
        Used in problem messages.
    min_area : float
        Parts smaller than this (m^2) are dropped as slivers.

    Returns
    -------
    polygons : list of shapely.Polygon
        Valid, oriented (exterior counter-clockwise), duplicate vertices removed.
    problems : list of str
        One human-readable line per repair or rejection.
    """
    import shapely
    from shapely.geometry import MultiPolygon, Polygon

    problems: list[str] = []
    if geom is None or geom.is_empty:
        return [], [f"footprint {name}: empty geometry, skipped"]
    if geom.geom_type not in ("Polygon", "MultiPolygon"):
        return [], [f"footprint {name}: {geom.geom_type} is not a polygon, skipped"]
    coords = shapely.get_coordinates(geom)
    if not np.isfinite(coords).all():
        return [], [f"footprint {name}: non-finite coordinates, skipped"]
    if not geom.is_valid:
        reason = shapely.is_valid_reason(geom)
        geom = shapely.make_valid(geom)
        problems.append(f"footprint {name}: invalid ({reason}), repaired with make_valid")
    parts = []
    if isinstance(geom, Polygon):
        parts = [geom]
    elif isinstance(geom, MultiPolygon):
        parts = list(geom.geoms)
    else:  # GeometryCollection from make_valid: keep its polygonal parts
        for g in getattr(geom, "geoms", []):
            if isinstance(g, Polygon):
                parts.append(g)
            elif isinstance(g, MultiPolygon):
                parts.extend(g.geoms)
    out = []
    for p in parts:
        if p.area < min_area:
            problems.append(f"footprint {name}: part of {p.area:.2f} m^2 is a sliver, dropped")
            continue
        p = shapely.orient_polygons(shapely.remove_repeated_points(p, 1e-6)) if hasattr(
            shapely, "orient_polygons") else shapely.geometry.polygon.orient(p)
        out.append(p)
    if len(out) > 1:
        problems.append(f"footprint {name}: {len(out)} disjoint parts, kept as separate footprints")
    return out, problems


def make_footprints(geoms: Iterable, names: Sequence[str] | None = None,
                    source: str | None = None, min_area: float = MIN_AREA) -> FootprintSet:
    """Repair a sequence of shapely geometries (or (k, 2) arrays) into a :class:`FootprintSet`.

    Overlapping footprints are kept (and reported); the partition merges them.
    """
    import shapely
    from shapely.geometry import Polygon

    fps: list[Footprint] = []
    problems: list[str] = []
    for i, g in enumerate(geoms):
        name = names[i] if names is not None else str(i)
        if isinstance(g, np.ndarray) or isinstance(g, (list, tuple)):
            try:
                arr = np.asarray(g, dtype=float)
                if arr.ndim != 2 or arr.shape[1] < 2 or len(arr) < 3:
                    problems.append(f"footprint {name}: needs >= 3 vertices of (x, y), got shape "
                                    f"{arr.shape}, skipped")
                    continue
                g = Polygon(arr[:, :2])
            except (ValueError, TypeError) as exc:
                problems.append(f"footprint {name}: unreadable coordinates ({exc}), skipped")
                continue
        polys, probs = repair_polygon(g, name, min_area)
        problems.extend(probs)
        orig_ok = len(probs) == 0
        for k, p in enumerate(polys):
            nm = name if len(polys) == 1 else f"{name}#{k}"
            fps.append(Footprint(len(fps), nm, p, repaired=not orig_ok))
    # Report overlaps (they are legal input, merged later into one RoI).
    if len(fps) > 1:
        tree = shapely.STRtree([f.polygon for f in fps])
        a, b = tree.query([f.polygon for f in fps], predicate="overlaps")
        seen = set()
        for i, j in zip(a.tolist(), b.tolist()):
            if i < j and (i, j) not in seen:
                seen.add((i, j))
                inter = fps[i].polygon.intersection(fps[j].polygon).area
                if inter > 1e-3:
                    problems.append(f"footprints {fps[i].name} and {fps[j].name} overlap by "
                                    f"{inter:.2f} m^2; they will share one region of influence")
    return FootprintSet(tuple(fps), tuple(problems), source)


# --------------------------------------------------------------------------- readers
def read_footprints(path: str | Path, min_area: float = MIN_AREA) -> FootprintSet:
    """Read building footprints from a file; format chosen by extension.

    Raises
    ------
    InputFileNotFound, UnsupportedFormat, CorruptFile, MissingDependency
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileNotFound(f"footprint file {path} does not exist or is not a file")
    ext = path.suffix.lower()
    if ext in (".geojson", ".json"):
        geoms, names = _read_geojson(path)
    elif ext == ".csv":
        geoms, names = _read_csv(path)
    elif ext == ".shp":
        geoms, names = _read_shp(path)
    elif ext == ".wkt":
        geoms, names = _read_wkt_lines(path)
    else:
        raise UnsupportedFormat(
            f"footprints {path}: extension '{ext}' not supported; expected .geojson/.json, "
            ".csv (column 'polygon' or 'wkt'), .shp (needs pyshp) or .wkt")
    fs = make_footprints(geoms, names, source=str(path), min_area=min_area)
    if len(fs) == 0:
        raise CorruptFile(
            f"footprints {path}: no usable polygon among {len(geoms)} records "
            f"({'; '.join(fs.problems[:3]) or 'file holds no geometry'})")
    return fs


def _shape(obj):
    from shapely.geometry import shape

    return shape(obj)


def _read_geojson(path: Path):
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CorruptFile(f"footprints {path}: not valid JSON ({exc})") from exc
    if not isinstance(doc, dict):
        raise CorruptFile(f"footprints {path}: expected a GeoJSON object, got {type(doc).__name__}")
    feats = []
    if doc.get("type") == "FeatureCollection":
        feats = doc.get("features") or []
    elif doc.get("type") == "Feature":
        feats = [doc]
    elif "coordinates" in doc:
        feats = [{"type": "Feature", "geometry": doc, "properties": {}}]
    else:
        raise CorruptFile(f"footprints {path}: no GeoJSON 'features' or 'coordinates' found")
    geoms, names = [], []
    for i, f in enumerate(feats):
        props = (f or {}).get("properties") or {}
        name = str(props.get("id", props.get("identificatie", f.get("id", i)) if isinstance(f, dict) else i))
        try:
            g = _shape(f["geometry"]) if f and f.get("geometry") else None
        except Exception as exc:  # shapely raises several types on malformed coordinates
            g = None
            name = f"{name} (unreadable: {exc})"
        geoms.append(g)
        names.append(name)
    return geoms, names


def _read_csv(path: Path):
    import shapely

    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise CorruptFile(f"footprints {path}: not a UTF-8 text CSV ({exc})") from exc
    csv.field_size_limit(1 << 30)
    reader = csv.DictReader(text.splitlines())
    cols = {c.lower().strip(): c for c in (reader.fieldnames or [])}
    key = next((cols[c] for c in ("polygon", "wkt", "geometry", "geom") if c in cols), None)
    if key is None:
        raise CorruptFile(
            f"footprints {path}: CSV needs a column 'polygon' (JSON list of [x, y]) or 'wkt'; "
            f"found columns {reader.fieldnames}")
    idcol = next((cols[c] for c in ("id", "identificatie", "name") if c in cols), None)
    geoms, names = [], []
    for i, row in enumerate(reader):
        name = str(row.get(idcol) if idcol else i)
        val = (row.get(key) or "").strip()
        g = None
        try:
            if val.startswith("["):
                arr = json.loads(val)
                # Accept a ring [[x, y], ...] or rings [[[x, y], ...], [hole...]].
                if arr and isinstance(arr[0], list) and arr[0] and isinstance(arr[0][0], list):
                    g = [np.asarray(r, float) for r in arr]
                    from shapely.geometry import Polygon
                    g = Polygon(g[0][:, :2], [h[:, :2] for h in g[1:]])
                else:
                    g = np.asarray(arr, dtype=float)
            elif val:
                g = shapely.from_wkt(val)
        except Exception as exc:  # malformed row: report, go on
            name = f"{name} (unreadable: {str(exc)[:60]})"
            g = None
        geoms.append(g)
        names.append(name)
    return geoms, names


def _read_shp(path: Path):
    try:
        import shapefile  # pyshp
    except ImportError as exc:
        raise MissingDependency(
            f"reading shapefile {path} needs the package 'pyshp' (pip install pyshp); "
            "or convert it to GeoJSON (ogr2ogr -f GeoJSON out.geojson in.shp)") from exc
    try:
        r = shapefile.Reader(str(path))
        geoms, names = [], []
        for i, sr in enumerate(r.iterShapeRecords()):
            gi = sr.shape.__geo_interface__
            geoms.append(_shape(gi) if gi.get("coordinates") else None)
            names.append(str(i))
        return geoms, names
    except Exception as exc:
        raise CorruptFile(f"footprints {path}: cannot read shapefile ({exc})") from exc


def _read_wkt_lines(path: Path):
    import shapely

    geoms, names = [], []
    for i, line in enumerate(path.read_text(encoding="utf-8").splitlines()):
        line = line.strip()
        if not line:
            continue
        try:
            geoms.append(shapely.from_wkt(line))
        except Exception:
            geoms.append(None)
        names.append(str(i))
    return geoms, names


def write_geojson(path: str | Path, footprints: FootprintSet) -> None:
    """Write footprints as a GeoJSON FeatureCollection (used by tests and the synth scenes)."""
    from shapely.geometry import mapping

    from pcrecon.io.atomic import atomic_path

    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"id": f.name}, "geometry": mapping(f.polygon)}
        for f in footprints.footprints]}
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(doc), encoding="utf-8")


__all__ = ["Footprint", "FootprintSet", "read_footprints", "make_footprints", "repair_polygon",
           "write_geojson", "MIN_AREA"]
