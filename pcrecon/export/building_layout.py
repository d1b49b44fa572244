"""Plan outlines of a building's wall bodies, joined without gaps or overlaps (pure numpy).

The exporters trust the :class:`~pcrecon.building.model.Wall` axes they are given (at any angle)
and decide only how the bodies meet, here, once for the IFC, the plan and the OBJ:

* **nodes**: wall ends of one storey closer than ``JOIN_TOLERANCE`` meet at one node.  Around a
  node the walls are sorted by the direction they leave it in; between two neighbours the faces
  that look at each other meet at one point (their intersection), and each wall's end runs from
  the point on its clockwise side through the node to the point on its counter-clockwise side.
  Two neighbours therefore share their end boundary exactly: an L corner is a mitre (also of two
  thicknesses), a T or an X of wall ends is split into pieces that tile the junction;
* **L drawn to the faces**: two single ends whose axes meet within ``REACH`` thicknesses of both
  (an architect's walls drawn to the outer corner, a reconstruction's stopping at a face) join as a
  node at the axes' intersection;
* **T on a path**: a wall end whose axis meets the inside of another wall's axis (on it, or short
  of it or past it by up to ``REACH`` thicknesses) is cut along that wall's face on its side; the
  through wall is not changed;
* a **free end** is square.

Faces that are parallel (a straight continuation) meet at the node's perpendicular; a mitre
point further than ``MITRE_LIMIT`` wall thicknesses from the node (a very acute angle) is
replaced by the square end and said so in :attr:`WallBody.notes`.

Coordinates: every outline is in its wall's own plan frame: origin at the axis start, x along the
axis (start -> end), y to its left; counter-clockwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.geometry.circles import circle_polygon
from pcrecon.geometry.polygons import line_meet, polygon_area

#: metres: wall axis ends this close meet at one node (the reconstruction's join tolerance)
JOIN_TOLERANCE = 0.02
#: |sin| of the angle between two face lines below which they are parallel (no intersection)
PARALLEL_SINE = 1e-6
#: how far (in the larger of the two thicknesses) an axis end may stop short of, or run past, the
#: point where it meets another wall's axis and still join it there (axes drawn to a face or to the
#: outer corner, as architects' models and reconstructions give them)
REACH = 1.0
#: cosine below which two walls leaving a node in opposite directions are one wall running through it
THROUGH_COSINE = -0.999
#: a join point further from the node than this many (larger) wall thicknesses is a spike of a very
#: acute angle: the end stays square instead
MITRE_LIMIT = 4.0


@dataclass(frozen=True, eq=False)
class WallBody:
    """Plan outline of one wall's body.

    Parameters
    ----------
    wall : int
        :attr:`Wall.id`.
    outline : (k, 2) float64, metres
        Counter-clockwise, in the wall frame (see the module docstring).
    joins : tuple of (int, str, str)
        (other wall id, this wall's end "start"/"end", the other's "start"/"end"/"path").
    notes : tuple of str
    """

    wall: int
    outline: np.ndarray
    joins: tuple = ()
    notes: tuple = ()

    @property
    def area(self) -> float:
        return polygon_area(self.outline)


def _perp(u):
    return np.array([-u[1], u[0]])


def _meet(p, u, q, v):
    return line_meet(p, u, q, v, PARALLEL_SINE)


def _nodes(walls, tol):
    """[(position, [(wall index, "start"|"end", outgoing unit direction)])] of the wall ends."""
    nodes: list = []
    for i, w in enumerate(walls):
        a, b = np.asarray(w.axis, float)
        d = (b - a) / np.linalg.norm(b - a)
        for end, p, u in (("start", a, d), ("end", b, -d)):
            for node in nodes:
                if np.linalg.norm(node[0] - p) <= tol:
                    node[1].append((i, end, u))
                    break
            else:
                nodes.append([p.copy(), [(i, end, u)]])
    for node in nodes:
        node[0] = np.mean([np.asarray(walls[i].axis, float)[0 if e == "start" else 1] for i, e, _ in node[1]], axis=0)
    return nodes


def _node_ends(walls, node, ends, joins, notes):
    """The end boundary (cw point, centre, ccw point) of every wall at one node of >= 2 walls."""
    if len(node[1]) >= 3 and _through_node(walls, node, ends, joins):
        return
    c, inc = node
    inc = sorted(inc, key=lambda t: (float(np.arctan2(t[2][1], t[2][0])) % (2 * np.pi), t[0], t[1]))
    n = len(inc)
    half = [0.5 * walls[i].thickness for i, _, _ in inc]

    def face_point(k, side, other):
        """Point of wall k's face on ``side`` (+1 ccw, -1 cw) where it meets wall ``other``'s opposite face."""
        (i, _, u), (j, _, v) = inc[k], inc[other]
        p, q = c + side * _perp(u) * half[k], c - side * _perp(v) * half[other]
        s = _meet(p, u, q, v)
        if s is None or abs(s) > MITRE_LIMIT * 2 * max(half[k], half[other]):
            if s is not None:
                notes.setdefault(i, []).append(f"joined square to wall {walls[j].id}: angle too acute for a mitre")
            s = 0.0
        return p + s * u

    for k, (i, end, _) in enumerate(inc):
        cw, ccw = face_point(k, -1, (k - 1) % n), face_point(k, +1, (k + 1) % n)
        ends[(i, end)] = (cw, c.copy(), ccw)
        for j, e2, _ in inc:
            if j != i:
                joins.setdefault(i, []).append((walls[j].id, end, e2))


def _through_node(walls, node, ends, joins) -> bool:
    """A T or X of wall ends where two of them continue each other: that pair runs through (cut
    square at the node), every other wall ends at the pair's face on its side.  False (nothing
    decided) when there is no such pair or two other walls end on one side (they would overlap)."""
    c, inc = node
    pairs = [(-(walls[i].thickness + walls[j].thickness), a, b) for a, (i, _, u) in enumerate(inc)
             for b, (j, _, v) in enumerate(inc) if a < b and float(u @ v) < THROUGH_COSINE]
    if not pairs:
        return False
    _, a, b = min(pairs)
    d = inc[a][2]
    others = [k for k in range(len(inc)) if k not in (a, b)]
    sides = [1.0 if float(inc[k][2] @ _perp(d)) > 0 else -1.0 for k in others]
    if len(set(sides)) != len(sides):
        return False
    for k in (a, b):
        i, end, u = inc[k]
        h = 0.5 * walls[i].thickness
        ends[(i, end)] = (c - _perp(u) * h, None, c + _perp(u) * h)
    for k, side in zip(others, sides):
        i, end, u = inc[k]
        h = 0.5 * walls[i].thickness
        # the face of the through wall on this side is the thicker of the pair's two halves there
        depth = max(0.5 * walls[inc[a][0]].thickness, 0.5 * walls[inc[b][0]].thickness)
        q = c + side * _perp(d) * depth
        pts = []
        for sgn in (-1.0, 1.0):
            f0 = c + sgn * _perp(u) * h
            s = _meet(f0, u, q, d)
            pts.append(f0 + (0.0 if s is None else s) * u)
        ends[(i, end)] = (pts[0], None, pts[1])
    for i, end, _ in inc:
        for j, e2, _ in inc:
            if j != i:
                joins.setdefault(i, []).append((walls[j].id, end, e2))
    return True


def _end(w, end):
    """(point, outgoing unit direction into the wall) of a wall's ``end``."""
    a, b = np.asarray(w.axis, float)
    d = (b - a) / np.linalg.norm(b - a)
    return (a, d) if end == "start" else (b, -d)


