"""The ground truth of a synthetic Manhattan scan: the record, its scores and its JSON.

:class:`GroundTruth` (frozen) holds the exact interior in the local frame of the cloud
(corners, edges, wall faces, openings, levels, stations, visibility); it converts frames,
matches found corners and openings, samples its surfaces and reads / writes versioned JSON.
:func:`pcrecon.synth.groundtruth.ground_truth` derives it from a scene.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pcrecon.errors import CorruptFile
from pcrecon.model import Level, Opening, WallFace
from pcrecon.synth.groundtruth_grid import _Grid

FORMAT = "pcrecon-synth-groundtruth"
VERSION = 1


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """Exact ground truth of a synthetic scan, in the local frame of its cloud.

    Parameters
    ----------
    scene : str
        Scene name.
    corners : (c, 3) float64, metres
        Corners of the interior polyhedron (true 3D corners only).
    edges : (e, 2, 3) float64
        Boundary edges of the interior polyhedron (wireframe), maximal straight runs.
    wall_faces : tuple of pcrecon.model.WallFace
        Vertical interior faces split into rectangles along vertical lines; corners
        bottom-left, bottom-right, top-right, top-left seen from inside; normal inward.
    openings : tuple of pcrecon.model.Opening
        Open doors and windows; corners on the room-side wall plane, same ordering.
    closed_doors : tuple of pcrecon.model.Opening
        Closed doors (the ground truth says: wall, not an opening).
    opening_info : tuple of dict
        Per opening (same order as ``openings`` then ``closed_doors``): name, kind, closed,
        width, height, sill (bottom above the floor in front of it), wall_id.
    levels : tuple of pcrecon.model.Level
        Floors and ceilings per elevation, with polygons (counter-clockwise from above).
    rotation : float, radians
        Rotation about Z from the room frame to the world.
    translation : (3,) float64
        World position of the room-frame origin.
    offset : (3,) float64
        Offset of the cloud's local frame: global = local + offset.
    interior_volume : float, m^3
    boxes_room : (b, 2, 3) float64
        The interior boxes in the room frame (``to_room`` maps local points there).
    stations : (k, 3) float64
        Scanner positions, local frame.
    objects : tuple of dict
        ``{"id", "name", "kind"}`` per scene object (index with the cloud's ``object_id``).
    scan : dict
        Scanner settings and seed used.
    corner_visible : (c,) bool or None
        Whether some station sees the corner (line of sight within the scanner's
        elevation range and max range); clutter can hide a floor corner.
    wall_visible : (f,) float or None
        Fraction of each wall face rectangle (10 cm grid) seen by some station.
        ``opening_info[i]["visible_fraction"]`` is the same for each opening.
    """

    scene: str
    corners: np.ndarray
    edges: np.ndarray
    wall_faces: tuple
    openings: tuple
    closed_doors: tuple
    opening_info: tuple
    levels: tuple
    rotation: float
    translation: np.ndarray
    offset: np.ndarray
    interior_volume: float
    boxes_room: np.ndarray
    stations: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    objects: tuple = ()
    scan: dict = field(default_factory=dict)
    corner_visible: np.ndarray | None = None
    wall_visible: np.ndarray | None = None

    # ---------------------------------------------------------- frames
    def to_room(self, xyz: np.ndarray) -> np.ndarray:
        """Local points (..., 3) to the room frame (axis-aligned interior)."""
        q = np.asarray(xyz, dtype=np.float64)
        shift = self.translation - self.offset
        x, y, z = q[..., 0] - shift[0], q[..., 1] - shift[1], q[..., 2] - shift[2]
        c, s = np.cos(self.rotation), np.sin(self.rotation)
        return np.stack([c * x + s * y, -s * x + c * y, z], axis=-1)

    def to_local(self, p: np.ndarray) -> np.ndarray:
        """Room-frame points (..., 3) to the local frame of the cloud."""
        return _room_to_local(np.asarray(p, float), self.rotation, self.translation - self.offset)

    def inside(self, xyz: np.ndarray, eps: float = 0.0) -> np.ndarray:
        """Whether local points (..., 3) are inside the interior grown by ``eps`` metres."""
        from pcrecon.synth.scenes_spec import inside_boxes

        return inside_boxes(self.boxes_room, self.to_room(xyz), eps)

    def object_kinds(self) -> np.ndarray:
        """(n_objects,) str kinds; ``gt.object_kinds()[cloud.attributes["object_id"]]``."""
        return np.array([o["kind"] for o in self.objects], dtype=object)

    def all_openings(self) -> tuple:
        """Open and closed openings, in ``opening_info`` order."""
        return tuple(self.openings) + tuple(self.closed_doors)

    # ---------------------------------------------------------- comparisons
    def nearest_corner_distances(self, found: np.ndarray) -> np.ndarray:
        """Distance from every true corner to the nearest found corner, (c,) metres (inf if none)."""
        found = np.asarray(found, float).reshape(-1, 3)
        if len(found) == 0:
            return np.full(len(self.corners), np.inf)
        from scipy.spatial import cKDTree

        return cKDTree(found).query(self.corners)[0]

    def match_corners(self, found: np.ndarray, tol: float = 0.10) -> dict:
        """Compare found corners (f, 3) with the true ones.

        Returns
        -------
        dict
            ``recall`` (true corners with a found one within ``tol``), ``precision``
            (found corners with a true one within ``tol``), ``rmse`` and ``max`` of the
            true-to-nearest-found distances over the matched true corners, ``distances`` (c,).
        """
        from scipy.spatial import cKDTree

        found = np.asarray(found, float).reshape(-1, 3)
        d = self.nearest_corner_distances(found)
        ok = d <= tol
        if len(found):
            back = cKDTree(self.corners).query(found)[0]
            precision = float((back <= tol).mean())
        else:
            precision = 0.0
        return {
            "recall": float(ok.mean()) if len(d) else 1.0,
            "precision": precision,
            "rmse": float(np.sqrt(np.mean(d[ok] ** 2))) if ok.any() else float("inf"),
            "max": float(d[ok].max()) if ok.any() else float("inf"),
            "distances": d,
        }

    def match_openings(self, found, tol: float = 0.10) -> dict:
        """Match found openings (objects with ``kind`` and ``corners`` (4, 3)) to the true ones.

        The distance between two openings is the larger of the two directed Hausdorff
        distances between their corner sets (so corner order does not matter).  True
        openings are matched greedily, closest pairs first, within ``tol``; a matched pair
        of different kinds counts as a ``kind_error`` and not as a match.

        Returns
        -------
        dict
            ``recall``, ``precision`` (of same-kind matches), ``pairs`` [(true index, found
            index, corner distance)], ``kind_errors``, ``max_corner_error`` over the pairs.
        """
        true = list(self.openings)
        found = list(found)
        cand = []
        for ti, t in enumerate(true):
            tc = np.asarray(t.corners, float)
            for fj, f in enumerate(found):
                fc = np.asarray(f.corners, float).reshape(-1, 3)
                d = np.linalg.norm(tc[:, None, :] - fc[None, :, :], axis=2)
                h = max(d.min(axis=1).max(), d.min(axis=0).max())
                if h <= tol:
                    cand.append((h, ti, fj))
        used_t, used_f, pairs, kind_err = set(), set(), [], 0
        for h, ti, fj in sorted(cand):
            if ti in used_t or fj in used_f:
                continue
            used_t.add(ti)
            used_f.add(fj)
            if found[fj].kind != true[ti].kind:
                kind_err += 1
            else:
                pairs.append((ti, fj, float(h)))
        return {
            "recall": len(pairs) / len(true) if true else 1.0,
            "precision": len(pairs) / len(found) if found else (1.0 if not true else 0.0),
            "pairs": pairs,
            "kind_errors": kind_err,
            "max_corner_error": max((p[2] for p in pairs), default=float("nan")),
        }

    def surface_points(self, spacing: float = 0.05) -> np.ndarray:
        """Points on the boundary of the interior solid on a ``spacing`` grid, (m, 3) local.

        Openings are *not* holes here (the interior solid is closed), which is what a
        reconstructed solid is compared against (ISPRS-style completeness/correctness).
        """
        g = _Grid(self.boxes_room)
        pts = []
        for a in range(3):
            b, d = [x for x in range(3) if x != a]
            for i, _sign, mask in g.faces(a):
                for jb, jd in np.argwhere(mask):
                    lb, hb = g.c[b][jb], g.c[b][jb + 1]
                    ld, hd = g.c[d][jd], g.c[d][jd + 1]
                    ub = np.arange(lb + spacing / 2, hb, spacing)
                    ud = np.arange(ld + spacing / 2, hd, spacing)
                    if len(ub) == 0 or len(ud) == 0:
                        continue
                    U, D = np.meshgrid(ub, ud, indexing="ij")
                    p = np.empty((U.size, 3))
                    p[:, a] = g.c[a][i]
                    p[:, b] = U.ravel()
                    p[:, d] = D.ravel()
                    pts.append(p)
        return self.to_local(np.vstack(pts)) if pts else np.zeros((0, 3))

    # ---------------------------------------------------------- json
    def to_dict(self) -> dict:
        def face(f):
            return {"id": int(f.id), "corners": _l(f.corners), "normal": _l(f.normal)}

        def op(o):
            return {"kind": o.kind, "wall_id": int(o.wall_id), "corners": _l(o.corners)}

        return {
            "format": FORMAT,
            "version": VERSION,
            "scene": self.scene,
            "frame": "local frame of the scanned cloud; global = local + offset",
            "units": "metres, radians",
            "rotation": float(self.rotation),
            "translation": _l(self.translation),
            "offset": _l(self.offset),
            "interior_volume": float(self.interior_volume),
            "corners": _l(self.corners),
            "edges": _l(self.edges),
            "wall_faces": [face(f) for f in self.wall_faces],
            "openings": [op(o) for o in self.openings],
            "closed_doors": [op(o) for o in self.closed_doors],
            "opening_info": list(self.opening_info),
            "levels": [{"kind": lv.kind, "elevation": float(lv.elevation),
                        "polygons": [_l(p) for p in lv.polygons]} for lv in self.levels],
            "boxes_room": _l(self.boxes_room),
            "stations": _l(self.stations),
            "objects": list(self.objects),
            "scan": dict(self.scan),
            "corner_visible": None if self.corner_visible is None else [bool(b) for b in self.corner_visible],
            "wall_visible": None if self.wall_visible is None else _l(self.wall_visible),
        }

    def to_json(self, path: str | os.PathLike | None = None) -> str:
        """JSON text (versioned); also written atomically to ``path`` when given."""
        text = json.dumps(self.to_dict(), indent=1)
        if path is not None:
            from pcrecon.io.atomic import atomic_path

            with atomic_path(path) as tmp:
                Path(tmp).write_text(text)
        return text

    @classmethod
    def from_dict(cls, d: dict, source: str = "ground truth") -> "GroundTruth":
        if d.get("format") != FORMAT:
            raise CorruptFile(f"{source}: not a pcrecon synthetic ground truth (format={d.get('format')!r})")
        if int(d.get("version", -1)) > VERSION:
            raise CorruptFile(f"{source}: ground-truth version {d.get('version')} is newer than supported {VERSION}")
        try:
            a = np.asarray
            return cls(
                scene=d["scene"],
                corners=a(d["corners"], float).reshape(-1, 3),
                edges=a(d["edges"], float).reshape(-1, 2, 3),
                wall_faces=tuple(WallFace(f["id"], a(f["corners"], float), a(f["normal"], float))
                                 for f in d["wall_faces"]),
                openings=tuple(Opening(o["kind"], o["wall_id"], a(o["corners"], float)) for o in d["openings"]),
                closed_doors=tuple(Opening(o["kind"], o["wall_id"], a(o["corners"], float))
                                   for o in d["closed_doors"]),
                opening_info=tuple(d["opening_info"]),
                levels=tuple(Level(lv["kind"], float(lv["elevation"]),
                                   tuple(a(p, float).reshape(-1, 3) for p in lv["polygons"]))
                             for lv in d["levels"]),
                rotation=float(d["rotation"]),
                translation=a(d["translation"], float),
                offset=a(d["offset"], float),
                interior_volume=float(d["interior_volume"]),
                boxes_room=a(d["boxes_room"], float).reshape(-1, 2, 3),
                stations=a(d["stations"], float).reshape(-1, 3),
                objects=tuple(d.get("objects", ())),
                scan=dict(d.get("scan", {})),
                corner_visible=None if d.get("corner_visible") is None else a(d["corner_visible"], bool),
                wall_visible=None if d.get("wall_visible") is None else a(d["wall_visible"], float),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise CorruptFile(f"{source}: malformed ground truth ({exc})") from None

    @classmethod
    def from_json(cls, text_or_path: str | os.PathLike) -> "GroundTruth":
        """Parse JSON text, or read the file at a path (``*.json``)."""
        s = str(text_or_path)
        source = "ground truth text"
        if not s.lstrip().startswith("{"):
            p = Path(s)
            if not p.exists():
                from pcrecon.errors import InputFileNotFound

                raise InputFileNotFound(f"{p}: no such ground-truth file")
            source, s = str(p), p.read_text()
        try:
            d = json.loads(s)
        except json.JSONDecodeError as exc:
            raise CorruptFile(f"{source}: not valid JSON ({exc})") from None
        return cls.from_dict(d, source)


def _l(a) -> list:
    return np.asarray(a, dtype=np.float64).tolist()


def _room_to_local(p: np.ndarray, rotation: float, shift: np.ndarray) -> np.ndarray:
    c, s = np.cos(rotation), np.sin(rotation)
    x = c * p[..., 0] - s * p[..., 1]
    y = s * p[..., 0] + c * p[..., 1]
    return np.stack([x + shift[0], y + shift[1], p[..., 2] + shift[2]], axis=-1)
