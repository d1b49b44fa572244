"""Exact ground truth of a Manhattan scene, derived from its definition (never from the scan).

The interior is a union of axis-aligned boxes, so it is exactly described by an
occupancy grid over the distinct box coordinates.  On that grid:

* a grid vertex is a *corner* of the interior polyhedron iff the 2x2x2 cells
  around it are not invariant along any axis (on a face they are invariant along
  two axes, on an edge along one), so collinear and coplanar points never appear;
* a grid edge is a *boundary edge* iff its 2x2 cells are not invariant along
  either of the two other axes;
* faces are the cell faces between an occupied and an empty cell.

Vertical faces are grouped per plane and inward normal and split into
rectangles along vertical lines (as seed 001 does); horizontal faces give the
floor and ceiling levels.  Everything is then moved to the *local frame of the
scanned cloud* (:meth:`pcrecon.synth.scene.Scene.to_local`), and ``offset``
says where that frame sits in the world (global = local + offset).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pcrecon.errors import CorruptFile, InvalidParameter
from pcrecon.model import Level, Opening, WallFace

FORMAT = "pcrecon-synth-groundtruth"
VERSION = 1


# ------------------------------------------------------------------ the grid
class _Grid:
    """Occupancy of the union of boxes on the grid of their distinct coordinates."""

    def __init__(self, boxes: np.ndarray):
        self.boxes = boxes
        self.c = [np.unique(np.round(boxes[:, :, a].ravel(), 9)) for a in range(3)]
        mids = [0.5 * (c[1:] + c[:-1]) for c in self.c]
        X, Y, Z = np.meshgrid(*mids, indexing="ij")
        p = np.stack([X, Y, Z], axis=-1)
        occ = np.zeros(X.shape, dtype=bool)
        for lo, hi in boxes:
            occ |= np.all((p > lo) & (p < hi), axis=-1)
        # pad with empty cells so that every boundary lies between two cells
        self.occ = np.pad(occ, 1)

    def cell_size(self, a: int) -> np.ndarray:
        return np.diff(self.c[a])

    def volume(self) -> float:
        dx, dy, dz = (self.cell_size(a) for a in range(3))
        vol = dx[:, None, None] * dy[None, :, None] * dz[None, None, :]
        return float((vol * self.occ[1:-1, 1:-1, 1:-1]).sum())

    def corners(self) -> np.ndarray:
        """(c, 3) corners of the interior polyhedron, sorted lexicographically."""
        o = self.occ
        # cells around vertex (i, j, k) of the coordinate grid: o[i:i+2, j:j+2, k:k+2]
        n = [len(c) for c in self.c]
        cube = np.stack([o[di:di + n[0], dj:dj + n[1], dk:dk + n[2]]
                         for di in (0, 1) for dj in (0, 1) for dk in (0, 1)], axis=-1)
        cube = cube.reshape(n[0], n[1], n[2], 2, 2, 2)
        inv_x = np.all(cube[:, :, :, 0] == cube[:, :, :, 1], axis=(-1, -2))
        inv_y = np.all(cube[:, :, :, :, 0] == cube[:, :, :, :, 1], axis=(-1, -2))
        inv_z = np.all(cube[..., 0] == cube[..., 1], axis=(-1, -2))
        is_corner = ~(inv_x | inv_y | inv_z)
        idx = np.argwhere(is_corner)
        return np.column_stack([self.c[a][idx[:, a]] for a in range(3)])

    def edges(self) -> np.ndarray:
        """(e, 2, 3) boundary edges of the polyhedron, merged along straight runs."""
        o = self.occ
        n = [len(c) for c in self.c]
        out = []
        for a in range(3):
            b, d = [x for x in range(3) if x != a]
            # grid edge along axis a from vertex index i to i+1, at vertex indices (j, k) on b, d:
            # its four cells are o[i+1 (cell), j:j+2, k:k+2] in padded indexing
            quads = []
            for db in (0, 1):
                for dd in (0, 1):
                    s = [slice(1, n[a]), None, None]
                    s[1] = slice(db, db + n[b])
                    s[2] = slice(dd, dd + n[d])
                    oo = np.moveaxis(o, [a, b, d], [0, 1, 2])
                    quads.append(oo[s[0], s[1], s[2]])
            q = np.stack(quads, axis=-1).reshape(n[a] - 1, n[b], n[d], 2, 2)
            inv_b = np.all(q[..., 0, :] == q[..., 1, :], axis=-1)
            inv_d = np.all(q[..., :, 0] == q[..., :, 1], axis=-1)
            is_edge = ~(inv_b | inv_d)
            for j in range(n[b]):
                for k in range(n[d]):
                    col = is_edge[:, j, k]
                    if not col.any():
                        continue
                    # runs of consecutive edges; split where the cross-section changes
                    sig = q[:, j, k].reshape(n[a] - 1, 4)
                    i = 0
                    while i < n[a] - 1:
                        if not col[i]:
                            i += 1
                            continue
                        i0 = i
                        while i + 1 < n[a] - 1 and col[i + 1] and np.array_equal(sig[i + 1], sig[i0]):
                            i += 1
                        p0, p1 = np.zeros(3), np.zeros(3)
                        p0[a], p1[a] = self.c[a][i0], self.c[a][i + 1]
                        p0[b] = p1[b] = self.c[b][j]
                        p0[d] = p1[d] = self.c[d][k]
                        out.append([p0, p1])
                        i += 1
        return np.asarray(out, dtype=np.float64).reshape(-1, 2, 3)

    def faces(self, a: int):
        """Boundary faces perpendicular to axis ``a``.

        Yields ``(plane_index, sign, mask)`` where ``mask`` is a 2D boolean grid over the
        cells of the other two axes (in increasing axis order) and ``sign`` (+1/-1) is the
        direction of the inward normal along ``a``.
        """
        o = np.moveaxis(self.occ, a, 0)
        for i in range(len(self.c[a])):
            minus, plus = o[i], o[i + 1]
            for sign, mask in ((+1, plus & ~minus), (-1, minus & ~plus)):
                mask = mask[1:-1, 1:-1]
                if mask.any():
                    yield i, sign, mask


def _runs(col: np.ndarray) -> list[tuple[int, int]]:
    out, k, n = [], 0, len(col)
    while k < n:
        if col[k]:
            k0 = k
            while k + 1 < n and col[k + 1]:
                k += 1
            out.append((k0, k + 1))
        k += 1
    return out


def _rectangles(mask: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Split a (nu, nz) mask into rectangles along vertical lines: (u0, u1, z0, z1) cell indices.

    Each column's vertical runs are extended over the following columns that have the
    same run, so a plain wall is one rectangle and a stepped one is split at the steps.
    """
    nu = mask.shape[0]
    runs = [_runs(mask[j]) for j in range(nu)]
    used = [set() for _ in range(nu)]
    out = []
    for j in range(nu):
        for r in runs[j]:
            if r in used[j]:
                continue
            j1 = j
            while j1 + 1 < nu and r in runs[j1 + 1] and r not in used[j1 + 1]:
                j1 += 1
            for jj in range(j, j1 + 1):
                used[jj].add(r)
            out.append((j, j1 + 1, r[0], r[1]))
    return out


