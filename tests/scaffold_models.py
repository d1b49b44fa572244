"""A scaffold the scaffold generator did not make, scanned by the ray-casting laser simulator.

Independent of :mod:`pcrecon.synth.scaffold` (written apart from it, with its own
parametrisation, and scanned by :func:`pcrecon.synth.scanner.simulate`, which
casts a scanner's ray grid against triangle meshes, adds range noise along the
rays and mixed pixels at depth jumps):

* bays of unequal length (each 1.8-2.6 m), lifts of unequal height (1.9-2.1 m);
* transoms lying *on* the ledgers and overhanging the rows by 10 cm (the
  generator hangs them under the deck, exactly between the rows);
* 5 cm timber decks on the transoms, 38 mm timber toeboards of 0.15 m on the
  outer deck edge, none inside;
* braces in every other bay, one lift high, 6 cm outside the outer standards;
* the top lift's guard rails of 42.4 mm tube, the rest 48.3 mm;
* a wall with window openings (an interior behind them), a parked van, ground.

Ground truth uses the generator's containers (:class:`~pcrecon.synth.scaffold_parts.TubeGT`,
:class:`~pcrecon.synth.scaffold_parts.ToeboardGT`) so the same evaluation applies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.synth.scaffold_parts import ToeboardGT, TubeGT
from pcrecon.geometry.meshes import box_mesh, merge_meshes, quad_mesh, tube_mesh
from pcrecon.synth.scene import scene_from_meshes


@dataclass(frozen=True, eq=False)
class IndependentScan:
    cloud: object
    tubes: tuple
    toeboards: tuple
    element: np.ndarray  # (n,) ground-truth element per point (tubes, then boards), -1 none
    stations: np.ndarray


def _wall(width, height, windows):
    """Wall face y = 0 as rectangles around the window openings (x0, x1, z0, z1)."""
    xs = sorted({-1.0, width + 1.0, *[w[0] for w in windows], *[w[1] for w in windows]})
    zs = sorted({0.0, height, *[w[2] for w in windows], *[w[3] for w in windows]})
    parts = []
    for x0, x1 in zip(xs[:-1], xs[1:]):
        for z0, z1 in zip(zs[:-1], zs[1:]):
            xc, zc = (x0 + x1) / 2, (z0 + z1) / 2
            if any(w[0] < xc < w[1] and w[2] < zc < w[3] for w in windows):
                continue
            parts.append(quad_mesh([[x0, 0, z0], [x1, 0, z0], [x1, 0, z1], [x0, 0, z1]]))
    return merge_meshes(parts)


def independent_scaffold(seed: int, noise: float, step_deg: float = 0.075) -> IndependentScan:
    """Build and scan one independent scaffold (see the module docstring)."""
    from pcrecon.synth.scanner import ScannerSettings, simulate

    rng = np.random.default_rng([seed, 7])
    nb, nl = int(rng.integers(3, 6)), int(rng.integers(2, 4))
    xs = np.concatenate([[0.6], 0.6 + np.cumsum(rng.uniform(1.8, 2.6, nb))])
    zl = np.cumsum(rng.uniform(1.9, 2.1, nl))
    si = rng.uniform(0.35, 0.55)
    so = si + rng.uniform(0.65, 0.8)
    r, r_rail = 0.0483 / 2, 0.0424 / 2
    top = zl[-1] + 1.05
    width = xs[-1] + 0.6
    meshes, tubes, boards = [], [], []

    def tube(a, b, rad, role, row):
        tubes.append(TubeGT(np.array(a, float), np.array(b, float), rad, role, row))
        meshes.append((f"tube:{len(tubes) - 1}", "tube", *tube_mesh(a, b, rad, sides=20), (0.7, 0.7, 0.72), 0.5))

    for x in xs:
        for s, row in ((si, "inner"), (so, "outer")):
            tube([x, s, 0.15], [x, s, top], r, "standard", row)
    for k, z in enumerate(zl):
        last = k == nl - 1
        for b in range(nb):
            x0, x1 = xs[b], xs[b + 1]
            tube([x0, si, z], [x1, si, z], r, "ledger", "inner")
            tube([x0, so, z], [x1, so, z], r, "ledger", "outer")
            for dz in (0.47, 0.95):
                rad = r_rail if last else r
                tube([x0, so, z + dz], [x1, so, z + dz], rad, "ledger", "outer")
        zt = z + 2 * r  # transoms rest on the ledgers
        for x in xs:
            tube([x, si - 0.1, zt], [x, so + 0.1, zt], r, "transom", "between")
        deck_lo, deck_hi = zt + r, zt + r + 0.05
        for b in range(nb):
            x0, x1 = xs[b] + 0.05, xs[b + 1] - 0.05
            meshes.append((f"deck:{k}:{b}", "deck", *box_mesh([x0, si + 0.03, deck_lo], [x1, so - 0.05, deck_hi]),
                           (0.6, 0.45, 0.3), 0.6))
            # 38 mm board standing on the deck, its outer face at the deck edge
            c = np.array([(x0 + x1) / 2, so - 0.05 - 0.019, deck_hi + 0.075])
            boards.append(ToeboardGT(c, np.array([[1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]]),
                                     np.array([x1 - x0, 0.15, 0.038]), "outer"))
            meshes.append((f"board:{len(boards) - 1}", "board",
                           *box_mesh(c - [(x1 - x0) / 2, 0.019, 0.075], c + [(x1 - x0) / 2, 0.019, 0.075]),
                           (0.8, 0.65, 0.3), 0.6))
    zs = np.concatenate([[0.35], zl])
    for b in range(0, nb, 2):
        for k in range(nl):
            a, c = [xs[b], so + 0.06, zs[k]], [xs[b + 1], so + 0.06, zs[k + 1]]
            if (b // 2 + k) % 2:
                a[0], c[0] = c[0], a[0]
            tube(a, c, r, "brace", "outer")
    # building, interior behind the windows, ground, a van
    wall_h = top + 2.0
    wins = [(x0, x0 + 1.1, z0, z0 + 1.3) for z0 in np.arange(0.9, wall_h - 1.5, 2.9)
            for x0 in np.arange(0.8, width - 1.2, 2.4)]
    meshes.append(("wall", "wall", *_wall(width, wall_h, wins), (0.75, 0.7, 0.65), 0.7))
    meshes.append(("interior", "interior", *quad_mesh([[-1, -4, 0], [width + 1, -4, 0], [width + 1, -4, wall_h],
                                                        [-1, -4, wall_h]]), (0.5, 0.5, 0.5), 0.5))
    meshes.append(("ground", "ground", *quad_mesh([[-6, -4, 0], [width + 6, -4, 0], [width + 6, 40, 0],
                                                    [-6, 40, 0]]), (0.35, 0.33, 0.3), 0.4))
    vx = rng.uniform(0, width - 4)
    meshes.append(("van", "clutter", *box_mesh([vx, 4.5, 0.3], [vx + 4.5, 6.3, 2.3]), (0.9, 0.9, 0.9), 0.8))
    d = rng.uniform(21, 28, 2)
    stations = np.array([[0.25 * width, d[0], 1.6], [0.75 * width, d[1], 1.7]])
    yaw = rng.uniform(0, 2 * np.pi)
    scene = scene_from_meshes(meshes, stations, rotation=yaw, translation=rng.uniform([-2e5, -2e5, 0], [2e5, 2e5, 50]),
                              name="independent scaffold")
    st = ScannerSettings(step_deg=step_deg, elevation_min_deg=-6.0, elevation_max_deg=45.0,
                         noise_a=noise, noise_b=0.0, max_range=60.0)
    cloud = simulate(scene, settings=st, seed=seed)
    names = [o.name for o in scene.objects]
    lut = np.full(len(names) + 1, -1, np.int32)
    nt = len(tubes)
    for i, nm in enumerate(names):
        kind, _, idx = nm.partition(":")
        if kind == "tube":
            lut[i] = int(idx)
        elif kind == "board":
            lut[i] = nt + int(idx)
    oid = cloud.attributes["object_id"]
    element = np.where(cloud.attributes["outlier"] == 0, lut[oid], -1)

    def loc(p):
        return scene.to_local(np.asarray(p, float))

    R = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1.0]])
    tubes_l = tuple(TubeGT(loc(t.start), loc(t.end), t.radius, t.role, t.row) for t in tubes)
    boards_l = tuple(ToeboardGT(loc(b.centre), b.axes @ R.T, b.size, b.row) for b in boards)
    return IndependentScan(cloud, tubes_l, boards_l, element, loc(stations))
