"""Rectangles and cuboids from Manhattan boundary polygons (seed 001, section 2.3.2).

The area enclosed by a rectilinear polygon is split into rectangles along its
vertical lines (every distinct first coordinate of a vertex cuts the plane into
slabs; inside each slab the polygon is a set of intervals of the second
coordinate).  Neighbouring slabs with identical intervals are merged so that a
plain rectangle stays one rectangle.  Each rectangle is then extruded along the
plane's missing axis with the room's extent to a cuboid.
"""

from __future__ import annotations

import numpy as np

from pcrecon.model import Cuboid
from pcrecon.manhattan.projection import PLANES


def polygon_to_rectangles(poly: np.ndarray) -> list[tuple[float, float, float, float]]:
    """Split a rectilinear polygon into rectangles along its vertical lines.

    Parameters
    ----------
    poly : (m, 2) float64
        Vertices (either orientation), edges axis-parallel.

    Returns
    -------
    list of (u0, u1, v0, v1)
        Rectangles ``[u0, u1] x [v0, v1]`` that tile the polygon, ordered by u then v.
    """
    p = np.asarray(poly, dtype=np.float64)
    q = np.roll(p, -1, axis=0)
    horiz = np.abs(p[:, 1] - q[:, 1]) <= 1e-12  # edges v = const
    hu0 = np.minimum(p[horiz, 0], q[horiz, 0])
    hu1 = np.maximum(p[horiz, 0], q[horiz, 0])
    hv = p[horiz, 1]
    xs = np.unique(p[:, 0])
    slabs = []
    for u0, u1 in zip(xs[:-1], xs[1:]):
        mid = 0.5 * (u0 + u1)
        cross = np.sort(hv[(hu0 < mid) & (hu1 > mid)])
        # Even-odd rule: consecutive crossings bound the inside intervals.
        iv = tuple((float(cross[i]), float(cross[i + 1])) for i in range(0, len(cross) - 1, 2))
        slabs.append([float(u0), float(u1), iv])
    merged: list = []
    for s in slabs:
        if merged and merged[-1][2] == s[2] and merged[-1][1] == s[0]:
            merged[-1][1] = s[1]
        else:
            merged.append(s)
    rects = []
    for u0, u1, iv in merged:
        for v0, v1 in iv:
            if v1 > v0 and u1 > u0:
                rects.append((u0, u1, v0, v1))
    return rects


def extrude(rects: list, plane: str, lo: float, hi: float) -> list[Cuboid]:
    """Extrude plane rectangles along the plane's missing axis to cuboids.

    Parameters
    ----------
    rects : list of (u0, u1, v0, v1)
    plane : {"XY", "YZ", "XZ"}
    lo, hi : float, metres
        Extent along the missing axis.
    """
    a, b, c = PLANES[plane]
    out = []
    for u0, u1, v0, v1 in rects:
        blo = np.zeros(3)
        bhi = np.zeros(3)
        blo[a], bhi[a] = u0, u1
        blo[b], bhi[b] = v0, v1
        blo[c], bhi[c] = lo, hi
        out.append(Cuboid(blo, bhi))
    return out
