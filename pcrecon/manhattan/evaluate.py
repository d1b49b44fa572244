"""Quality measures of a reconstruction (used by the tests and the benchmark).

* :func:`surface_scores`: ISPRS indoor-benchmark style completeness and
  correctness of the model's surface against a reference surface sample, at a
  distance tolerance (5 cm).
* :func:`wall_support`: how well the model's wall faces sit on the scan's wall
  points (median point-to-face distance of the points near each face), the
  check for real scans without ground truth;
* :func:`face_support`: which wall faces the scan's points (or, given the
  stations, the rays that end on them) support, which are hidden behind an
  occluder and which are not supported.
"""

from __future__ import annotations

import numpy as np

from pcrecon.model import BuildingModel, Mesh


def sample_mesh(mesh: Mesh, spacing: float = 0.02, seed: int = 0) -> np.ndarray:
    """Points on a triangle mesh, about one per ``spacing**2`` of area.

    Returns
    -------
    (m, 3) float64
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    n = max(1, int(np.ceil(area.sum() / spacing ** 2)))
    rng = np.random.default_rng(seed)
    t = rng.choice(len(f), n, p=area / area.sum())
    r1 = np.sqrt(rng.random(n))
    r2 = rng.random(n)
    return (tri[t, 0] * (1 - r1)[:, None] + tri[t, 1] * (r1 * (1 - r2))[:, None]
            + tri[t, 2] * (r1 * r2)[:, None])


def surface_scores(mesh: Mesh, reference: np.ndarray, tol: float = 0.05, spacing: float = 0.02,
                   seed: int = 0) -> dict:
    """Completeness and correctness of a model surface.

    Parameters
    ----------
    mesh : Mesh
        Reconstructed solid (same frame as ``reference``).
    reference : (r, 3) float64
        Dense sample of the true surface (e.g. ``GroundTruth.surface_points(0.02)``).
    tol : float, metres
    spacing : float, metres
        Sampling of the model surface.

    Returns
    -------
    dict
        ``completeness``: fraction of reference samples within ``tol`` of the
        model sample; ``correctness``: fraction of model samples within ``tol``
        of the reference; ``f1``.
    """
    from scipy.spatial import cKDTree

    ref = np.asarray(reference, dtype=np.float64)
    mod = sample_mesh(mesh, spacing, seed)
    comp = float((cKDTree(mod).query(ref, workers=-1)[0] <= tol).mean())
    corr = float((cKDTree(ref).query(mod, workers=-1)[0] <= tol).mean())
    f1 = 2 * comp * corr / (comp + corr) if comp + corr > 0 else 0.0
    return {"completeness": comp, "correctness": corr, "f1": f1, "tol": tol}


def wall_support(model: BuildingModel, xyz: np.ndarray, reach: float = 0.05, min_area: float = 0.5) -> dict:
    """Distances of the scan's points near each wall face to that face.

    For each wall face of at least ``min_area`` square metres, the points within
    ``reach`` of its plane whose projection falls inside its rectangle (shrunk
    by ``reach`` so the neighbouring walls' points stay out) are its wall
    points.  A face on a real wall has many of them, most within the noise;
    a face in empty space collects only scattered points, whose median
    distance tends to ``reach / 2``.  The default 5 cm keeps shelves and
    curtains standing 10 cm in front of a wall out of its wall points.

    Parameters
    ----------
    model : BuildingModel
    xyz : (n, 3) float64, local frame of the model

    Returns
    -------
    dict
        ``median`` (metres, over the wall points of all faces), ``points``,
        ``faces`` (list of per-face dicts: id, area, points, median).
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    allds = []
    per = []
    for f in model.wall_faces:
        c = np.asarray(f.corners, dtype=np.float64)
        n = np.asarray(f.normal, dtype=np.float64)
        u = c[1] - c[0]
        w = np.linalg.norm(u)
        h = c[3, 2] - c[0, 2]
        if w * h < min_area:
            continue
        u /= w
        rel = xyz - c[0]
        d = rel @ n
        s = rel @ u
        t = rel[:, 2]
        m = (np.abs(d) < reach) & (s > reach) & (s < w - reach) & (t > reach) & (t < h - reach)
        if not m.any():
            per.append({"id": f.id, "area": float(w * h), "points": 0, "median": None})
            continue
        ad = np.abs(d[m])
        allds.append(ad)
        per.append({"id": f.id, "area": float(w * h), "points": int(m.sum()), "median": float(np.median(ad))})
    ds = np.concatenate(allds) if allds else np.zeros(0)
    return {"median": float(np.median(ds)) if ds.size else float("inf"), "points": int(ds.size),
            "faces": per}


#: a point this far behind a face, seen from a station, was seen through it (nearer
#: behind is the wall's own spread: out of plumb, skirting, reveals)
SIGHT_GAP = 0.15
#: fewest points whose rays end on a face for it to be a wall seen sparsely
SIGHT_MIN_HITS = 30
#: share of the rays reaching a face's plane (ending on it or seen through it) that must end
#: on it: a wall glazed over half its area still stops a third (room_scan2's long wall:
#: 0.43), a plane short of the wall or across the room stops at most a quarter (the real
#: PCL scans: <= 0.08 across the room, 0.2 through the station, 0.25 in front of a wall)
SIGHT_MIN_SHARE = 1 / 3
#: a face not supported is hidden when this share of the rays through it end in front of it
HIDDEN_SHARE = 0.8


def face_support(model: BuildingModel, xyz: np.ndarray, reach: float = 0.05, cell: float = 0.1,
                 min_cover: float = 0.15, stations: np.ndarray | None = None) -> dict:
    """Which wall faces the scan's wall points support.

    A face is supported when the points within ``reach`` of its plane (and inside its
    rectangle, ``reach`` off its edges) occupy at least ``min_cover`` of its ``cell`` x
    ``cell`` cells: a wall, even half hidden, covers an area; a face spanning an occlusion
    shadow or a gap of the silhouette covers nothing, and the surfaces crossing it (floor,
    perpendicular walls) only a row of cells.

    With ``stations`` (where the scanner stood, same frame), a face below ``min_cover`` is
    judged by the rays through it (:func:`pcrecon.geometry.sight.sight_counts`): a far
    wall sampled every 20-30 cm covers few 10 cm cells, but the rays through it end on
    it (``SIGHT_MIN_HITS`` hits, and at least ``SIGHT_MIN_SHARE`` of the rays that reach
    its plane end on it rather than more than ``SIGHT_GAP`` behind it): supported; a face where the scanner saw through to a surface behind
    (a footprint edge short of the wall, an open end) is not; a face whose rays nearly
    all end in front of it (``HIDDEN_SHARE``: a bookcase, a cabinet) is ``hidden``: its
    lack of points refutes nothing.

    Returns
    -------
    dict
        ``faces`` (number of wall faces), ``supported``, ``unsupported``, ``hidden``
        (lists of face ids), ``cover`` {id: share of cells occupied}, ``sight``
        {id: (hits, before, beyond)} for the faces judged by their rays.
    """
    from pcrecon.geometry.sight import sight_counts

    xyz = np.asarray(xyz, dtype=np.float64)
    cover, sup, uns, hid, sight = {}, [], [], [], {}
    for f in model.wall_faces:
        c = np.asarray(f.corners, dtype=np.float64)
        n = np.asarray(f.normal, dtype=np.float64)
        u = c[1] - c[0]
        w = float(np.linalg.norm(u))
        h = float(c[:, 2].max() - c[:, 2].min())
        u /= max(w, 1e-12)
        z0 = float(c[:, 2].min())
        rel = xyz - c[0]
        s = rel @ u
        t = xyz[:, 2] - z0
        m = (np.abs(rel @ n) < reach) & (s > reach) & (s < w - reach) & (t > reach) & (t < h - reach)
        ns, nt = max(1, int((w - 2 * reach) / cell)), max(1, int((h - 2 * reach) / cell))
        i = np.clip(((s[m] - reach) / cell).astype(np.int64), 0, ns - 1)
        j = np.clip(((t[m] - reach) / cell).astype(np.int64), 0, nt - 1)
        cv = len(np.unique(i * nt + j)) / (ns * nt) if m.any() else 0.0
        cover[f.id] = float(cv)
        if cv >= min_cover:
            sup.append(f.id)
            continue
        if stations is None:
            uns.append(f.id)
            continue
        cnt = np.zeros(3, dtype=np.int64)
        for st in np.asarray(stations, dtype=np.float64).reshape(-1, 3):
            cnt += sight_counts(xyz, st, c, n, reach, SIGHT_GAP, reach)
        hits, before, beyond = (int(v) for v in cnt)
        sight[f.id] = (hits, before, beyond)
        if hits >= SIGHT_MIN_HITS and hits >= SIGHT_MIN_SHARE * (hits + beyond):
            sup.append(f.id)
        elif before >= HIDDEN_SHARE * (hits + before + beyond) and before > 0:
            hid.append(f.id)
        else:
            uns.append(f.id)
    return {"faces": len(model.wall_faces), "supported": sup, "unsupported": uns, "hidden": hid,
            "cover": cover, "sight": sight}
