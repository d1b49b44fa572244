"""Rooms whose walls stand at any plan angle: polygon prisms with exact truth (issue 19).

A :class:`PolygonSpec` is an interior made of vertical prisms (a plan polygon,
counter-clockwise, and a floor and ceiling height each) in a *room frame*
(metres, Z up, floor at z = 0).  Their union is the room: a second prism over
part of the plan with a higher ceiling gives a room with two ceiling heights.
Openings (:class:`PolyOpening`) are cut through the wall of one outline edge at
any angle, with reveals through the wall thickness; windows may hold a pane.
:func:`polygon_scene` turns a spec into a :class:`~pcrecon.synth.scene.Scene`
(manifold3d CSG of extruded cross sections, the same triangle classes as the
Manhattan scenes: wall, floor, ceiling, reveal, facade, glass, clutter and the
exterior world of :func:`pcrecon.synth.scenes.exterior_world`), which
:func:`pcrecon.synth.scanner.simulate` scans.

:func:`polygon_truth` gives the exact truth in the scan's local frame: the
footprint polygon, the 3D corners of the interior solid, the wall directions,
the ceiling heights and the openings (kind, wall edge, width, height, sill).

The factories (deterministic by seed, random rotation and UTM offset):
:func:`pentagon` (one wall at 30 degrees, a door and a window in it),
:func:`wings` (two wings 45 degrees apart, one space), :func:`three_wings`
(three orientations), :func:`bay_room` (a bay window, 135-degree corners),
:func:`chamfered` (random corners of 30-150 degrees, two ceiling heights).
:data:`TUNING_SEEDS` were used while the method was tuned;
:data:`HELD_OUT_SEEDS` only for the final figures.

Modules: this one holds the factories; the spec and its scene are
:mod:`pcrecon.synth.polygon_spec`, the truth :mod:`pcrecon.synth.polygon_groundtruth`, the
openings in curved walls :mod:`pcrecon.synth.polygon_arcs`.  Every name stays importable
from here.
"""

from __future__ import annotations

import numpy as np

from pcrecon.geometry.meshes import box_mesh
from pcrecon.synth.scene import Scene

# (the parts, each importable from here as before the split)
from pcrecon.synth.polygon_groundtruth import PolygonTruth, _angle_deg, polygon_truth  # noqa: F401
from pcrecon.synth.polygon_spec import (  # noqa: F401
    _RGB,
    GLASS_RECESS,
    GLASS_TRANSMITTANCE,
    PolygonSpec,
    PolyOpening,
    _clutter_objects,
    _cut,
    _glass_objects,
    _grown,
    _in_cuts,
    _shell_objects,
    interior_manifold,
    polygon_scene,
)

#: seeds used while tuning (every factory), and the seeds kept for the final figures
TUNING_SEEDS = (0, 1, 2)
HELD_OUT_SEEDS = (101, 102, 103)


# ------------------------------------------------------------------ factories
def _rect(centre, size, angle: float) -> np.ndarray:
    """Counter-clockwise rectangle (4, 2) of ``size`` centred on ``centre``, turned by ``angle``."""
    w, d = 0.5 * np.asarray(size, float)
    c, s = np.cos(angle), np.sin(angle)
    local = np.array([[-w, -d], [w, -d], [w, d], [-w, d]])
    return local @ np.array([[c, s], [-s, c]]) + np.asarray(centre, float)


def _ring(geom) -> np.ndarray:
    g = geom.simplify(1e-9)
    ring = np.asarray(g.exterior.coords)[:-1]
    return ring if g.exterior.is_ccw else ring[::-1]


def _union(*polys) -> np.ndarray:
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    return _ring(unary_union([Polygon(p) for p in polys]))


