"""Circles in the plane: the algebraic (Kasa) fit and the geometric (Gauss-Newton) fit.

Array functions; metres.  Used by the cylinder fits of the facades (``facades.hough``)
and the curved walls of the any-angle rooms (``anyangle.curved``); :func:`circle_polygon` draws a
round window (its IFC void and lining, its DXF / OBJ outline).
"""

from __future__ import annotations

import numpy as np


def kasa_circle(q: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic circle fit of points ``q`` (n, 2): least squares of ``|p|^2 = 2 c.p + (r^2 - |c|^2)``.

    Returns centre (2,) and radius.  Biased towards small radii on short, noisy arcs: a
    start for :func:`geometric_circle`.
    """
    A = np.c_[2 * q, np.ones(len(q))]
    b = (q**2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    c = sol[:2]
    return c, float(np.sqrt(max(sol[2] + c @ c, 0.0)))


def geometric_circle(q: np.ndarray, c0: np.ndarray, iters: int = 10):
    """Gauss-Newton geometric circle fit starting at c0: (centre (2,), radius).

    Minimises the distances ``|p - c| - r`` with the radius eliminated (r = mean distance).
    """
    c = np.asarray(c0, float).copy()
    for _ in range(iters):
        d = q - c
        r = np.linalg.norm(d, axis=1)
        r = np.maximum(r, 1e-9)
        R = r.mean()
        J = -(d / r[:, None]) + (d / r[:, None]).mean(axis=0)
        res = r - R
        step, *_ = np.linalg.lstsq(J, -res, rcond=None)
        c += step
        if np.linalg.norm(step) < 1e-7:
            break
    return c, float(np.linalg.norm(q - c, axis=1).mean())


#: sides of the polygon a round opening is drawn with (its area within 0.3 % of the circle's)
CIRCLE_SIDES = 48


def circle_polygon(cx: float, cy: float, r: float, sides: int = CIRCLE_SIDES) -> list:
    """The counter-clockwise polygon of ``sides`` vertices on the circle (centre (cx, cy), radius r),
    the first at angle 0: a list of (x, y) float tuples."""
    a = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    return [(float(cx + r * np.cos(x)), float(cy + r * np.sin(x))) for x in a]
