"""Round windows (an oculus in a gable, FZK-Haus's Galerie): the opening's shape and its diameter.

The opening stage fits rectangles; a round hole gives one inside the circle (FZK's 1.0 m windows:
0.81 x 0.95 m).  :func:`round_shape` looks at the wall's own surface points around a found window:

* the hole's edge, the innermost surface point in each of up to :data:`ROUND` ``bins`` directions
  from the rectangle's centre (fewer on a sparse wall), is fitted with a circle (algebraic least
  squares); the window is round when the edge lies on it (rms within ``max_residual`` of the
  radius: a square hole's edge is off a circle by ~10 % of it) all round (``closed`` of the
  directions: wall on every side, so no door).  A wall sampled more coarsely than ``max_spacing``
  of the hole's half size keeps the rectangle (FZK's Galerie surveyed at 0.7 or 1.0 degrees);
* its radius is the reveal's, the points on the cylinder through the wall (the surface edge lies
  up to a point spacing outside the hole): their median distance from the circle's axis, when
  ``min_reveal`` of them are seen; the surface edge's circle otherwise.

The window's rectangle becomes the square around the circle (width = height = the diameter), and
its stats row says ``shape: "round"`` (the IFC writer makes its void and lining round).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.geometry.circles import kasa_circle

#: name -> (value, reason)
ROUND = {
    "bins": (72, "directions around the centre the hole's edge is taken in (5 degrees: a 1 m hole's edge "
                 "every 4.4 cm, about a point spacing of a survey at 5 m)"),
    "min_bins": (16, "directions at least (a sparse wall: one per bin_spacings point spacings of the edge)"),
    "bin_spacings": (1.2, "point spacings of the edge per direction (fewer directions on a sparse wall)"),
    "closed": (0.85, "share of the directions that must hold surface points (wall all round: no door)"),
    "max_spacing": (0.12, "point spacing / the hole's half size above which its shape is not decided "
                          "(the edge's rms off a circle grows to a third of the spacing)"),
    "max_residual": (0.045, "rms of the edge off the circle / its radius: FZK's round windows 0.015-0.026 "
                            "(0.3-0.5 deg), a square hole's edge about 0.1"),
    "surface": (0.02, "m; points this close to the wall surface are its face (the edge)"),
    "reach": (1.6, "the edge is looked for within this times the rectangle's half size from its centre"),
    "min_reveal": (12, "reveal points on the cylinder that decide the radius"),
    "reveal_band": (0.06, "m; reveal points within this of the edge's circle are on the cylinder"),
}


@dataclass(frozen=True)
class RoundFit:
    """A round hole: centre (along, up) in the face frame, radius (m), and what decided the radius."""

    centre: np.ndarray
    radius: float
    residual: float
    source: str  #: "reveal" or "surface edge"


def round_shape(o, face, P: np.ndarray, d0: float, depth: float) -> RoundFit | None:
    """The circle of window ``o`` (on ``face``, pose frame) from the scan ``P`` (pose frame, (n, 3)),
    ``d0`` the wall surface's offset from the face (into the room), ``depth`` how deep reveals are
    looked for; None when the hole is not round."""
    from pcrecon.manhattan.openings.frame import face_frame

    if o.kind != "window":
        return None
    p = {k: v[0] for k, v in ROUND.items()}
    u, v, n, origin = face_frame(face)
    c = np.asarray(o.corners, float)
    s_c, t_c = (c - origin) @ u, c[:, 2]
    centre = np.array([s_c.mean(), t_c.mean()])
    half = 0.5 * max(np.ptp(s_c), np.ptp(t_c))
    Q = P - origin
    d = Q @ n
    st = np.column_stack([Q @ u, P[:, 2]]) - centre
    near = np.all(np.abs(st) < p["reach"] * half, axis=1)
    surf = near & (np.abs(d - d0) < p["surface"])
    if surf.sum() < p["bins"]:
        return None
    xy = st[surf]
    # the wall's point spacing around the hole (its surface points outside the rectangle)
    out_rect = ~np.all(np.abs(xy) < 0.5 * np.array([np.ptp(s_c), np.ptp(t_c)]), axis=1)
    area = (2 * p["reach"] * half) ** 2 - np.ptp(s_c) * np.ptp(t_c)
    spacing = float(np.sqrt(area / max(int(out_rect.sum()), 1)))
    if spacing > p["max_spacing"] * half:
        return None  # (the edge is sampled too coarsely to tell a circle from a square)
    nb = int(np.clip(2 * np.pi * half / (p["bin_spacings"] * spacing), p["min_bins"], p["bins"]))
    r = np.hypot(xy[:, 0], xy[:, 1])
    b = np.floor((np.arctan2(xy[:, 1], xy[:, 0]) + np.pi) / (2 * np.pi) * nb).astype(np.int64) % nb
    order = np.lexsort((r, b))
    first = order[np.r_[True, b[order][1:] != b[order][:-1]]]  # (the innermost point of each direction)
    if len(first) < p["closed"] * nb:
        return None
    x, y = xy[first, 0], xy[first, 1]
    (cx, cy), R = kasa_circle(np.column_stack([x, y]))
    res = float(np.sqrt(np.mean((np.hypot(x - cx, y - cy) - R) ** 2))) / max(R, 1e-9)
    if R <= 0 or res > p["max_residual"] or R < 0.5 * min(np.ptp(s_c), np.ptp(t_c)):
        return None
    # the reveal: points behind the surface, inside the wall, on the cylinder of the edge's circle
    deep = near & (d < d0 - p["surface"]) & (d > d0 - depth)
    rr = np.hypot(st[deep, 0] - cx, st[deep, 1] - cy)
    rr = rr[np.abs(rr - R) < p["reveal_band"]]
    src = "surface edge"
    if len(rr) >= p["min_reveal"]:
        R, src = float(np.median(rr)), "reveal"
    return RoundFit(centre + np.array([cx, cy]), R, res, src)


def as_square(o, face, fit: RoundFit):
    """``o`` with its corners on the square around the circle (same ordering as the face's)."""
    import dataclasses

    from pcrecon.manhattan.openings.frame import face_frame

    u, _, n, origin = face_frame(face)
    c = np.asarray(o.corners, float)
    s_c = (c - origin) @ u
    base = c - np.outer(s_c, u)  # (the corners' foot on the face's origin line, their plane offset kept)
    lo_s, hi_s = fit.centre[0] - fit.radius, fit.centre[0] + fit.radius
    lo_t, hi_t = fit.centre[1] - fit.radius, fit.centre[1] + fit.radius
    mid = s_c.mean()
    new = []
    for k in range(4):
        s = lo_s if s_c[k] < mid else hi_s
        t = lo_t if c[k, 2] < c[:, 2].mean() else hi_t
        q = base[k] + s * u
        q[2] = t
        new.append(q)
    return dataclasses.replace(o, corners=np.array(new))