def _path_end(walls, i, end, tol):
    """End boundary of wall i's ``end`` where its axis meets the inside of another wall's axis (a T;
    the end on that axis, or short of it or past it by up to ``REACH`` thicknesses), or None."""
    w = walls[i]
    p, u = _end(w, end)
    h = 0.5 * w.thickness
    for j, o in enumerate(walls):
        if j == i:
            continue
        oa, ob = np.asarray(o.axis, float)
        L = np.linalg.norm(ob - oa)
        d = (ob - oa) / L
        if abs(float(u @ _perp(d))) < PARALLEL_SINE:
            continue
        s_meet = _meet(p, u, oa, d)  # the stem's axis line meets the through axis at p + s u
        x = p + s_meet * u
        t = float((x - oa) @ d)
        if not (tol < t < L - tol) or abs(s_meet) > REACH * max(w.thickness, o.thickness) + tol:
            continue
        side = 1.0 if float(u @ _perp(d)) > 0 else -1.0  # the through wall's face towards this wall
        q = oa + side * _perp(d) * 0.5 * o.thickness
        pts = []
        for sgn in (-1.0, 1.0):
            f0 = p + sgn * _perp(u) * h
            s = _meet(f0, u, q, d)
            pts.append(f0 + (0.0 if s is None else s) * u)
        return (pts[0], None, pts[1]), j
    return None


