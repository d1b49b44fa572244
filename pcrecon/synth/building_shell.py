"""The solid of a drawn building and the objects the scanner sees (issue 18).

One block per building with the rooms, openings and the stair shaft cut out by CSG
(manifold3d), its triangles split by kind (wall, floor, ceiling, reveal, stair, facade),
closed door leaves, window panes, furniture, the world outside (ground, neighbour blocks)
and the station positions, all in the building frame.
"""

from __future__ import annotations

import numpy as np

from pcrecon.synth.building_plan import STAIR_START, _i, _Layout, _u
from pcrecon.synth.building_walls import _TruthOfPlan
from pcrecon.synth.scene import GLASS_RECESS, GLASS_TRANSMITTANCE

DOOR_LEAF_RECESS = 0.03  # closed leaf: its face this far behind one wall face
DOOR_LEAF_THICKNESS = 0.04
CUT_MARGIN = 0.01  # opening cut boxes reach this far into the rooms on both sides
EXTENT = 90.0  # half size of the ground plane


def _exterior(lay: _Layout, rng, elev) -> list:
    from pcrecon.geometry.meshes import box_mesh, quad_mesh
    from pcrecon.synth.scene import SceneObject, free_footprints

    zg = -_u(rng, "ground_drop")
    c = np.array([lay.L / 2, lay.Y / 2])
    e = EXTENT
    v, t = quad_mesh(np.array([[c[0] - e, c[1] - e, zg], [c[0] + e, c[1] - e, zg],
                               [c[0] + e, c[1] + e, zg], [c[0] - e, c[1] + e, zg]]))
    objs = [SceneObject("ground", "ground", v, t, (0.42, 0.46, 0.33), 0.35)]
    lo = np.array([-lay.te, -lay.te]) - 8.0
    hi = np.array([lay.L + lay.te, lay.Y + lay.te]) + 8.0
    spread = 0.5 * float(np.linalg.norm(hi - lo))
    blocks = free_footprints(rng, c, [(lo, hi)], _i(rng, "neighbours"), ([5, 5, 4], [20, 14, 25]), (8, 40), spread)
    for k, (a, b, size) in enumerate(blocks):
        v, t = box_mesh([a[0], a[1], zg - 0.5], [b[0], b[1], zg + size[2]])
        objs.append(SceneObject(f"exterior:block:{k}", "exterior", v, t, tuple(rng.uniform(0.5, 0.8, 3)), 0.5))
    return objs