def _edge(ring: np.ndarray, direction_deg: float, min_len: float = 2.0) -> tuple:
    """The outline edge of at least ``min_len`` closest in direction to ``direction_deg`` (the longest of ties)."""
    best, key = None, None
    for i in range(len(ring)):
        a, b = ring[i], ring[(i + 1) % len(ring)]
        e = b - a
        if np.linalg.norm(e) < min_len:
            continue
        ang = np.rad2deg(np.arctan2(e[1], e[0])) % 360.0
        dev = abs((ang - direction_deg + 180.0) % 360.0 - 180.0)
        k = (round(dev, 3), -np.linalg.norm(e))
        if key is None or k < key:
            best, key = (tuple(a), tuple(b)), k
    return best


def _length(edge) -> float:
    return float(np.hypot(*(np.subtract(edge[1], edge[0]))))


def _door(edge, s0, floor=0.0, width=0.9, height=2.1) -> PolyOpening:
    return PolyOpening("door", edge[0], edge[1], s0, width, floor, floor + height)


def _window(edge, s0, floor=0.0, width=1.2, sill=0.9, height=1.2) -> PolyOpening:
    return PolyOpening("window", edge[0], edge[1], s0, width, floor + sill, floor + sill + height)


def _oriented_box(centre, size, angle: float):
    v, t = box_mesh(-0.5 * np.asarray(size, float), 0.5 * np.asarray(size, float))
    c, s = np.cos(angle), np.sin(angle)
    v = v @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) + np.asarray(centre, float)
    return v, t


def _clutter(ring: np.ndarray, stations: np.ndarray, openings, rng, n_desks: int = 3,
             n_cabinets: int = 1) -> tuple:
    """Desks at random angles in the room, cabinets against the longest walls, clear of stations and openings."""
    from shapely.geometry import Point, Polygon, box as sbox
    from shapely import affinity

    room = Polygon(ring)
    taken = [Point(p[:2]).buffer(1.0) for p in stations]
    for o in openings:
        a, u, n = o.frame()
        c = a + (o.s0 + 0.5 * o.width) * u
        taken.append(Point(c + 0.6 * n).buffer(0.5 * o.width + 0.6))
    out = []
    inner = room.buffer(-0.3)
    for _ in range(60 * n_desks):
        if sum(1 for _ in out) >= n_desks:
            break
        x, y = rng.uniform(*np.c_[ring.min(axis=0), ring.max(axis=0)].T)
        size = (rng.uniform(0.8, 1.6), rng.uniform(0.6, 0.8), 0.75)
        ang = rng.uniform(0, np.pi)
        fp = affinity.rotate(sbox(x - size[0] / 2, y - size[1] / 2, x + size[0] / 2, y + size[1] / 2), ang,
                             use_radians=True)
        if not inner.contains(fp) or any(fp.intersects(t) for t in taken):
            continue
        taken.append(fp.buffer(0.3))
        out.append(_oriented_box((x, y, 0.375), size, ang))
    order = sorted(range(len(ring)), key=lambda i: -np.linalg.norm(ring[(i + 1) % len(ring)] - ring[i]))
    for i in order[:n_cabinets]:
        a, b = ring[i], ring[(i + 1) % len(ring)]
        u = (b - a) / np.linalg.norm(b - a)
        n = np.array([-u[1], u[0]])
        for f in (0.5, 0.25, 0.75):
            c = a + f * (b - a) + 0.25 * n
            fp = Point(c).buffer(0.6)
            if inner.buffer(0.1).contains(Point(c)) and not any(fp.intersects(t) for t in taken):
                taken.append(fp)
                out.append(_oriented_box((c[0], c[1], 0.95), (1.0, 0.45, 1.9), np.arctan2(u[1], u[0])))
                break
    return tuple(out)


def _placement(rng) -> tuple[float, np.ndarray]:
    rot = float(rng.uniform(0, 2 * np.pi))
    if rng.random() < 0.5:
        tr = np.array([rng.uniform(3e5, 7e5), rng.uniform(5.0e6, 5.9e6), rng.uniform(0, 400)])
    else:
        tr = rng.uniform(-20, 20, 3)
    return rot, tr


