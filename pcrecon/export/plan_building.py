"""``plan.png`` of a whole building: one plan per storey, side by side, and two side views below.

Each panel is a storey in the local frame (x, y in metres; walls at any angle, as found): rooms
filled in a colour of their own and labelled with their name and area (a partially observed room
lighter, "partial" in its label), walls as filled polygons of their thickness (the joined bodies
of :mod:`pcrecon.export.building_layout`, as in the IFC), doors as gaps in the wall with green
jambs, windows as magenta frames in the wall; a stair as its treads and walking line on its lower
storey and as the well in the slab (outline and diagonals) on its upper storey.  All plan panels share one scale.  Below them, as the single-room plan's XZ and YZ
projections, two side views (along y, along x): storey levels, slabs in section grey, each room's
extent in its colour with its own model's wireframe, doors and windows, stairs' pitch lines.  Drawn with OpenCV
through the single-room plan's helpers (:mod:`pcrecon.export.plan`); the bytes depend only on
the building.
"""

from __future__ import annotations

import math

import numpy as np

from pcrecon.building.model import Building
from pcrecon.export.building_layout import opening_outline, opening_span, to_plan, wall_bodies
from pcrecon.export.ifc import storey_name
from pcrecon.export.plan import (_INCHES, _TEXT, COLOURS, Panel, _bgr, _fill, _fmt_tick, _polyline,
                                 _scale_bar, _text, _ticks)

#: room fill colours (colour-blind safe, Okabe-Ito); neighbours through a wall get different ones
ROOM_COLOURS = ("#e69f00", "#56b4e9", "#009e73", "#f0e442", "#0072b2", "#d55e00", "#cc79a7", "#999999")
WALL_COLOUR = "#303030"
#: stair flights (lower storey) and stair wells (upper storey)
STAIR_COLOUR = "#6a3d9a"
#: opacity of a room's fill; a partially observed room's is lighter
ROOM_ALPHA, PARTIAL_ALPHA = 0.45, 0.18
#: share of the canvas height below the storey plans for the two side views (XZ, YZ)
SIDE_SHARE = 0.34
#: metres of empty plan around the building in every panel
MARGIN_M = 0.6
#: metres beyond the thickest wall within which two rooms are neighbours (different colours)
NEIGHBOUR_GAP_M = 0.05
#: metres: precision of a room label's position (the pole of inaccessibility of its footprint)
LABEL_PRECISION_M = 0.05
_GRID = "#e4e4e4"


def _plan_box(b: Building) -> tuple[np.ndarray, np.ndarray]:
    """(lo, span) of the building in plan, metres, with ``MARGIN_M`` around it."""
    pts = [np.asarray(w.axis, float) for w in b.walls] + [np.asarray(r.footprint, float) for r in b.rooms]
    allp = np.concatenate(pts) if pts else np.zeros((1, 2))
    lo, hi = allp.min(0) - MARGIN_M, allp.max(0) + MARGIN_M
    return lo, np.maximum(hi - lo, 1.0)


def storey_panels(b: Building, *, dpi: int = 110):
    """Canvas size (H, W) and {storey index: Panel}: a grid of panels at one common scale, above the
    side views (:func:`side_panels`)."""
    s = dpi / 110.0
    W, H = int(round(_INCHES[0] * dpi)), int(round(_INCHES[1] * dpi))
    n = max(len(b.storeys), 1)
    lo, span = _plan_box(b)
    top, pad = int(50 * s), int(10 * s)
    H = H - _side_height(H, s)  # (the plans' share of the canvas; the side views below)

    def scale(cols):  # pixels per metre with the storeys in ``cols`` columns
        rows = int(math.ceil(n / cols))
        return min(((W - 2 * pad) / cols - 74 * s) / span[0], ((H - top - pad) / rows - 88 * s) / span[1])

    cols = max(range(1, n + 1), key=lambda c: (scale(c), -c))  # the grid that draws them largest
    rows = int(math.ceil(n / cols))
    cw, ch = (W - 2 * pad) / cols, (H - top - pad) / rows
    k = max(scale(cols), 1e-6)
    panels = {}
    for i, st in enumerate(b.storeys):
        r, c = divmod(i, cols)
        ax0, ay0 = pad + c * cw + 62 * s, top + r * ch + 40 * s
        bw, bh = int(round(span[0] * k)), int(round(span[1] * k))
        bx0 = int(round(ax0 + (cw - 74 * s - bw) / 2))
        by0 = int(round(ay0 + (ch - 88 * s - bh) / 2))
        panels[st.index] = Panel("XY", (bx0, by0, bx0 + bw, by0 + bh), (lo[0], lo[0] + span[0], lo[1], lo[1] + span[1]), k)
    return (int(round(_INCHES[1] * dpi)), W), panels


