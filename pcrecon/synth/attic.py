"""Generated attic rooms (issue 19): a box under one or two roof slopes, for sloped-ceiling tests.

:func:`attic_scene` draws, from a seed, a rectangular room ``L x W`` (4-8 x 3-6 m) whose
ceiling is a lean-to slope (from a knee wall up to a full-height wall) or a gable roof of two
slopes meeting at a ridge (each pitched 20-50 degrees, independently), optionally cut by a flat
collar ceiling below the ridge; 2-4 boxes of clutter on the floor; placed with a random rotation
about z and offset.  Walls are 0.2 m boxes standing up past the roof (hidden behind it from
inside), the roof slopes and the collar are planes: what a scanner inside sees is the room's
ceiling height field ``z(x, y) = min(slopes, collar)``.

:class:`AtticTruth` holds the planes (local frame of the scan) and the room solid
(:func:`pcrecon.manhattan.slopes.clip_to_ceilings` of the footprint prism; the analytic planes,
not anything measured).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TruthSlope:
    """A true roof plane: ``normal . p = offset`` (local frame, normal up), pitch and fall (degrees)."""

    normal: np.ndarray
    offset: float
    pitch_deg: float
    falls_towards_deg: float


@dataclass(frozen=True, eq=False)
class AtticTruth:
    """Truth of an attic scene, local frame of its scan.

    Parameters
    ----------
    slopes : tuple of TruthSlope
    flat_top : float or None
        Collar ceiling height (None: none).
    solid : pcrecon.model.Mesh
        The room's interior solid.
    footprint : (4, 2) float64
        Plan corners of the room (counter-clockwise).
    floor : float
    spec : dict
        What was drawn (size, knee, pitches, rotation, ...).
    openings : tuple of pcrecon.model.Opening
        The doors and windows (``attic_scene(openings=True)``): rectangles on the walls' interior
        faces, local frame; ``wall_id`` 0-3 as in :mod:`pcrecon.synth.attic_openings`.
    """

    slopes: tuple
    flat_top: float | None
    solid: object
    footprint: np.ndarray
    floor: float
    spec: dict
    openings: tuple = ()


def _plane(p0: np.ndarray, normal_scene: np.ndarray, scene) -> TruthSlope:
    n = normal_scene / np.linalg.norm(normal_scene)
    c, s = np.cos(scene.rotation), np.sin(scene.rotation)
    nl = np.array([c * n[0] - s * n[1], s * n[0] + c * n[1], n[2]])
    q = scene.to_local(p0)
    pitch = float(np.degrees(np.arccos(nl[2])))
    return TruthSlope(nl, float(nl @ q), pitch, float(np.degrees(np.arctan2(nl[1], nl[0])) % 360.0))


#: the generator's ranges (metres, degrees): name -> (low, high); ``attic_scene(ranges=...)`` overrides them
RANGES = {"L": (4.0, 8.0), "W": (3.0, 6.0), "knee": (0.8, 1.6), "pitch": (20.0, 50.0)}


def attic_scene(seed: int, slopes: int | None = None, openings: bool = False, ranges: dict | None = None):
    """The scene and its truth: ``(scene, truth)``; ``slopes`` 1 or 2 (None: drawn from the seed).

    ``openings``: doors and windows in the walls (:mod:`pcrecon.synth.attic_openings`, drawn from a
    stream of their own: the room, roof and clutter are the seed's without them); ``truth.spec
    ["openings"]`` lists them, their interior-face rectangles (local frame) in ``truth.openings``.
    ``ranges`` overrides :data:`RANGES` (the same seed draws the same numbers within other bounds).
    """
    from pcrecon.geometry.meshes import box_mesh, quad_mesh
    from pcrecon.manhattan.slopes import clip_to_ceilings
    from pcrecon.synth.scene import Scene, SceneObject

    r = {**RANGES, **(ranges or {})}
    rng = np.random.default_rng(seed)
    k = int(slopes) if slopes is not None else int(rng.integers(1, 3))
    for _ in range(200):
        L, W = rng.uniform(*r["L"]), rng.uniform(*r["W"])
        knee = rng.uniform(*r["knee"])
        p1 = np.radians(rng.uniform(*r["pitch"]))
        p2 = np.radians(rng.uniform(*r["pitch"])) if k == 2 else None
        if k == 2:
            y_r = W * np.tan(p2) / (np.tan(p1) + np.tan(p2))  # the ridge: both slopes at the same height
            ridge = knee + y_r * np.tan(p1)
            st_y = y_r
        else:
            y_r, ridge = W, knee + W * np.tan(p1)
            st_y = W - 0.8
        if ridge > 5.5 or knee + st_y * np.tan(p1) < 2.3:
            continue
        break
    collar = None
    if ridge > 3.2 and rng.random() < 0.4:
        collar = float(rng.uniform(max(2.6, knee + 1.2), ridge - 0.4))
    t = 0.2
    objs = []
    rgb = (0.85, 0.84, 0.80)
    top = ridge + 1.0
    for i, (lo, hi) in enumerate((([-t, -t, -0.1], [L + t, 0, top]), ([-t, W, -0.1], [L + t, W + t, top]),
                                  ([-t, 0, -0.1], [0, W, top]), ([L, 0, -0.1], [L + t, W, top]))):
        v, tr = box_mesh(lo, hi)
        objs.append(SceneObject(f"wall:{i}", "wall", v, tr, rgb, 0.6))
    v, tr = quad_mesh(np.array([[-t, -t, 0], [L + t, -t, 0], [L + t, W + t, 0], [-t, W + t, 0]], float))
    objs.append(SceneObject("floor", "floor", v, tr, (0.6, 0.58, 0.55), 0.5))
    e = 0.5  # the roof planes run past the walls and past the ridge (hidden beyond)

    def z1(y):
        return knee + y * np.tan(p1)

    y1 = min(W + t, y_r + e) if k == 2 else W + t
    v, tr = quad_mesh(np.array([[-t, -t, z1(-t)], [L + t, -t, z1(-t)], [L + t, y1, z1(y1)], [-t, y1, z1(y1)]]))
    objs.append(SceneObject("roof:0", "roof", v, tr, (0.65, 0.30, 0.25), 0.5))
    if k == 2:
        def z2(y):
            return knee + (W - y) * np.tan(p2)

        y0 = y_r - e
        v, tr = quad_mesh(np.array([[-t, y0, z2(y0)], [L + t, y0, z2(y0)], [L + t, W + t, z2(W + t)],
                                    [-t, W + t, z2(W + t)]]))
        objs.append(SceneObject("roof:1", "roof", v, tr, (0.65, 0.30, 0.25), 0.5))
    if collar is not None:
        v, tr = quad_mesh(np.array([[-t, -t, collar], [L + t, -t, collar], [L + t, W + t, collar],
                                    [-t, W + t, collar]]))
        objs.append(SceneObject("collar", "ceiling", v, tr, (0.9, 0.9, 0.9), 0.6))
    # clutter: boxes on the floor, clear of the station
    st = np.array([L * rng.uniform(0.4, 0.6), st_y if k == 2 else st_y, 1.5])
    n_c = int(rng.integers(2, 5))
    placed, boxes = 0, []
    for _ in range(50):
        if placed == n_c:
            break
        sx, sy, sz = rng.uniform(0.4, 1.2), rng.uniform(0.4, 1.0), rng.uniform(0.4, 1.0)
        x0, y0 = rng.uniform(0.1, L - sx - 0.1), rng.uniform(0.1, W - sy - 0.1)
        if x0 - 0.5 < st[0] < x0 + sx + 0.5 and y0 - 0.5 < st[1] < y0 + sy + 0.5:
            continue
        if sz > knee + y0 * np.tan(p1) - 0.1:
            continue
        v, tr = box_mesh([x0, y0, 0.0], [x0 + sx, y0 + sy, sz])
        objs.append(SceneObject(f"clutter:{placed}", "clutter", v, tr, (0.4, 0.35, 0.3), 0.5))
        boxes.append((np.array([x0, y0]), np.array([x0 + sx, y0 + sy])))
        placed += 1
    drawn = []
    if openings:
        from pcrecon.synth.attic_openings import ceiling_over, draw_openings

        drawn = draw_openings(seed, L, W, knee, ceiling_over(knee, W, p1, p2, collar), k, boxes)
        objs = _walls_with_holes(objs, drawn, L, W, t, top, rgb)
    rot = float(rng.uniform(0, 2 * np.pi))
    trans = np.array([rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(0, 10)])
    scene = Scene(tuple(objs), st[None, :], rot, trans, f"attic:{seed}", None, 0.3)
    planes = [_plane(np.array([0.0, 0.0, knee]), np.array([0.0, -np.tan(p1), 1.0]), scene)]
    if k == 2:
        planes.append(_plane(np.array([0.0, W, knee]), np.array([0.0, np.tan(p2), 1.0]), scene))
    from pcrecon.model import Mesh

    fp = scene.to_local(np.array([[0, 0, 0], [L, 0, 0], [L, W, 0], [0, W, 0]], float))
    bv, bt = box_mesh([0, 0, 0], [L, W, top])
    prism = Mesh(scene.to_local(bv), bt)
    z0 = float(scene.to_local(np.zeros(3))[2])
    solid = clip_to_ceilings(prism, tuple(planes), None if collar is None else collar + z0)
    spec = dict(seed=int(seed), L=round(L, 3), W=round(W, 3), knee=round(knee, 3), slopes=k,
                pitches=[round(float(np.degrees(p1)), 3)] + ([round(float(np.degrees(p2)), 3)] if k == 2 else []),
                collar=None if collar is None else round(collar, 3), ridge=round(ridge, 3),
                rotation_deg=round(np.degrees(rot), 2), clutter=placed)
    if openings:
        spec["openings"] = [{k_: (round(v, 4) if isinstance(v, float) else v) for k_, v in o.items()} for o in drawn]
    truth = AtticTruth(tuple(planes), None if collar is None else collar + z0, solid, fp[:, :2], z0, spec,
                       _truth_openings(drawn, scene, L, W))
    return scene, truth


def _walls_with_holes(objs: list, drawn: list, L: float, W: float, t: float, top: float, rgb) -> list:
    # the four wall boxes cut around their openings (scene frame); the other objects as they were
    from pcrecon.geometry.meshes import box_mesh
    from pcrecon.synth.attic_openings import wall_pieces
    from pcrecon.synth.scene import SceneObject

    boxes = {0: ([-t, -t, -0.1], [L + t, 0, top], 0), 1: ([-t, W, -0.1], [L + t, W + t, top], 0),
             2: ([-t, 0, -0.1], [0, W, top], 1), 3: ([L, 0, -0.1], [L + t, W, top], 1)}
    out = [o for o in objs if o.kind != "wall"]
    for i, (lo, hi, along) in boxes.items():
        holes = [(o["a0"], o["a1"], o["z0"] if o["z0"] > 0 else -0.1, o["z1"]) for o in drawn if o["wall"] == i]
        for j, (a, b) in enumerate(wall_pieces(lo, hi, along, holes)):
            v, tr = box_mesh(a, b)
            out.append(SceneObject(f"wall:{i}:{j}", "wall", v, tr, rgb, 0.6))
    return out


def _truth_openings(drawn: list, scene, L: float, W: float) -> tuple:
    # each opening's rectangle on the wall's interior face, local frame of the scan
    from pcrecon.model import Opening

    out = []
    for o in drawn:
        a0, a1, z0, z1 = o["a0"], o["a1"], o["z0"], o["z1"]
        wall = o["wall"]
        if wall in (0, 1):
            y = 0.0 if wall == 0 else W
            c = [[a0, y, z0], [a1, y, z0], [a1, y, z1], [a0, y, z1]]
        else:
            x = 0.0 if wall == 2 else L
            c = [[x, a0, z0], [x, a1, z0], [x, a1, z1], [x, a0, z1]]
        out.append(Opening(o["kind"], int(wall), scene.to_local(np.array(c, float))))
    return tuple(out)


def scan_attic(seed: int, step_deg: float = 0.4, slopes: int | None = None, openings: bool = False,
               ranges: dict | None = None, settings=None):
    """Simulated scan of :func:`attic_scene`: ``(cloud, truth, stations)`` (stations in the local frame);
    ``settings`` a :class:`pcrecon.synth.scanner.ScannerSettings` (noise; ``step_deg`` wins)."""
    from pcrecon.synth.scanner import simulate

    scene, truth = attic_scene(seed, slopes, openings, ranges)
    cloud = simulate(scene, settings=settings, seed=seed, step_deg=step_deg)
    return cloud, truth, scene.to_local(scene.stations)