def _make(name: str, seed: int, ring: np.ndarray, openings, stations, height: float, rng,
          extra_parts=(), arcs=(), **kw) -> Scene:
    stations = np.asarray(stations, float)
    clutter = _clutter(ring, stations, openings, rng)
    spec = PolygonSpec(((ring, 0.0, height),) + tuple(extra_parts), tuple(openings), clutter, arcs=tuple(arcs))
    rot, tr = _placement(rng)
    return polygon_scene(spec, stations, rotation=rot, translation=tr, seed=seed, name=f"{name}:{seed}", **kw)


def pentagon(seed: int = 0, **kw) -> Scene:
    """A pentagon: a rectangle with one corner cut by a wall at 30 degrees (a door and a window in it)."""
    rng = np.random.default_rng([seed, 19, 1])
    W, D, a = rng.uniform(6.5, 7.5), rng.uniform(4.6, 5.4), rng.uniform(1.6, 2.2)
    L = (D - a) / np.sin(np.deg2rad(30))
    ring = np.array([[0, 0], [W, 0], [W, a], [W - L * np.cos(np.deg2rad(30)), D], [0, D]])
    slant = (tuple(ring[2]), tuple(ring[3]))
    h = rng.uniform(2.6, 2.9)
    ops = [_door(slant, 0.8), _window(slant, L - 2.3), _window((tuple(ring[0]), tuple(ring[1])), 1.8)]
    st = [[0.45 * W, 0.45 * D, 1.5]]
    return _make("pentagon", seed, ring, ops, st, h, rng, **kw)


def wings(seed: int = 0, **kw) -> Scene:
    """Two wings 45 degrees apart joined into one space (openings in the turned wing)."""
    rng = np.random.default_rng([seed, 19, 2])
    la, wa = rng.uniform(7.0, 8.5), rng.uniform(3.8, 4.4)
    lb, wb = rng.uniform(5.5, 6.5), rng.uniform(3.6, 4.2)
    A = _rect((la / 2, wa / 2), (la, wa), 0.0)
    t = np.deg2rad(45)
    cb = np.array([la - 2.0, wa / 2]) + (lb / 2) * np.array([np.cos(t), np.sin(t)])
    B = _rect(cb, (lb, wb), t)
    ring = _union(A, B)
    e45 = _edge(ring, 45.0)
    e225 = _edge(ring, 225.0)
    ops = [_door(e45, 0.9), _window(e225, _length(e225) - 1.8), _window(_edge(ring, 180.0), 1.5)]
    st = [[la * 0.35, wa / 2, 1.5], [cb[0] + 0.8, cb[1] + 0.8, 1.5]]
    return _make("wings", seed, ring, ops, st, rng.uniform(2.6, 2.9), rng, **kw)


def three_wings(seed: int = 0, **kw) -> Scene:
    """A hub with two wings at 30 and 150 degrees: three wall orientations (0, 30, 60 mod 90) in one space."""
    rng = np.random.default_rng([seed, 19, 3])
    hub = _rect((0, 0), (rng.uniform(4.8, 5.6), rng.uniform(4.8, 5.6)), 0.0)
    parts, st = [hub], [[0.0, 0.0, 1.5]]
    for ang in (30.0, 150.0):
        t = np.deg2rad(ang)
        d = np.array([np.cos(t), np.sin(t)])
        ln, wd = rng.uniform(4.0, 4.8), rng.uniform(2.8, 3.4)
        c = (1.2 + ln / 2) * d
        parts.append(_rect(c, (ln, wd), t))
        st.append([*(c + 0.6 * d), 1.5])
    ring = _union(*parts)
    e30, e150 = _edge(ring, 30.0), _edge(ring, 330.0)
    ops = [_window(e30, 0.8, width=1.0), _door(e150, 0.7), _window(_edge(ring, 270.0), 0.5)]
    return _make("three_wings", seed, ring, ops, st, rng.uniform(2.6, 2.9), rng, **kw)


#: narrowest window the factories cut (metres): a bay front of 0.5 m would otherwise get a 10 cm "window"
MIN_WINDOW = 0.4