def _side_height(H: int, s: float) -> int:
    return int(round(SIDE_SHARE * (H - 60 * s)))


def side_panels(b: Building, *, dpi: int = 110) -> dict:
    """{"XZ": Panel, "YZ": Panel}: the side views along y and along x, side by side below the plans,
    at one common scale (metres, local frame: x or y across, z up)."""
    s = dpi / 110.0
    W, H = int(round(_INCHES[0] * dpi)), int(round(_INCHES[1] * dpi))
    lo, span = _plan_box(b)
    z = [v for r in b.rooms for v in (r.floor, r.ceiling)] + [v for sl in b.slabs for v in (sl.bottom, sl.top)]
    z0, z1 = (min(z) - MARGIN_M, max(z) + MARGIN_M) if z else (0.0, 1.0)
    zs = max(z1 - z0, 1.0)
    hs, pad = _side_height(H, s), int(10 * s)
    y0 = H - pad - hs + int(40 * s)
    ah = hs - int(88 * s)
    cw = [(W - 2 * pad) * span[0] / (span[0] + span[1]), (W - 2 * pad) * span[1] / (span[0] + span[1])]
    k = max(min(ah / zs, (cw[0] - 74 * s) / span[0], (cw[1] - 74 * s) / span[1]), 1e-6)
    out, x = {}, float(pad)
    for plane, a, c in (("XZ", 0, cw[0]), ("YZ", 1, cw[1])):
        bw, bh = int(round(span[a] * k)), int(round(zs * k))
        bx0 = int(round(x + 62 * s + (c - 74 * s - bw) / 2))
        by0 = int(round(y0 + (ah - bh) / 2))
        out[plane] = Panel(plane, (bx0, by0, bx0 + bw, by0 + bh), (lo[a], lo[a] + span[a], z0, z0 + zs), k)
        x += c
    return out


def _side_view(img, pn: Panel, b: Building, colours: dict, s: float) -> None:
    """One side view: storey levels (dashed, named), slabs in section grey, each room's extent in its
    colour with its model's wireframe, doors and windows on their walls, stairs as their pitch line."""
    a = 0 if pn.plane == "XZ" else 1

    def box(u0, u1, z0, z1):
        return np.array([[u0, z0], [u1, z0], [u1, z1], [u0, z1]], float)

    _axes(img, pn, s, label=f"{'xy'[a]} (m, local), z up")
    for sl in b.slabs:
        fp = np.asarray(sl.footprint, float)[:, a]
        _fill(img, pn, box(fp.min(), fp.max(), sl.bottom, sl.top), _bgr(WALL_COLOUR), 0.6)
    for r in b.rooms:
        fp = np.asarray(r.footprint, float)[:, a]
        q = box(fp.min(), fp.max(), r.floor, r.ceiling)
        _fill(img, pn, q, _bgr(colours[r.id]), PARTIAL_ALPHA if r.observed == "partial" else 0.25)
        if r.model is not None and len(np.asarray(r.model.wireframe)):
            for e in np.asarray(r.model.wireframe, float).reshape(-1, 2, 3):
                _polyline(img, pn, e[:, [a, 2]], (0, 0, 0), 1)
    walls = {w.id: w for w in b.walls}
    for o in b.openings:
        w = walls.get(o.wall)
        if w is None:
            continue
        u = to_plan(w, [(v, 0.0) for v in opening_span(w, o)])[:, a]
        q = box(u.min(), u.max(), o.sill, o.sill + o.height)
        col = _bgr(COLOURS.get(o.kind, "#ff0000"))
        if np.ptp(u) < 1e-3:  # (its wall seen edge-on: a bar)
            _polyline(img, pn, q[[0, 3]], col, max(2, int(round(3 * s))))
        else:
            if getattr(o, "shape", "rectangle") == "round":  # (its circle, foreshortened on a slanted wall)
                q = opening_outline(w, o)[:, [a, 2]]
            _fill(img, pn, q, col, 0.35)
            _polyline(img, pn, q, col, 1, closed=True)
    for st in getattr(b, "stairs", ()):
        _polyline(img, pn, np.array([[st.start[a], st.bottom], [st.end[a], st.top]], float), _bgr(STAIR_COLOUR),
                  max(1, int(round(2 * s))))
    x0, _, x1, _ = pn.box
    for stor in b.storeys:
        v = int(round(pn.px([0.0, stor.elevation])[1]))
        for u in range(x0, x1, int(12 * s) or 1):
            img[max(v, 0), u: min(u + int(6 * s), x1)] = 0
        _text(img, f"{storey_name(stor.index)} {stor.elevation:+.2f}", (x0 + 4 * s, v - 4 * s), 0.4 * s, _bgr(_TEXT))
    x0, y0, x1, _ = pn.box
    side = "along y" if pn.plane == "XZ" else "along x"
    _text(img, f"{pn.plane} side view ({side})", ((x0 + x1) / 2, y0 - 8 * s), 0.55 * s, _bgr(_TEXT), align="center")
    _scale_bar(img, pn, s)


