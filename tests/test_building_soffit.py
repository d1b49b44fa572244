"""A room's lower ceiling part (a soffit) inside the lintel band is no wall evidence (issue 18, c2b26).

Tuning building 0 (1 storey, 7 rooms; the Cloud2BIM comparison) has rooms whose ceiling is in two
heights; the lower part (2.998 m, floor 0.406) is no level of the storey (its z peak stands only
2.5x over the walls' points), so it lay inside the band above the door heads and was taken for a
lintel over half the room.  A cabinet there then counted as a wall, the dotted-wall closing joined
it to the partition, the room stopped short of its wall face and the face's points went to the
corridor behind it: room 6 was refused ("the traced boundary has fewer than 3 corners").
"""

from __future__ import annotations

import numpy as np

from pcrecon.building import params as bprm
from pcrecon.building.free_space import free_space
from pcrecon.building.storeys import StoreyLevels

#: points per square metre of the synthetic surfaces (about a 1 degree scan a few metres away)
DENSITY = 900


def _plane(rng, x, y, z, n_per_m2=DENSITY):
    # uniform points on an axis-aligned rectangle; x, y, z each a value or a (lo, hi) range
    ranges = [v if isinstance(v, tuple) else (v, v) for v in (x, y, z)]
    area = np.prod([hi - lo for lo, hi in ranges if hi > lo])
    n = int(area * n_per_m2)
    return np.column_stack([rng.uniform(lo, hi, n) if hi > lo else np.full(n, lo) for lo, hi in ranges])


def _scene(soffit: bool):
    """A 6 x 4 m room, ceiling 3.0 m; over x > 3 a soffit at 2.6 m (above the door heads,
    under the storey's ceiling level); a cabinet 1.5 m tall, its back 0.5 m off the wall y = 4 (as in building 0),
    under the soffit."""
    rng = np.random.default_rng(0)
    parts = [_plane(rng, (0.0, 6.0), (0.0, 4.0), 0.0),                # floor
             _plane(rng, (0.0, 3.0 if soffit else 6.0), (0.0, 4.0), 3.0)]  # ceiling
    if soffit:
        parts += [_plane(rng, (3.0, 6.0), (0.0, 4.0), 2.6),            # the soffit
                  _plane(rng, 3.0, (0.0, 4.0), (2.6, 3.0))]            # its step up to the ceiling
    for x in (0.0, 6.0):
        parts.append(_plane(rng, x, (0.0, 4.0), (0.0, 3.0)))
    for y in (0.0, 4.0):
        parts.append(_plane(rng, (0.0, 6.0), y, (0.0, 3.0)))
    # the cabinet 3.6-5.6 x 3.1-3.5: front, top and sides (its back faces the wall, unseen)
    parts += [_plane(rng, (3.6, 5.6), 3.1, (0.0, 1.5)), _plane(rng, (3.6, 5.6), (3.1, 3.5), 1.5),
              _plane(rng, 3.6, (3.1, 3.5), (0.0, 1.5)), _plane(rng, 5.6, (3.1, 3.5), (0.0, 1.5))]
    xyz = np.vstack(parts)
    xyz += rng.normal(0.0, 0.002, xyz.shape)
    storey = StoreyLevels(index=0, elevation=0.0, floors=(0.0,), ceilings=(3.0,), z_lo=-np.inf, z_hi=np.inf)
    return xyz, storey


def _strip_free(fs, y0, y1, x0=3.8, x1=5.4):
    # share of the cells of x0..x1 x y0..y1 that are free space
    nx, ny = int(round((x1 - x0) / 0.05)), int(round((y1 - y0) / 0.05))
    xs, ys = np.meshgrid(x0 + 0.05 * np.arange(nx) + 0.025, y0 + 0.05 * np.arange(ny) + 0.025)
    flat, ok = fs.grid.index(np.column_stack([xs.ravel(), ys.ravel()]))
    assert ok.all()
    return float(fs.free.ravel()[flat].mean())


def test_furniture_under_a_soffit_does_not_cut_the_free_space():
    bp, _ = bprm.split({})
    cell = 0.05
    for soffit in (False, True):
        xyz, storey = _scene(soffit)
        fs = free_space(xyz, storey, bp, cell)
        # the cabinet (mid-height evidence with no wall going on above it) and the 0.5 m between
        # it and the wall are free: a room reaches its wall face behind the furniture
        assert _strip_free(fs, 3.15, 3.45) >= 0.9, soffit
        assert _strip_free(fs, 3.55, 3.7) >= 0.9, soffit
        # the walls themselves still bound the free space
        flat, _ = fs.grid.index(np.array([[4.5, 4.0], [0.0, 2.0], [6.0, 2.0], [4.5, 0.0]]))
        assert not fs.free.ravel()[flat].any()
        # the soffit is no lintel: nothing keeps the room's two ceiling parts apart
        flat, _ = fs.grid.index(np.array([[4.5, 1.5], [3.5, 2.0], [5.0, 1.0]]))
        assert not fs.apart.ravel()[flat].any(), soffit


def test_tuning_building_0_room_behind_the_corridor_keeps_its_wall_face():
    """The building itself: the face of truth room 2's partition with the corridor goes to room 2
    (out of its doorway's reach)."""
    import shapely
    from shapely.geometry import Polygon

    from pcrecon.building.reconstruct import plan_building, with_assignment
    from pcrecon.synth.building import random_building, scan_building

    b = random_building(0, storeys=1, rooms=7)
    cloud, st = scan_building(b, seed=0, step_deg=1.0)
    xyz = cloud.xyz
    plan = with_assignment(plan_building(xyz, None, np.asarray(st, float) - cloud.offset), xyz)
    room = b.truth.rooms_of(0)[2]
    fp = np.asarray(room.footprint)  # (the truth is in the scan's local frame)
    # its face on the corridor (00.07): the edge fp[1] -> fp[2], points within 2 cm inside it
    t = (fp[2] - fp[1]) / np.linalg.norm(fp[2] - fp[1])
    n = np.array([-t[1], t[0]])
    if (fp.mean(axis=0) - fp[1]) @ n < 0:
        n = -n
    rel = xyz[:, :2] - fp[1]
    s, u = rel @ n, rel @ t
    face = (s > 0.0) & (s < 0.02) & (u > 0.3) & (u < np.linalg.norm(fp[2] - fp[1]) - 0.3)
    for o in b.truth.openings:  # (the jambs of a doorway in this wall may go to either room)
        c = np.asarray(o.centre)[:2] - fp[1]
        if abs(c @ n) < 0.3:
            face &= np.abs(u - c @ t) > 0.5 * o.width + 0.3
    assert face.sum() > 500
    inside = shapely.contains_xy(Polygon(fp).buffer(-0.3), xyz[:, 0], xyz[:, 1])
    lab = plan.room_of[inside]
    own = np.bincount(lab[lab >= 0]).argmax()  # the room of its interior
    share = float(np.mean(plan.room_of[face] == own))
    # (main b3c59d6: 0.33, the rest went to the corridor; now 0.81, the room is modelled)
    assert share >= 0.7, share
