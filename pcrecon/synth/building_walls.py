"""The truth of a drawn building, derived from its plan (never from the scan).

Walls are the cells of the plan that are no room (the rule is in the docstring of
:mod:`pcrecon.synth.building`); rooms, openings on the wall that carries them, slabs (with
the stair's hole) and the stair follow from the plan; everything is moved into the local
frame of the scene and returned as a :class:`pcrecon.synth.building_truth.BuildingTruth`.
"""

from __future__ import annotations

import numpy as np

from pcrecon.building.model import OUTSIDE
from pcrecon.errors import InvalidParameter
from pcrecon.geometry.polygons import counter_clockwise
from pcrecon.synth.building_plan import STAIR_START, _mm
from pcrecon.synth.building_truth import (
    BuildingTruth,
    TruthOpening,
    TruthRoom,
    TruthSlab,
    TruthStair,
    TruthStorey,
    TruthWall,
)

MAX_WALL = 0.6  # truth: the thickest wall body (exterior walls are at most 0.50)


class _TruthOfPlan:
    """The truth half of :class:`pcrecon.synth.building_shell._Built`, a mixin: it reads the
    building's ``lay``, ``plans``, ``ids``, ``elev``, ``H``, ``slab_t``, ``ns``, stair and stations."""

    # ---------------------------------------------------------- truth
    def walls(self):
        """Wall runs per storey in the building frame: (storey, axis (2,2), thickness, (left, right))."""
        lay = self.lay
        out = []
        for s, pl in enumerate(self.plans):
            rects = []
            for k, rm in enumerate(pl.rooms):
                for r in rm.rects:
                    rects.append((self.ids[s][k], r))
            xs = sorted({-lay.te, lay.L + lay.te} | {r[0] for _, r in rects} | {r[2] for _, r in rects})
            ys = sorted({-lay.te, lay.Y + lay.te} | {r[1] for _, r in rects} | {r[3] for _, r in rects})
            xs, ys = np.array(xs), np.array(ys)
            nx, ny = len(xs) - 1, len(ys) - 1
            WALL = -2
            lab = np.full((nx + 2, ny + 2), OUTSIDE, dtype=np.int64)
            lab[1:-1, 1:-1] = WALL
            mx, my = 0.5 * (xs[1:] + xs[:-1]), 0.5 * (ys[1:] + ys[:-1])
            for rid, (x0, y0, x1, y1) in rects:
                ii = np.flatnonzero((mx > x0) & (mx < x1))
                jj = np.flatnonzero((my > y0) & (my < y1))
                lab[np.ix_(ii + 1, jj + 1)] = rid
            # orientation of wall cells: 'h' when walking -y and +y over wall cells reaches a space
            # on both sides within MAX_WALL (a wall running along x), 'v' likewise along x; the key
            # is (orientation, space on the left, space on the right, band low, band high)
            dx, dy = np.diff(xs), np.diff(ys)

            def walk(i, j, di, dj):
                w = 0.0
                while lab[i, j] == WALL:
                    w += dx[i - 1] if di else dy[j - 1]
                    i, j = i + di, j + dj
                return int(lab[i, j]), w, (i, j)

            host = {}
            for i in range(1, nx + 1):
                for j in range(1, ny + 1):
                    if lab[i, j] != WALL:
                        continue
                    dn, wdn, (_, jd) = walk(i, j, 0, -1)
                    up, wup, (_, ju) = walk(i, j, 0, 1)
                    lf, wlf, (il, _) = walk(i, j, -1, 0)
                    rt, wrt, (ir, _) = walk(i, j, 1, 0)
                    wy = wdn + wup - dy[j - 1]
                    wx = wlf + wrt - dx[i - 1]
                    hy = wy <= MAX_WALL
                    vx = wx <= MAX_WALL
                    if hy and (not vx or wy <= wx):
                        host[(i, j)] = ("h", up, dn, float(ys[jd]), float(ys[ju - 1]))
                    elif vx:
                        host[(i, j)] = ("v", lf, rt, float(xs[il]), float(xs[ir - 1]))
            junc = [(i, j) for i in range(1, nx + 1) for j in range(1, ny + 1)
                    if lab[i, j] == WALL and (i, j) not in host]
            for _ in range(20):
                left = []
                for (i, j) in junc:
                    for q in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)):
                        hq = host.get(q)
                        if hq is not None and (hq[0] == "h") == (q[1] == j):
                            host[(i, j)] = hq
                            break
                    else:
                        left.append((i, j))
                junc = left
                if not junc:
                    break
            if junc:
                raise InvalidParameter(f"storey {s}: wall cells without a wall run: {junc[:3]}")
            # runs: the cells of one key, split where their columns (rows) are not contiguous
            keys = {}
            for (i, j), hh in host.items():
                keys.setdefault(hh, set()).add(i if hh[0] == "h" else j)
            for hh in sorted(keys, key=lambda k: (k[0], k[3], k[1], k[2])):
                o, a_, b_, lo, hi = hh
                idx = sorted(keys[hh])
                groups = [[idx[0]]]
                for q in idx[1:]:
                    if q == groups[-1][-1] + 1:
                        groups[-1].append(q)
                    else:
                        groups.append([q])
                for g in groups:
                    m = 0.5 * (lo + hi)
                    if o == "h":
                        axis = np.array([[xs[g[0] - 1], m], [xs[g[-1]], m]])
                    else:
                        axis = np.array([[m, ys[g[0] - 1]], [m, ys[g[-1]]]])
                    out.append((s, axis, float(round(hi - lo, 9)), (a_, b_)))
        return out

    def truth(self, scene, params) -> BuildingTruth:
        from shapely.geometry import Polygon, box
        from shapely.ops import unary_union

        def xy(p):
            p = np.asarray(p, float).reshape(-1, 2)
            q = scene.to_local(np.column_stack([p, np.zeros(len(p))]))
            return q[:, :2]

        zs = float(scene.translation[2] - scene.offset[2])
        lay = self.lay
        st_rooms = self.station_rooms()
        stations = scene.to_local(self.stations())
        rooms, storeys = [], []
        for s, pl in enumerate(self.plans):
            ids = []
            for k, rm in enumerate(pl.rooms):
                if rm.kind == "stair_upper":
                    continue
                rid = self.ids[s][k]
                ids.append(rid)
                poly = unary_union([box(*r) for r in rm.rects]).simplify(1e-9)
                fp = counter_clockwise(np.asarray(poly.exterior.coords)[:-1])
                parts = tuple((xy(counter_clockwise(np.asarray(box(*r).exterior.coords)[:-1])), zs + self.elev[s] + c)
                              for r, c in zip(rm.rects, rm.ceilings))
                sel = np.array([q == rid for q in st_rooms], bool)
                rooms.append(TruthRoom(rid, f"{s:02d}.{len(ids) - 1:02d}", s, "stair" if rm.kind == "stair" else
                                       rm.kind, xy(fp), zs + self.elev[s], max(z for _, z in parts), parts,
                                       stations[sel] if len(stations) else np.zeros((0, 3)),
                                       bool(sel.any())))
            ceil = self.elev[s] + self.H[s]
            # floor to floor; the top storey: floor to its highest ceiling (pcrecon.building.model)
            top = max(r.ceiling for r in rooms if r.storey == s) - (zs + self.elev[s])
            height = (self.elev[s + 1] - self.elev[s]) if s + 1 < self.ns else top
            storeys.append(TruthStorey(s, f"{s:02d}", zs + self.elev[s], height, zs + ceil, tuple(ids)))
        walls = []
        for wid, (s, axis, th, (a, b)) in enumerate(self.walls()):
            walls.append(TruthWall(wid, s, xy(axis), th, zs + self.elev[s], zs + self.elev[s] + self.H[s], (a, b)))
        wall_polys = [Polygon(w.plan_polygon()) for w in walls]
        openings = []
        for s, pl in enumerate(self.plans):
            for o in pl.openings:
                a = self.ids[s][o.a]
                b = OUTSIDE if o.b == OUTSIDE else self.ids[s][o.b]
                um = 0.5 * (o.u0 + o.u1)
                vm = 0.5 * (o.lo + o.hi)
                c = (um, vm) if o.axis == 1 else (vm, um)
                cl = xy(c)[0]
                from shapely.geometry import Point

                cand = [w for w, wp in zip(walls, wall_polys) if w.storey == s and set(w.rooms) == {a, b}
                        and wp.distance(Point(cl)) < 1e-6]
                if len(cand) != 1:
                    raise InvalidParameter(f"opening at {c} of storey {s}: {len(cand)} walls carry it")
                w = cand[0]
                openings.append(TruthOpening(len(openings), o.kind, bool(o.closed), w.id, s, w.rooms, cl,
                                             _mm(o.u1 - o.u0), _mm(o.z1 - o.z0), zs + self.elev[s] + o.z0,
                                             float(o.hi - o.lo)))
        outer = np.array([[-lay.te, -lay.te], [lay.L + lay.te, -lay.te], [lay.L + lay.te, lay.Y + lay.te],
                          [-lay.te, lay.Y + lay.te]])
        slabs = [TruthSlab(0, 0, "floor", xy(outer), zs - self.slab_t[0], zs)]
        stairs = []
        hole = None
        if self.stair_info is not None:
            s = self.stair_storey
            x0, y0, x1, y1 = self.plans[s].rooms[0].rects[0]
            ly = self.stair_landing_y()
            hole = xy(np.array([[x0, y0], [x1, y0], [x1, ly], [x0, ly]]))
            si = self.stair_info
            xm = x0 + si["width"] / 2
            rid = self.ids[s][0]
            stairs.append(TruthStair(rid, s, s + 1, xy(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])), hole,
                                     xy([xm, y0 + STAIR_START])[0], xy([xm, ly])[0], si["width"], si["risers"],
                                     float(si["riser"]), float(si["tread"])))
        for s in range(1, self.ns):
            holes = (hole,) if (hole is not None and s == self.stair_storey + 1) else ()
            slabs.append(TruthSlab(s, s, "floor", xy(outer), zs + self.elev[s] - self.slab_t[s], zs + self.elev[s],
                                   holes))
        top = self.elev[-1] + self.H[-1]
        slabs.append(TruthSlab(self.ns, self.ns - 1, "roof", xy(outer), zs + top, zs + top + self.slab_t[-1]))
        return BuildingTruth(tuple(storeys), tuple(rooms), tuple(walls), tuple(openings), tuple(slabs),
                             tuple(stairs), stations, np.asarray(st_rooms, np.int64), scene.offset.copy(),
                             float(scene.rotation), scene.translation.copy(), f"synth:building-{params['seed']}",
                             params)