def render_plan_building(b: Building, *, dpi: int = 110) -> np.ndarray:
    """The plan as an (h, w, 3) uint8 BGR image (what :func:`pcrecon.export.plan.write_plan` encodes for it)."""
    s = dpi / 110.0
    (H, W), panels = storey_panels(b, dpi=dpi)
    img = np.full((H, W, 3), 255, np.uint8)
    bodies = wall_bodies(b.walls)
    colours = room_colours(b)
    for st in b.storeys:
        pn = panels[st.index]
        _axes(img, pn, s)
        for r in b.rooms_of(st.index):
            col = _bgr(colours[r.id])
            _fill(img, pn, np.asarray(r.footprint, float), col, PARTIAL_ALPHA if r.observed == "partial" else ROOM_ALPHA)
        for w in b.walls:
            if w.storey == st.index:
                _fill(img, pn, to_plan(w, bodies[w.id].outline), _bgr(WALL_COLOUR), 1.0)
        for o in b.openings:
            w = next((x for x in b.walls if x.id == o.wall), None)
            if w is not None and w.storey == st.index:
                _opening(img, pn, w, o, s)
        for stair in getattr(b, "stairs", ()):
            _stair(img, pn, stair, st.index, s)
        for r in b.rooms_of(st.index):
            _room_label(img, pn, r, s)
        x0, y0, x1, y1 = pn.box
        _title(img, pn, storey_name(st.index), f"floor {st.elevation:+.2f} m, {len(st.rooms)} rooms", s)
        _scale_bar(img, pn, s)
    for pn in side_panels(b, dpi=dpi).values():  # side views as the single-room plan has them
        _side_view(img, pn, b, colours, s)
    kinds = [o.kind for o in b.openings]
    head = (f"pcrecon: building reconstruction, {len(b.storeys)} storeys, {len(b.rooms)} rooms, {len(b.walls)} walls, "
            f"{kinds.count('door')} doors, {kinds.count('window')} windows")
    _text(img, head, (W / 2, 32 * s), 0.75 * s, _bgr(_TEXT), align="center")
    return img


def room_colours(b: Building) -> dict:
    """{room id: colour}: greedy by id, each room the first colour none of its neighbours has (the
    rooms of its storey closer than the thickest wall plus ``NEIGHBOUR_GAP_M``: through a wall or
    an open plan without one)."""
    from shapely.geometry import Polygon

    gap = max((w.thickness for w in b.walls), default=0.0) + NEIGHBOUR_GAP_M
    polys = {r.id: Polygon(np.asarray(r.footprint, float)) for r in b.rooms}
    neighbours: dict = {r.id: set() for r in b.rooms}
    for r in b.rooms:
        for o in b.rooms:
            if o.id != r.id and o.storey == r.storey and polys[r.id].distance(polys[o.id]) < gap:
                neighbours[r.id].add(o.id)
    out: dict = {}
    for r in sorted(b.rooms, key=lambda r: r.id):
        used = {out[n] for n in neighbours[r.id] if n in out}
        free = [c for c in ROOM_COLOURS if c not in used]
        out[r.id] = free[0] if free else ROOM_COLOURS[r.id % len(ROOM_COLOURS)]
    return out


def label_point(footprint) -> np.ndarray:
    """Where a room's label goes: the point of its footprint furthest from its outline (inside an
    L-shaped corridor too)."""
    from shapely.geometry import Polygon
    from shapely.ops import polylabel

    poly = Polygon(np.asarray(footprint, float))
    if not poly.is_valid or poly.area <= 0:
        return np.asarray(footprint, float).mean(0)
    p = polylabel(poly, LABEL_PRECISION_M)
    return np.array([p.x, p.y])