def wall_bodies(walls, tol: float = JOIN_TOLERANCE) -> dict:
    """{wall id: :class:`WallBody`} of ``walls`` (one storey's or several; joined per storey)."""
    out = {}
    for k in sorted({w.storey for w in walls}):
        group = [w for w in walls if w.storey == k]
        out.update(_storey_bodies(group, tol))
    return out


def _corners(walls, nodes, tol) -> list:
    """Nodes of two single wall ends whose axes meet within ``REACH`` of both ends (an L drawn to
    the faces or to the outer corner): one node at the axes' intersection, nearest pairs first."""
    single = [(n, node[1][0]) for n, node in enumerate(nodes) if len(node[1]) == 1]
    pairs = []
    for x, (n1, (i, e1, u)) in enumerate(single):
        for n2, (j, e2, v) in single[x + 1:]:
            if i == j:
                continue
            p, q = _end(walls[i], e1)[0], _end(walls[j], e2)[0]
            s, r = _meet(p, u, q, v), _meet(q, v, p, u)
            reach = REACH * max(walls[i].thickness, walls[j].thickness) + tol
            if s is not None and r is not None and abs(s) <= reach and abs(r) <= reach:
                pairs.append((abs(s) + abs(r), n1, n2, p + s * u))
    used: set = set()
    for _, n1, n2, c in sorted(pairs, key=lambda t: (t[0], t[1], t[2])):
        if n1 in used or n2 in used:
            continue
        used |= {n1, n2}
        nodes[n1] = [c, nodes[n1][1] + nodes[n2][1]]
        nodes[n2] = [c, []]
    return [node for node in nodes if node[1]]


def _storey_bodies(walls, tol) -> dict:
    ends: dict = {}
    joins: dict = {}
    notes: dict = {}
    for node in _corners(walls, _nodes(walls, tol), tol):
        if len(node[1]) >= 2:
            _node_ends(walls, node, ends, joins, notes)
            continue
        i, end, _ = node[1][0]
        t = _path_end(walls, i, end, tol)
        if t is not None:
            ends[(i, end)] = t[0]
            joins.setdefault(i, []).append((walls[t[1]].id, end, "path"))
    out = {}
    for i, w in enumerate(walls):
        a, b = np.asarray(w.axis, float)
        d = (b - a) / np.linalg.norm(b - a)
        n, h = _perp(d), 0.5 * w.thickness
        s_cw, s_c, s_ccw = ends.get((i, "start"), (a - n * h, None, a + n * h))  # start: cw = right face
        e_cw, e_c, e_ccw = ends.get((i, "end"), (b + n * h, None, b - n * h))  # end: cw = left face
        ring = [s_cw, e_ccw, e_c, e_cw, s_ccw, s_c]
        pts = np.array([[(p - a) @ d, (p - a) @ n] for p in ring if p is not None])
        out[w.id] = WallBody(w.id, _clean(pts), tuple(joins.get(i, ())), tuple(notes.get(i, ())))
    return out