# ------------------------------------------------------------------ dataclass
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


# ------------------------------------------------------------------ builder
def visible_from_stations(scene, targets: np.ndarray, elevation_min_deg: float = -60.0,
                          max_range: float = 80.0, toward: float = 0.005) -> np.ndarray:
    """Whether scene-frame points (m, 3) are in line of sight of at least one station.

    Each target is moved ``toward`` metres toward the station (so a point on a surface
    does not hide itself); it is visible when nothing is hit before it, it lies within
    ``max_range`` and above the scanner's lowest elevation.
    """
    from pcrecon.synth.scanner import _cast, _raycasting_scene

    targets = np.asarray(targets, float).reshape(-1, 3)
    seen = np.zeros(len(targets), dtype=bool)
    if not len(targets):
        return seen
    rc, lut = _raycasting_scene(scene)
    for st in scene.stations:
        v = targets - st
        dist = np.linalg.norm(v, axis=1)
        d = v / np.maximum(dist, 1e-12)[:, None]
        q_dist = dist - toward
        ok = (q_dist > 0) & (dist <= max_range) & (np.arcsin(np.clip(d[:, 2], -1, 1)) >= np.radians(elevation_min_deg))
        idx = np.flatnonzero(ok & ~seen)
        if not len(idx):
            continue
        t, _obj, _n = _cast(rc, lut, st, d[idx])
        seen[idx[t >= q_dist[idx] - 1e-3]] = True
    return seen