def _opening(img, pn: Panel, w, o, s: float) -> None:
    """A door as a gap with its jambs, a window as a bar across the wall."""
    u0, u1 = opening_span(w, o)
    h = 0.5 * w.thickness
    rect = to_plan(w, [(u0, -h), (u1, -h), (u1, h), (u0, h)])
    if o.kind == "door":
        _fill(img, pn, rect, (255, 255, 255), 1.0)
        col = _bgr(COLOURS["door"])
        _polyline(img, pn, rect[[0, 3]], col, max(1, int(round(2 * s))))
        _polyline(img, pn, rect[[1, 2]], col, max(1, int(round(2 * s))))
    else:
        col = _bgr(COLOURS["window"])
        _fill(img, pn, rect, (255, 255, 255), 1.0)
        _polyline(img, pn, rect, col, max(1, int(round(2 * s))), closed=True)
        _polyline(img, pn, to_plan(w, [(u0, 0.0), (u1, 0.0)]), col, 1)


def _stair(img, pn: Panel, st, storey: int, s: float) -> None:
    """A stair: on its lower storey the flight's treads (a line per riser) and its walking line; on
    its upper storey the well in the slab (outline and diagonals, as a void is drawn)."""
    col = _bgr(STAIR_COLOUR)
    a, e = np.asarray(st.start, float), np.asarray(st.end, float)
    L = float(np.linalg.norm(e - a))
    if L <= 0:
        return
    d = (e - a) / L
    n = np.array([-d[1], d[0]]) * (0.5 * st.width)
    if storey == st.storey_from:
        for i in range(st.risers):
            c = a + d * (i * st.going)
            _polyline(img, pn, np.array([c - n, c + n]), col, 1)
        _polyline(img, pn, np.array([a - n, e - n, e + n, a + n]), col, 1, closed=True)
        _polyline(img, pn, np.array([a, e]), col, max(1, int(round(2 * s))))
    elif storey == st.storey_to:
        w = np.asarray(st.well, float)
        _fill(img, pn, w, (255, 255, 255), 1.0)
        _polyline(img, pn, w, col, max(1, int(round(2 * s))), closed=True)
        _polyline(img, pn, w[[0, 2]], col, 1)
        _polyline(img, pn, w[[1, 3]], col, 1)


def _room_label(img, pn: Panel, r, s: float) -> None:
    u, v = pn.px(label_point(r.footprint))
    _text(img, r.name, (u, v - 2 * s), 0.5 * s, _bgr(_TEXT), align="center", thickness=max(1, int(round(s))))
    note = f"{r.area:.1f} m2" + (" partial" if r.observed == "partial" else "")
    _text(img, note, (u, v + 15 * s), 0.42 * s, _bgr(_TEXT), align="center")


def _title(img, pn: Panel, title: str, sub: str, s: float) -> None:
    """Two title lines above a panel, smaller where the panel is narrow."""
    import cv2

    x0, y0, x1, _ = pn.box
    for text, size, dy in ((title, 0.6, 24), (sub, 0.45, 7)):
        (tw, _), _ = cv2.getTextSize(text, 0, size * s, 1)
        scale = size * s * min(1.0, (x1 - x0 + 40 * s) / max(tw, 1))
        _text(img, text, ((x0 + x1) / 2, y0 - dy * s), scale, _bgr(_TEXT), align="center")


def _axes(img, pn: Panel, s: float, label: str = "x (m, local)") -> None:
    """Light grid, frame, ticks and tick labels of a panel (metres, local frame)."""
    import cv2

    x0, y0, x1, y1 = pn.box
    tx, ty = _ticks(pn.lim[0], pn.lim[1]), _ticks(pn.lim[2], pn.lim[3])
    for t in tx:
        u = int(round(pn.px([t, 0.0])[0]))
        cv2.line(img, (u, y0), (u, y1), _bgr(_GRID), 1)
        cv2.line(img, (u, y1), (u, y1 + int(4 * s)), (0, 0, 0), 1)
        _text(img, _fmt_tick(t, tx), (u, y1 + 18 * s), 0.42 * s, _bgr(_TEXT), align="center")
    for t in ty:
        v = int(round(pn.px([0.0, t])[1]))
        cv2.line(img, (x0, v), (x1, v), _bgr(_GRID), 1)
        cv2.line(img, (x0 - int(4 * s), v), (x0, v), (0, 0, 0), 1)
        _text(img, _fmt_tick(t, ty), (x0 - 7 * s, v + 5 * s), 0.42 * s, _bgr(_TEXT), align="right")
    cv2.rectangle(img, (x0, y0), (x1, y1), (0, 0, 0), 1)
    _text(img, label, ((x0 + x1) / 2, y1 + 38 * s), 0.45 * s, _bgr(_TEXT), align="center")
