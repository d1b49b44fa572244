"""Creases where one of the two faces is seen at grazing incidence (an addition to seed 000).

PCA curvature finds a crease where a point's ``k`` nearest neighbours hold points of both
faces.  Where one face is seen at grazing incidence its scan rows lie 7-12 cm apart (a
ceiling 3.5 m from the station, a beam's side seen edge-on), and the dense face's last row
at the crease has only its own face among its 10 nearest neighbours: it looks flat and is
no candidate.  The crease is then a face that *ends* with the other face's plane running
through its end: the dense face's points stop (a short step along the face finds no point)
and points of the sparse face lie on the plane through that last row perpendicular to the
step, off the dense face.  Those last-row points are crease candidates.

A face ending in free space (a window) has no such second face, and a gap between two scan
rows of one face has no perpendicular face through it, so neither is taken (those are
:mod:`~pcrecon.edges.boundary`'s business).
"""

from __future__ import annotations

import numpy as np

from pcrecon.edges.boundary import tangent_probes

#: voxels, length of the step along the face that must find no raw point (within one voxel)
#: for the face to end: two voxels, as the boundary probes (one voxel is the sampling)
FACE_END_STEP = 2.0
#: voxels, how far off the dense face the other face's points are looked for: its scan rows
#: at grazing incidence lie up to ~12 cm (4 voxels at 3 cm) from the crease
FACE_END_REACH = 4.0
#: voxels, where along the step the other face's points may lie, from the last row: the
#: face's last voxel centroid sits up to a voxel short of where the face ends (the voxel
#: grid cuts the face anywhere), and a centroid of the other face half a voxel either side
#: of its plane; the step's empty probe (FACE_END_STEP) lies beyond
FACE_END_PLANE = (-0.5, 1.25)
#: |cos| between the other face's PCA normal and the step: its normal is along the step
FACE_END_COS = 0.9
#: fewest points of the other face: one is a stray point, two lie on a row or two rows
FACE_END_MIN_OTHER = 2


def face_end_creases(pts: np.ndarray, normals: np.ndarray, directions: np.ndarray,
                     planar: np.ndarray, voxel: float, raw_tree, axes: np.ndarray | None) -> np.ndarray:
    """(n,) bool: planar voxels where their face ends against another face's plane.

    Parameters
    ----------
    pts, normals, directions : (n, 3) float64
        Voxel points, PCA normals and principal directions.
    planar : (n,) bool
        Points that are not crease candidates already (only they are tested; the other
        face's points are looked for among them, their normals being reliable).
    voxel : float, metres
    raw_tree : scipy.spatial.cKDTree
        Tree of the raw (not down-sampled) points: the emptiness of the step is tested on them.
    axes : (3, 3) float64 or None
        Manhattan frame (step directions, as the boundary probes).
    """
    from scipy.spatial import cKDTree

    n = len(pts)
    out = np.zeros(n, bool)
    idx = np.flatnonzero(planar)
    if len(idx) == 0:
        return out
    tang = tangent_probes(normals[idx], axes, directions[idx])
    vtree = cKDTree(pts[idx])
    R = FACE_END_REACH * voxel
    for j in range(2):
        for sign in (1.0, -1.0):
            u = sign * tang[:, j]
            d0, _ = raw_tree.query(pts[idx] + FACE_END_STEP * voxel * u, k=1,
                                   distance_upper_bound=voxel, workers=-1)
            ends = np.flatnonzero(~np.isfinite(d0) & ~out[idx])
            if len(ends) == 0:
                continue
            nb = vtree.query_ball_point(pts[idx[ends]], R, workers=-1)
            cnt = np.fromiter((len(x) for x in nb), np.int64, len(nb))
            if cnt.sum() == 0:
                continue
            q = np.repeat(np.arange(len(ends)), cnt)
            k = np.concatenate([np.asarray(x, np.int64) for x in nb if len(x)])
            rel = pts[idx[k]] - pts[idx[ends[q]]]
            uq = u[ends[q]]
            nq = normals[idx[ends[q]]]
            ahead = np.einsum("ij,ij->i", rel, uq)
            on_plane = (ahead >= FACE_END_PLANE[0] * voxel) & (ahead <= FACE_END_PLANE[1] * voxel)
            off_face = np.abs(np.einsum("ij,ij->i", rel, nq)) >= voxel
            along = np.abs(np.einsum("ij,ij->i", normals[idx[k]], uq)) >= FACE_END_COS
            hit = on_plane & off_face & along
            got = np.bincount(q[hit], minlength=len(ends)) >= FACE_END_MIN_OTHER
            out[idx[ends[got]]] = True
    return out