def _rect_grid(corners: np.ndarray, step: float = 0.1) -> np.ndarray:
    """Cell centres of a ``step`` grid on a rectangle given by BL, BR, TR, TL corners."""
    c = np.asarray(corners, float)
    u, w = c[1] - c[0], c[3] - c[0]
    nu = max(int(np.ceil(np.linalg.norm(u) / step)), 1)
    nw = max(int(np.ceil(np.linalg.norm(w) / step)), 1)
    a = (np.arange(nu) + 0.5) / nu
    b = (np.arange(nw) + 0.5) / nw
    A, B = np.meshgrid(a, b, indexing="ij")
    return c[0] + A.reshape(-1, 1) * u + B.reshape(-1, 1) * w


def ground_truth(scene, scan: dict | None = None, visibility: bool = True) -> GroundTruth:
    """Exact ground truth of a Manhattan scene (one built by :func:`pcrecon.synth.scenes.manhattan_scene`).

    Parameters
    ----------
    scene : pcrecon.synth.scene.Scene
        Must carry its ``spec``.
    scan : dict, optional
        Scanner settings to record (their elevation range and max range also bound
        the visibility computation).
    visibility : bool
        Compute which corners, and which fraction of each wall face and opening, the
        stations can see (a few ray casts).
    """
    spec = scene.spec
    if spec is None:
        raise InvalidParameter(
            f"scene {scene.name!r} has no Manhattan specification; ground truth is only defined "
            "for scenes built with pcrecon.synth.manhattan_scene (or the scene factories)"
        )
    boxes = spec.box_array()
    g = _Grid(boxes)
    faces_room = _wall_rects(g)
    wall_faces = []
    for fid, f in enumerate(faces_room):
        c, n = _rect_corners(*f)
        wall_faces.append(WallFace(fid, scene.to_local(c), _rot(n, scene.rotation)))
    openings, closed, info = _truth_openings(scene, spec, faces_room)
    levels = _truth_levels(scene, g)
    corners_room = g.corners()
    corner_vis = wall_vis = None
    if visibility:
        corner_vis, wall_vis = _visibility(scene, scan, corners_room, wall_faces, openings + closed, info)

    return GroundTruth(
        scene=scene.name,
        corners=scene.to_local(corners_room),
        edges=scene.to_local(g.edges()),
        wall_faces=tuple(wall_faces),
        openings=tuple(openings),
        closed_doors=tuple(closed),
        opening_info=tuple(info),
        levels=tuple(levels),
        rotation=float(scene.rotation),
        translation=np.asarray(scene.translation, float),
        offset=np.asarray(scene.offset, float),
        interior_volume=g.volume(),
        boxes_room=boxes,
        stations=scene.to_local(scene.stations),
        objects=tuple(scene.object_table()),
        scan=dict(scan or {}),
        corner_visible=corner_vis,
        wall_visible=wall_vis,
    )


def _wall_rects(g: _Grid) -> list:
    """Wall faces: vertical faces of the union, split along vertical lines, as
    ``(axis, sign, coord, u0, u1, z0, z1)`` rows (room frame), sorted."""
    faces_room = []
    for a in (0, 1):
        u = 1 - a
        for i, sign, mask in g.faces(a):
            # mask axes are (other axes in increasing order) = (u, z) for a in (0, 1)
            for j0, j1, k0, k1 in _rectangles(mask):
                faces_room.append((a, sign, g.c[a][i], g.c[u][j0], g.c[u][j1], g.c[2][k0], g.c[2][k1]))
    faces_room.sort(key=lambda f: (f[0], f[2], f[1], f[3], f[5]))
    return faces_room


def _rect_corners(a, sign, coord, u0, u1, z0, z1):
    """Corners (4, 3) of a vertical rectangle counter-clockwise seen from inside, and its normal."""
    # seen from inside (looking along -normal), "right" is (-n) x z
    n = np.zeros(3)
    n[a] = sign
    right = np.cross(-n, [0.0, 0.0, 1.0])
    uax = 1 - a
    left_u, right_u = (u0, u1) if right[uax] > 0 else (u1, u0)
    pts = []
    for uu, zz in ((left_u, z0), (right_u, z0), (right_u, z1), (left_u, z1)):
        p = np.zeros(3)
        p[a], p[uax], p[2] = coord, uu, zz
        pts.append(p)
    return np.array(pts), n