def bay_room(seed: int = 0, **kw) -> Scene:
    """A rectangle with a bay window (45-degree sides, windows in all three bay faces)."""
    rng = np.random.default_rng([seed, 19, 4])
    W, D = rng.uniform(5.8, 6.8), rng.uniform(4.2, 4.8)
    x0, bw, bd = rng.uniform(1.6, 2.2), rng.uniform(2.4, 2.8), rng.uniform(0.8, 1.0)
    ring = np.array([[0, 0], [W, 0], [W, D], [x0 + bw, D], [x0 + bw - bd, D + bd], [x0 + bd, D + bd],
                     [x0, D], [0, D]])
    side_r, front, side_l = ((tuple(ring[i]), tuple(ring[i + 1])) for i in (3, 4, 5))
    ls = _length(side_r)
    ops = [_window(side_r, 0.25, width=ls - 0.5)]
    if _length(front) - 0.4 >= MIN_WINDOW:  # (a front of 0.4-1.2 m: a window only where one fits)
        ops.append(_window(front, 0.2, width=_length(front) - 0.4))
    ops += [_window(side_l, 0.25, width=ls - 0.5), _door((tuple(ring[0]), tuple(ring[1])), 1.0)]
    st = [[W / 2, D / 2, 1.5]]
    return _make("bay", seed, ring, ops, st, rng.uniform(2.6, 2.9), rng, **kw)


def chamfered(seed: int = 0, **kw) -> Scene:
    """A rectangle with two corners cut at random angles (corners 120-150 degrees) and a
    higher ceiling over one end (a second prism): several ceiling heights on a polygon."""
    rng = np.random.default_rng([seed, 19, 5])
    W, D = rng.uniform(7.0, 8.0), rng.uniform(5.0, 5.8)
    ring = [[0, 0]]
    a1 = np.deg2rad(rng.uniform(30, 60))  # cut of the (W, 0) corner
    c1 = rng.uniform(1.6, 2.2)
    ring += [[W - c1, 0], [W, c1 * np.tan(a1)]]
    a2 = np.deg2rad(rng.uniform(30, 60))  # cut of the (0, D) corner
    c2 = rng.uniform(1.6, 2.2)
    ring += [[W, D], [c2, D], [0, D - c2 * np.tan(a2)]]
    ring = np.array(ring, float)
    h1 = rng.uniform(2.5, 2.7)
    h2 = h1 + rng.uniform(0.4, 0.6)
    xc = rng.uniform(0.55, 0.62) * W
    from shapely.geometry import Polygon, box as sbox

    high = _ring(Polygon(ring).intersection(sbox(xc, -1, W + 1, D + 1)))
    e1 = (tuple(ring[1]), tuple(ring[2]))
    e2 = (tuple(ring[4]), tuple(ring[5]))
    ops = [_door(e1, 0.5 * (_length(e1) - 0.9)), _window(e2, 0.5 * (_length(e2) - 1.0), width=1.0)]
    st = [[0.35 * W, 0.5 * D, 1.5], [0.8 * W, 0.55 * D, 1.5]]
    return _make("chamfered", seed, ring, ops, st, h1, rng, extra_parts=((high, 0.0, h2),), **kw)


#: chords of the generated circles lie within this of them (metres): far below the 5 cm of
#: the surface scores and the 1 cm asked of the radius
ARC_TOL = 0.0005


