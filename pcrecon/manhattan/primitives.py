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


def polygon_to_rectangles(poly, eps: float = 1e-12,
                          decimals: int | None = None) -> list[tuple[float, float, float, float]]:
    """Split a rectilinear polygon into rectangles along its vertical lines.

    Parameters
    ----------
    poly : (m, 2) float64, or list of (m_i, 2) rings
        Vertices (either orientation), edges axis-parallel.  Several rings (an
        outline and its holes) are combined by the even-odd rule.
    eps : float, metres
        An edge is horizontal when its ends differ by at most this in v; thinner
        rectangles are dropped.
    decimals : int, optional
        Round the cutting u coordinates to this many decimals (merges cuts that
        differ only by float noise).

    Returns
    -------
    list of (u0, u1, v0, v1)
        Rectangles ``[u0, u1] x [v0, v1]`` that tile the polygon, ordered by u then v.
    """
    # a list of rings may be ragged, so look at its first element, not at the whole
    many = isinstance(poly, (list, tuple)) and len(poly) > 0 and np.ndim(poly[0]) == 2
    rings = [np.asarray(r, dtype=np.float64) for r in poly] if many else [np.asarray(poly, dtype=np.float64)]
    p = np.concatenate(rings)
    q = np.concatenate([np.roll(r, -1, axis=0) for r in rings])
    horiz = np.abs(p[:, 1] - q[:, 1]) <= eps  # edges v = const
    hu0 = np.minimum(p[horiz, 0], q[horiz, 0])
    hu1 = np.maximum(p[horiz, 0], q[horiz, 0])
    hv = p[horiz, 1]
    xs = np.unique(p[:, 0] if decimals is None else np.round(p[:, 0], decimals))
    slabs = []
    for u0, u1 in zip(xs[:-1], xs[1:]):
        mid = 0.5 * (u0 + u1)
        cross = np.sort(hv[(hu0 < mid) & (hu1 > mid)])
        # Even-odd rule: consecutive crossings bound the inside intervals.
        iv = tuple((float(cross[i]), float(cross[i + 1])) for i in range(0, len(cross) - 1, 2))
        slabs.append([float(u0), float(u1), iv])
    merged: list = []
    for s in slabs:
        # consecutive slabs share their cut (both ends come from xs): merge equal intervals
        if merged and merged[-1][2] == s[2]:
            merged[-1][1] = s[1]
        else:
            merged.append(s)
    return [(u0, u1, v0, v1) for u0, u1, iv in merged for v0, v1 in iv if v1 - v0 > eps and u1 - u0 > eps]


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