def _clean(pts, eps: float = 1e-9):
    """Drop repeated and collinear vertices of a closed outline."""
    keep = []
    m = len(pts)
    for k in range(m):
        p, q, r = pts[k - 1], pts[k], pts[(k + 1) % m]
        if np.linalg.norm(q - p) < eps:
            continue
        cross = (q[0] - p[0]) * (r[1] - q[1]) - (q[1] - p[1]) * (r[0] - q[0])
        if abs(cross) < eps * max(1.0, float(np.linalg.norm(r - p))):
            continue
        keep.append(q)
    return np.array(keep) + 0.0


def axis_frame(wall):
    """(start (2,), unit direction (2,), left normal (2,), length) of a wall's axis."""
    a, b = np.asarray(wall.axis, float)
    L = float(np.linalg.norm(b - a))
    d = (b - a) / L
    return a, d, _perp(d), L


def to_plan(wall, pts) -> np.ndarray:
    """Wall-frame points (x along the axis, y to its left) -> plan (x, y)."""
    a, d, n, _ = axis_frame(wall)
    p = np.asarray(pts, float).reshape(-1, 2)
    return a + p[:, :1] * d + p[:, 1:] * n


def opening_span(wall, opening) -> tuple:
    """(u0, u1): the opening along its wall's axis from the axis start, clipped to the wall."""
    a, d, _, L = axis_frame(wall)
    u = float((np.asarray(opening.centre, float) - a) @ d)
    return max(u - 0.5 * opening.width, 0.0), min(u + 0.5 * opening.width, L)


def opening_quad(wall, opening) -> np.ndarray:
    """(4, 3) corners of an opening on its wall's axis plane: bl, br, tr, tl seen from the axis' right."""
    u0, u1 = opening_span(wall, opening)
    (p0, p1) = to_plan(wall, [(u0, 0.0), (u1, 0.0)])
    z0, z1 = opening.sill, opening.sill + opening.height
    return np.array([[*p0, z0], [*p1, z0], [*p1, z1], [*p0, z1]])


def opening_outline(wall, opening) -> np.ndarray:
    """(k, 3) outline of an opening on its wall's axis plane, counter-clockwise seen from the axis' right:
    its :func:`opening_quad`, or for a round window (``shape`` "round") the polygon on the circle
    inscribed in that square (:func:`pcrecon.geometry.circles.circle_polygon`)."""
    if getattr(opening, "shape", "rectangle") != "round":
        return opening_quad(wall, opening)
    u0, u1 = opening_span(wall, opening)
    r = 0.5 * min(u1 - u0, opening.height)
    uz = np.array(circle_polygon(0.5 * (u0 + u1), opening.sill + 0.5 * opening.height, r))
    return np.column_stack([to_plan(wall, np.column_stack([uz[:, 0], np.zeros(len(uz))])), uz[:, 1]])


def prism(outline, z0: float, z1: float) -> tuple:
    """(2k, 3) vertices and faces (index tuples: two k-gons and k quads, outward) of a plan outline
    (counter-clockwise) extruded from z0 to z1."""
    p = np.asarray(outline, float).reshape(-1, 2)
    k = len(p)
    verts = np.vstack([np.c_[p, np.full(k, z0)], np.c_[p, np.full(k, z1)]])
    faces = [tuple(range(k - 1, -1, -1)), tuple(range(k, 2 * k))]
    faces += [(i, (i + 1) % k, k + (i + 1) % k, k + i) for i in range(k)]
    return verts, faces


def prism_edges(outline, z0: float, z1: float) -> np.ndarray:
    """(3k, 2, 3) edges of the prism of a plan outline: bottom ring, top ring, verticals."""
    v, _ = prism(outline, z0, z1)
    k = len(v) // 2
    ring = [(i, (i + 1) % k) for i in range(k)]
    idx = ring + [(k + i, k + j) for i, j in ring] + [(i, k + i) for i in range(k)]
    return np.array([(v[i], v[j]) for i, j in idx])