def curved(seed: int = 0, arc_openings: bool = False, **kw) -> Scene:
    """A rectangle with a rounded corner (a quarter circle of radius 1.5-2.5 m, tangent to both
    walls) and one long side bulging outwards on a circle of radius up to 6 m (real corners at
    its ends): two curved walls, a door and a window in the straight ones.  ``arc_openings``:
    also a window and a door in the bulge (radial jambs,
    :mod:`pcrecon.synth.polygon_arcs`); the same room otherwise."""
    from pcrecon.anyangle.curved import arc_points

    rng = np.random.default_rng([seed, 19, 6])
    W, D = rng.uniform(5.6, 6.6), rng.uniform(4.4, 5.2)
    r1 = rng.uniform(1.5, 2.5)
    r2 = rng.uniform(0.5 * W + 0.6, 6.0)
    c1 = (W - r1, r1)
    h = np.sqrt(r2 ** 2 - (0.5 * W) ** 2)
    c2 = (0.5 * W, D - h)
    b0 = np.arctan2(h, 0.5 * W)
    corner = arc_points(c1, r1, -0.5 * np.pi, 0.0, ARC_TOL, inscribed=True)
    bulge = arc_points(c2, r2, b0, np.pi - b0, ARC_TOL, inscribed=True)
    ring = np.vstack([[[0.0, 0.0]], corner, bulge])
    left = (tuple(bulge[-1]), (0.0, 0.0))
    bottom = ((0.0, 0.0), tuple(corner[0]))
    ops = [_door(bottom, 0.8), _window(left, 0.5 * (_length(left) - 1.2))]
    if arc_openings:
        from pcrecon.synth.polygon_arcs import arc_opening

        half = 0.5 * np.pi - b0  # (half the bulge's angle)
        ops += [arc_opening("window", c2, r2, 0.5 * np.pi - 0.45 * half, 1.2, 0.9, 2.1),
                arc_opening("door", c2, r2, 0.5 * np.pi + 0.45 * half, 0.9, 0.0, 2.1)]
    st = [[0.45 * W, 0.5 * D, 1.5]]
    return _make("curved_open" if arc_openings else "curved", seed, ring, ops, st, rng.uniform(2.6, 2.9), rng, arcs=((c1, r1), (c2, r2)), **kw)


def curved_in(seed: int = 0, arc_openings: bool = False, **kw) -> Scene:
    """A rectangle whose far long side curves into the room (the room outside its circle, radius
    3.6-6 m, concave seen from inside), a door and a window in the straight walls.
    ``arc_openings``: also a door and a window in the curved wall; the same room otherwise."""
    from pcrecon.anyangle.curved import arc_points

    rng = np.random.default_rng([seed, 19, 7])
    W, D = rng.uniform(5.6, 6.6), rng.uniform(4.6, 5.4)
    r = rng.uniform(0.5 * W + 0.6, 6.0)
    h = np.sqrt(r ** 2 - (0.5 * W) ** 2)
    c = (0.5 * W, D + h)
    b0 = np.arctan2(-h, 0.5 * W)  # (W, D) seen from the centre, below it
    arc = arc_points(c, r, b0, -np.pi - b0, ARC_TOL, inscribed=True)  # clockwise to (0, D)
    ring = np.vstack([[[0.0, 0.0], [W, 0.0]], arc])
    bottom, right = ((0.0, 0.0), (W, 0.0)), ((W, 0.0), tuple(arc[0]))
    ops = [_door(bottom, 1.0), _window(right, 0.5 * (_length(right) - 1.2))]
    if arc_openings:
        from pcrecon.synth.polygon_arcs import arc_opening

        half = b0 + 0.5 * np.pi  # (half the arc's angle)
        ops += [arc_opening("door", c, r, -0.5 * np.pi + 0.45 * half, 0.9, 0.0, 2.1, room_inside=False),
                arc_opening("window", c, r, -0.5 * np.pi - 0.45 * half, 1.2, 0.9, 2.1, room_inside=False)]
    st = [[0.5 * W, 0.3 * D, 1.5]]
    return _make("curved_in_open" if arc_openings else "curved_in", seed, ring, ops, st, rng.uniform(2.6, 2.9), rng, arcs=((c, r),), **kw)


#: the factories, by name (``curved``: the curved walls of issue 19, figures of their own)
POLYGON_SCENES = {"pentagon": pentagon, "wings": wings, "three_wings": three_wings, "bay": bay_room,
                  "chamfered": chamfered}
CURVED_SCENES = {"curved": curved, "curved_in": curved_in}

# (the curved rooms with openings in their curved walls: pcrecon.synth.polygon_arcs)
from pcrecon.synth.polygon_arcs import ARC_OPENING_SCENES, curved_in_open, curved_open  # noqa: E402,F401