def _truth_openings(scene, spec, faces_room) -> tuple[list, list, list]:
    """Open openings, closed doors (each with the wall face it is in) and one info dict per
    opening (open ones first)."""
    tol = 1e-9
    openings, closed, info = [], [], []
    order = [o for o in spec.openings if not o.closed] + [o for o in spec.openings if o.closed]
    for o in order:
        sign = spec.inward_sign(o)
        ctr = np.zeros(3)
        ctr[o.axis], ctr[1 - o.axis], ctr[2] = o.coord, 0.5 * (o.u0 + o.u1), 0.5 * (o.z0 + o.z1)
        wid = -1
        for fid, f in enumerate(faces_room):
            a, s, coord, u0, u1, z0, z1 = f
            if a == o.axis and s == sign and abs(coord - o.coord) < tol and \
                    u0 - tol <= ctr[1 - a] <= u1 + tol and z0 - tol <= ctr[2] <= z1 + tol:
                wid = fid
                break
        c, _ = _rect_corners(o.axis, sign, o.coord, o.u0, o.u1, o.z0, o.z1)
        inside_pt = ctr.copy()
        inside_pt[o.axis] += sign * 0.05
        inside_pt[2] = o.z0 + 1e-6
        floor = spec.floor_below(inside_pt)
        op = Opening(o.kind, wid, scene.to_local(c))
        (closed if o.closed else openings).append(op)
        info.append({"name": o.name, "kind": o.kind, "closed": bool(o.closed), "wall_id": wid,
                     "width": float(o.width), "height": float(o.height), "sill": float(o.z0 - floor),
                     "floor": float(floor)})
    return openings, closed, info


def _truth_levels(scene, g: _Grid) -> list:
    """Floor and ceiling levels: horizontal faces of the union, CCW rings, by elevation."""
    from shapely.geometry import box as sbox
    from shapely.ops import unary_union

    levels = []
    for i, sign, mask in g.faces(2):
        kind = "floor" if sign > 0 else "ceiling"
        polys = unary_union([sbox(g.c[0][jx], g.c[1][jy], g.c[0][jx + 1], g.c[1][jy + 1])
                             for jx, jy in np.argwhere(mask)])
        geoms = list(getattr(polys, "geoms", [polys]))
        z = g.c[2][i]
        rings = []
        for pg in sorted(geoms, key=lambda p: (-p.area, p.bounds)):
            pg = pg.simplify(0.0)
            ring = np.asarray(pg.exterior.coords)[:-1]
            area = 0.5 * np.sum(ring[:, 0] * np.roll(ring[:, 1], -1) - np.roll(ring[:, 0], -1) * ring[:, 1])
            if area < 0:
                ring = ring[::-1]
            rings.append(scene.to_local(np.column_stack([ring, np.full(len(ring), z)])))
        levels.append(Level(kind, float(z + (scene.translation - scene.offset)[2]), tuple(rings)))
    levels.sort(key=lambda lv: (lv.elevation, lv.kind))
    return levels


def _visibility(scene, scan, corners_room, wall_faces, all_openings, info):
    """Which corners the stations see, and the seen fraction of each wall face (returned) and
    opening (written into its ``info`` dict as ``visible_fraction``)."""
    sc = scan or {}
    kw = {"elevation_min_deg": float(sc.get("elevation_min_deg", -60.0)),
          "max_range": float(sc.get("max_range", 80.0))}
    corner_vis = visible_from_stations(scene, corners_room, **kw)
    rects = [np.asarray(scene.to_scene(f.corners)) for f in wall_faces] + \
            [np.asarray(scene.to_scene(o.corners)) for o in all_openings]
    grids = [_rect_grid(r) for r in rects]
    seen = visible_from_stations(scene, np.vstack(grids), **kw) if grids else np.zeros(0, bool)
    fractions, k = [], 0
    for gpts in grids:
        fractions.append(float(seen[k:k + len(gpts)].mean()))
        k += len(gpts)
    wall_vis = np.asarray(fractions[:len(wall_faces)])
    for i, fr in enumerate(fractions[len(wall_faces):]):
        info[i]["visible_fraction"] = fr
    return corner_vis, wall_vis

def _rot(n: np.ndarray, rotation: float) -> np.ndarray:
    c, s = np.cos(rotation), np.sin(rotation)
    return np.array([c * n[0] - s * n[1], s * n[0] + c * n[1], n[2]])
