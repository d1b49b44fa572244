"""Rooms made independent of the reconstruction's assumptions (issue 17).

:func:`wild_room` takes the random interior of :func:`pcrecon.synth.scenes.random_room`
(its boxes, openings and stations) and draws everything else from wide ranges:

* walls 0.1-0.4 m thick (window and door reveals of that depth);
* an outside world at other heights: the ground 0.5-2 m below the floor, a closed
  world (an inverted box) whose top lies 2-6 m above the highest ceiling, and 2-4
  large blocks 1.5-8 m outside the facades, seen through the openings;
* clutter: desks, cabinets, thin free-standing panels (2 x 1.5 m, 3 cm), a bookcase
  covering about half of one wall, open door leaves turned 70-110 degrees into the room
  (hinged on the jamb away from the nearest station, which then sees the doorway);
* scanner: angular step 0.25-1.1 degrees (spacing up to ~10 cm on the far walls), a
  density factor per object (0.35-1, as dark or glossy surfaces return fewer pulses)
  and 0.1 % mixed pixels spread uniformly through the room's volume.

The settings are drawn by ``seed`` and recorded in ``scan_wild``'s info; the ground
truth is that of the interior boxes (:func:`pcrecon.synth.groundtruth.ground_truth`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pcrecon.geometry.meshes import box_mesh
from pcrecon.synth.scene import SceneObject

#: closed outside world: an inverted box (its faces seen from inside)
_WORLD_RGB = (0.55, 0.57, 0.60)


def _inverted_box(lo, hi):
    v, t = box_mesh(lo, hi)
    return v, t[:, ::-1]


def _outside_objects(spec, rng: np.random.Generator, settings: dict) -> list[SceneObject]:
    bx = spec.box_array()
    t, s = spec.wall_thickness, spec.slab_thickness
    lo = bx[:, 0].min(axis=0) - t
    hi = bx[:, 1].max(axis=0) + t
    floor = bx[:, 0, 2].min()
    drop = float(rng.uniform(0.5, 2.0))
    top = float(bx[:, 1, 2].max() + s + rng.uniform(2.0, 6.0))
    reach = float(rng.uniform(10.0, 25.0))
    settings.update(ground_drop=drop, world_top=top - bx[:, 1, 2].max(), world_reach=reach)
    wlo = np.array([lo[0] - reach, lo[1] - reach, floor - drop])
    whi = np.array([hi[0] + reach, hi[1] + reach, top])
    v, tri = _inverted_box(wlo, whi)
    objs = [SceneObject("world", "ground", v, tri, _WORLD_RGB, 0.4)]
    # the shell stands on a plinth down to the ground (no gap under the floor slab)
    v, tri = box_mesh([lo[0], lo[1], floor - drop], [hi[0], hi[1], floor - s])
    objs.append(SceneObject("plinth", "facade", v, tri, (0.6, 0.55, 0.5), 0.5))
    n = int(rng.integers(2, 5))
    placed = []
    for k in range(200):
        if len(placed) >= n:
            break
        side = int(rng.integers(4))
        ax, far = side // 2, side % 2
        u = 1 - ax
        gap = rng.uniform(1.5, 8.0)
        size = rng.uniform([1.0, 1.0, 1.0], [6.0, 6.0, top - floor + drop])
        b_lo, b_hi = np.zeros(3), np.zeros(3)
        if far:
            b_lo[ax] = hi[ax] + gap
        else:
            b_lo[ax] = lo[ax] - gap - size[ax]
        b_hi[ax] = b_lo[ax] + size[ax]
        b_lo[u] = rng.uniform(lo[u] - 3, hi[u] + 3 - size[u])
        b_hi[u] = b_lo[u] + size[u]
        b_lo[2], b_hi[2] = floor - drop, floor - drop + size[2]
        if b_hi[ax] > whi[ax] - 0.5 or b_lo[ax] < wlo[ax] + 0.5:
            continue
        if any(np.all(b_lo[:2] < ph[:2] + 0.5) and np.all(b_hi[:2] > pl[:2] - 0.5) for pl, ph in placed):
            continue
        placed.append((b_lo, b_hi))
        v, tri = box_mesh(b_lo, b_hi)
        objs.append(SceneObject(f"outside:{len(placed) - 1}", "exterior", v, tri, (0.5, 0.45, 0.4), 0.5))
    return objs


def _wall_spots(spec):
    # (axis, coord, inward sign, u0, u1, floor, top) of the box sides that are walls
    bx = spec.box_array()
    out = []
    for lo, hi in bx:
        for ax in (0, 1):
            for side, coord in ((1, lo[ax]), (-1, hi[ax])):
                probe = 0.5 * (lo + hi)
                probe[ax] = coord - side * 0.05
                if spec.inside(probe[None])[0]:
                    continue  # an interior side shared with another box
                out.append((ax, float(coord), side, float(lo[1 - ax]), float(hi[1 - ax]), float(lo[2]), float(hi[2])))
    return out


def _clear_of_openings(spec, ax, coord, u0, u1, depth) -> bool:
    for o in spec.openings:
        if o.axis == ax and abs(o.coord - coord) < 1e-6 and o.u0 < u1 + 0.1 and o.u1 > u0 - 0.1:
            return False
    return True


def _extra_clutter(spec, stations, rng: np.random.Generator, settings: dict) -> list[SceneObject]:
    objs = []
    walls = _wall_spots(spec)
    # a bookcase over about half of one wall (0.35 m deep, 1.8-2.2 m high)
    for _ in range(30):
        ax, coord, side, u0, u1, z0, z1 = walls[int(rng.integers(len(walls)))]
        length = 0.5 * (u1 - u0)
        a = float(rng.uniform(u0 + 0.05, u1 - length - 0.05))
        if not _clear_of_openings(spec, ax, coord, a, a + length, 0.35):
            continue
        lo, hi = np.zeros(3), np.zeros(3)
        lo[1 - ax], hi[1 - ax] = a, a + length
        d0, d1 = sorted([coord + side * 0.01, coord + side * 0.36])
        lo[ax], hi[ax] = d0, d1
        lo[2], hi[2] = z0, z0 + min(z1 - z0 - 0.3, rng.uniform(1.8, 2.2))
        if _near_station(lo, hi, stations, 0.6):
            continue
        v, t = box_mesh(lo, hi)
        objs.append(SceneObject("clutter:bookcase:0", "clutter", v, t, (0.5, 0.35, 0.25), 0.45))
        settings["bookcase"] = [lo.tolist(), hi.tolist()]
        break
    # a thin free-standing panel, 2 m x 1.5 m x 3 cm
    bx = spec.box_array()
    for _ in range(60):
        b = bx[int(rng.integers(len(bx)))]
        ax = int(rng.integers(2))
        u = 1 - ax
        if b[1, u] - b[0, u] < 2.6 or b[1, ax] - b[0, ax] < 1.5:
            continue
        lo, hi = np.zeros(3), np.zeros(3)
        lo[u] = rng.uniform(b[0, u] + 0.3, b[1, u] - 2.3)
        hi[u] = lo[u] + 2.0
        lo[ax] = rng.uniform(b[0, ax] + 0.6, b[1, ax] - 0.6)
        hi[ax] = lo[ax] + 0.03
        lo[2], hi[2] = b[0, 2], b[0, 2] + 1.5
        if _near_station(lo, hi, stations, 0.7):
            continue
        v, t = box_mesh(lo, hi)
        objs.append(SceneObject("clutter:panel:0", "clutter", v, t, (0.35, 0.42, 0.55), 0.5))
        break
    # open door leaves, hinged at one jamb, turned into the room
    for i, o in enumerate(spec.openings):
        if o.kind != "door" or o.closed:
            continue
        sign = spec.inward_sign(o)
        ang = np.radians(rng.uniform(70, 110))
        # hinged on the jamb away from the nearest station: a leaf swung toward the
        # station would hide the whole doorway from it (nothing to detect)
        st = np.asarray(stations, float)
        c = np.zeros(3)
        c[o.axis], c[1 - o.axis] = o.coord, 0.5 * (o.u0 + o.u1)
        su = st[int(np.argmin(np.linalg.norm(st[:, :2] - c[:2], axis=1))), 1 - o.axis]
        hinge_u = o.u0 if su > 0.5 * (o.u0 + o.u1) else o.u1
        rng.random()  # (the draw of the former random side: the seeds' other draws stay)
        dirn = 1.0 if hinge_u == o.u0 else -1.0
        w = o.u1 - o.u0
        # leaf rectangle from the hinge: along the wall by w cos(ang), into the room by w sin(ang)
        p0 = np.zeros(2)
        p0[o.axis], p0[1 - o.axis] = o.coord + sign * 0.02, hinge_u
        e = np.zeros(2)
        e[o.axis], e[1 - o.axis] = sign * np.sin(ang), dirn * np.cos(ang)
        nrm = np.array([-e[1], e[0]]) * 0.02
        q = [p0 - nrm, p0 + nrm, p0 + nrm + w * e, p0 - nrm + w * e]
        verts, tris = [], []
        for z in (o.z0 + 0.01, o.z1 - 0.01):
            verts += [[x, y, z] for x, y in q]
        verts = np.asarray(verts)
        tris = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5],
                         [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
        objs.append(SceneObject(f"door_leaf_open:{i}", "door_leaf", verts, tris, (0.6, 0.42, 0.28), 0.5))
    return objs


def _near_station(lo, hi, stations, r) -> bool:
    st = np.asarray(stations, float)
    return bool(np.any(np.all((st[:, :2] > lo[:2] - r) & (st[:, :2] < hi[:2] + r), axis=1)))


def wild_scene(seed: int = 0):
    """The scene of :func:`scan_wild` (see the module docstring) and its drawn settings."""
    from pcrecon.synth.scenes import manhattan_scene, random_room

    rng = np.random.default_rng([seed, 17])
    base = random_room(seed, exterior=False)
    spec = base.spec
    settings: dict = {"wall_thickness": float(np.round(rng.uniform(0.1, 0.4), 3))}
    scene = manhattan_scene(spec.boxes, spec.openings, spec.clutter, base.stations,
                            wall_thickness=settings["wall_thickness"], exterior=False,
                            rotation=base.rotation, translation=base.translation, seed=seed,
                            name=f"wild{seed}", default_step_deg=0.3)
    extra = _outside_objects(scene.spec, rng, settings) + _extra_clutter(scene.spec, base.stations, rng, settings)
    return replace(scene, objects=scene.objects + tuple(extra)), settings, rng


def scan_wild(seed: int = 0, step_deg: float | None = None):
    """Scan of :func:`wild_scene`: ``(PointCloud, GroundTruth, settings dict)``.

    ``step_deg`` None draws it from 0.25-1.1 degrees.  After the scan, each object keeps a
    random 35-100 % of its points, and 0.1 % of the points are added uniformly through the
    bounding box of the interior (mixed pixels that no depth jump explains).
    """
    from pcrecon.cloud import PointCloud
    from pcrecon.synth import scan

    scene, settings, rng = wild_scene(seed)
    step = float(rng.uniform(0.25, 1.1)) if step_deg is None else float(step_deg)
    settings["step_deg"] = step
    cloud, gt = scan(scene, seed=seed, step_deg=step)
    obj = np.asarray(cloud.attributes["object_id"])
    dens = rng.uniform(0.35, 1.0, len(scene.objects))
    keep = rng.random(len(obj)) < dens[obj]
    xyz = cloud.xyz[keep]
    attrs = {k: np.asarray(v)[keep] for k, v in cloud.attributes.items()}
    n_mix = int(round(0.001 * len(xyz)))
    bx = scene.spec.box_array()
    lo_r, hi_r = bx[:, 0].min(axis=0), bx[:, 1].max(axis=0)
    room = rng.uniform(lo_r, hi_r, (n_mix, 3))
    mix = gt.to_local(room)
    xyz = np.vstack([xyz, mix])
    for k, v in attrs.items():
        pad = np.zeros((n_mix,) + v.shape[1:], dtype=v.dtype)
        if k == "object_id" or k == "scan_index":
            pad[...] = -1 if k == "object_id" else 0
        attrs[k] = np.concatenate([v, pad])
    settings.update(points=int(len(xyz)), mixed=n_mix)
    return PointCloud(xyz, cloud.offset, attrs, source=f"synth:wild{seed}"), gt, settings


def tilt_cloud(cloud, tilt_deg: float, azimuth_deg: float = 0.0):
    """The scan of a scanner set up out of level: ``cloud`` rotated by ``tilt_deg``
    about the horizontal axis at ``azimuth_deg``, through the cloud's median point.

    Returns ``(PointCloud, R, centre)`` with ``p_tilted = R @ (p - centre) + centre``
    (local frame); the ground truth stays in the level frame (map found geometry
    back with ``(p - centre) @ R + centre``).
    """
    from pcrecon.cloud import PointCloud

    a, b = np.radians(tilt_deg), np.radians(azimuth_deg)
    k = np.array([np.cos(b), np.sin(b), 0.0])
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    R = np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * (K @ K)
    centre = np.median(cloud.xyz, axis=0)
    xyz = (cloud.xyz - centre) @ R.T + centre
    return PointCloud(xyz, cloud.offset, dict(cloud.attributes), source=f"{cloud.source}:tilt{tilt_deg:g}"), R, centre