class _Built(_TruthOfPlan):
    """Geometry of a drawn building in its frame: CSG, scene objects and stations (the truth:
    :class:`pcrecon.synth.building_walls._TruthOfPlan`)."""

    def __init__(self, lay, plans, H, slab_t, elev, stair_storey, stair_info):
        self.lay, self.plans, self.H, self.slab_t, self.elev = lay, plans, H, slab_t, elev
        self.stair_storey, self.stair_info = stair_storey, stair_info
        self.ns = len(plans)
        self.z_bottom = -slab_t[0]
        self.z_top = elev[-1] + H[-1] + slab_t[-1]
        # storey-local room index -> global room id (stair_upper rooms map to the lower stair room)
        self.ids = []
        n = 0
        for s, pl in enumerate(plans):
            m = {}
            for k, rm in enumerate(pl.rooms):
                if rm.kind == "stair_upper":
                    continue
                m[k] = n
                n += 1
            self.ids.append(m)
        if stair_storey is not None:
            self.ids[stair_storey + 1][0] = self.ids[stair_storey][0]

    # ---------------------------------------------------------- boxes
    def room_boxes(self):
        out = []
        for s, pl in enumerate(self.plans):
            e = self.elev[s]
            for rm in pl.rooms:
                for (x0, y0, x1, y1), c in zip(rm.rects, rm.ceilings):
                    out.append(((x0, y0, e), (x1, y1, e + c)))
        return out

    def opening_boxes(self):
        out = []
        for s, pl in enumerate(self.plans):
            e = self.elev[s]
            for o in pl.openings:
                if o.axis == 1:
                    lo = (o.u0, o.lo - CUT_MARGIN, e + o.z0)
                    hi = (o.u1, o.hi + CUT_MARGIN, e + o.z1)
                else:
                    lo = (o.lo - CUT_MARGIN, o.u0, e + o.z0)
                    hi = (o.hi + CUT_MARGIN, o.u1, e + o.z1)
                out.append((s, o, lo, hi))
        return out

    def step_boxes(self):
        """Stair steps (solid, added to the scene) and the top landing, building frame."""
        if self.stair_info is None:
            return []
        s = self.stair_storey
        e0 = self.elev[s]
        rm = self.plans[s].rooms[0]
        x0, y0, x1, y1 = rm.rects[0]
        si = self.stair_info
        w, n, r, tr = si["width"], si["risers"], si["riser"], si["tread"]
        xa, xb = x0, x0 + w
        out = []
        ys = y0 + STAIR_START
        for i in range(n - 1):
            out.append(((xa, ys + i * tr, e0), (xb, ys + (i + 1) * tr, e0 + (i + 1) * r)))
        return out

    def stair_landing_y(self):
        return self.stair_info["landing_y"]

    # ---------------------------------------------------------- scene
    def objects(self, furniture: bool, glass: bool = False) -> list:
        from pcrecon.geometry.meshes import box_mesh, quad_mesh
        from pcrecon.synth.scene import SceneObject, manifold_boxes, manifold_to_mesh

        lay = self.lay
        block = manifold_boxes([((-lay.te, -lay.te, self.z_bottom), (lay.L + lay.te, lay.Y + lay.te, self.z_top))])
        ob = self.opening_boxes()
        voids = manifold_boxes(self.room_boxes() + [(lo, hi) for _, _, lo, hi in ob])
        shell = block - voids
        steps = self.step_boxes()
        if steps:
            shell = shell + manifold_boxes(steps)
        v, t = manifold_to_mesh(shell)
        p = v[t]
        cen = p.mean(axis=1)
        nrm = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True) + 1e-300
        kind = np.where(nrm[:, 2] > 0.9, "floor", np.where(nrm[:, 2] < -0.9, "ceiling", "wall")).astype(object)
        eps = 1e-6
        outer = ((np.abs(cen[:, 0] + lay.te) < eps) | (np.abs(cen[:, 0] - lay.L - lay.te) < eps)
                 | (np.abs(cen[:, 1] + lay.te) < eps) | (np.abs(cen[:, 1] - lay.Y - lay.te) < eps)
                 | (np.abs(cen[:, 2] - self.z_bottom) < eps) | (np.abs(cen[:, 2] - self.z_top) < eps))
        rev = np.zeros(len(t), bool)
        for _, _, lo, hi in ob:
            rev |= np.all((cen >= np.asarray(lo) - eps) & (cen <= np.asarray(hi) + eps), axis=1)
        kind[rev] = "reveal"
        kind[outer] = "facade"
        if steps:
            st = np.zeros(len(t), bool)
            for lo, hi in steps:
                st |= np.all((cen >= np.asarray(lo) - eps) & (cen <= np.asarray(hi) + eps), axis=1)
            kind[st & (kind != "facade")] = "stair"
        rgb = {"floor": (0.55, 0.5, 0.45), "ceiling": (0.92, 0.92, 0.9), "wall": (0.85, 0.84, 0.8),
               "reveal": (0.8, 0.8, 0.78), "facade": (0.7, 0.65, 0.6), "stair": (0.5, 0.5, 0.5)}
        objs = []
        for k in ("wall", "floor", "ceiling", "reveal", "stair", "facade"):
            sel = kind == k
            if not sel.any():
                continue
            used, inv = np.unique(t[sel].ravel(), return_inverse=True)
            objs.append(SceneObject(f"shell:{k}", k, v[used], inv.reshape(-1, 3), rgb[k], 0.6))
        # closed door leaves
        for s, o, lo, hi in ob:
            if not o.closed:
                continue
            lo, hi = np.array(lo), np.array(hi)
            a = 1 if o.axis == 1 else 0  # the axis across the wall
            if o.leaf_side > 0:
                hi[a] = o.hi - DOOR_LEAF_RECESS
                lo[a] = hi[a] - DOOR_LEAF_THICKNESS
            else:
                lo[a] = o.lo + DOOR_LEAF_RECESS
                hi[a] = lo[a] + DOOR_LEAF_THICKNESS
            vv, tt = box_mesh(lo, hi)
            objs.append(SceneObject(f"door_leaf:{s}:{o.a}:{o.b}:{o.u0}", "door_leaf", vv, tt, (0.6, 0.42, 0.28), 0.5))
        if glass:
            centre = (0.5 * lay.L, 0.5 * lay.Y)
            for s, o, lo, hi in ob:
                if o.kind != "window":
                    continue
                a = 1 if o.axis == 1 else 0  # the axis across the wall
                inner = o.lo if abs(o.lo - centre[a]) < abs(o.hi - centre[a]) else o.hi
                c = inner + (GLASS_RECESS if inner == o.lo else -GLASS_RECESS)
                e = self.elev[s]
                if a == 1:
                    q = [[o.u0, c, e + o.z0], [o.u1, c, e + o.z0], [o.u1, c, e + o.z1], [o.u0, c, e + o.z1]]
                else:
                    q = [[c, o.u0, e + o.z0], [c, o.u1, e + o.z0], [c, o.u1, e + o.z1], [c, o.u0, e + o.z1]]
                vv, tt = quad_mesh(np.array(q))
                objs.append(SceneObject(f"glass:{s}:{o.a}:{o.axis}:{o.u0}", "glass", vv, tt, (0.6, 0.75, 0.8), 0.3,
                                        GLASS_TRANSMITTANCE))
        if furniture:
            for s, pl in enumerate(self.plans):
                e = self.elev[s]
                for i, (k, kind_, lo, hi) in enumerate(pl.furniture):
                    vv, tt = box_mesh((lo[0], lo[1], e + lo[2]), (hi[0], hi[1], e + hi[2]))
                    objs.append(SceneObject(f"clutter:{kind_}:{s}:{i}", "clutter", vv, tt, (0.45, 0.35, 0.3), 0.5))
        return objs

    def stations(self) -> np.ndarray:
        out = []
        for s, pl in enumerate(self.plans):
            for rm in pl.rooms:
                for x, y, h in rm.stations:
                    out.append((x, y, self.elev[s] + h))
        if self.stair_info is not None:
            # a second station on the stair's top landing
            s = self.stair_storey
            x0, y0, x1, y1 = self.plans[s].rooms[0].rects[0]
            out.append((0.5 * (x0 + x1), 0.5 * (self.stair_landing_y() + y1), self.elev[s + 1] + 1.5))
        return np.asarray(out, float).reshape(-1, 3)

    def station_rooms(self) -> list:
        out = []
        for s, pl in enumerate(self.plans):
            for k, rm in enumerate(pl.rooms):
                out += [self.ids[s][k]] * len(rm.stations)
        if self.stair_info is not None:
            out.append(self.ids[self.stair_storey][0])
        return out
