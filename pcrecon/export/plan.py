"""``plan.png``: what was found, at a glance.

Three panels, one per coordinate-plane projection of the pose-normalised cloud
(:attr:`BuildingModel.projections`): the occupancy image (grey), the traced
boundary (orange), the final Manhattan polygon (blue), and the model drawn over
them in the same frame: the solid's wireframe (black), doors (green) and
windows (magenta) with their wall; a fourth panel holds the legend and the
numbers.  Axes are in metres (pose-normalised frame), with ticks, a light grid
and a scale bar.

Drawn with OpenCV on a numpy canvas (no matplotlib: the plan costs a few tens
of milliseconds whatever the size of the scan); big projection images are
area-averaged down to the panel's resolution.  The bytes depend only on the
model (no timestamps or metadata in the PNG).

The model lives in the local frame; it is taken to the pose-normalised frame
with the model's own rotation and pivot (``R(rotation) @ (p - pivot)``, the
convention of :func:`pcrecon.geometry.transforms.to_pose`), which is a change of
frame for drawing, not a recomputation of geometry.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass

import numpy as np

from pcrecon.io.atomic import atomic_path
from pcrecon.geometry.polygons import polygon_area
from pcrecon.geometry.transforms import to_pose
from pcrecon.model import BuildingModel

#: colours of the plan (also used by the tests)
COLOURS = {
    "occupied": "#d4d4d4",
    "boundary": "#ff8c00",
    "polygon": "#1f4fd8",
    "room": "#000000",
    "door": "#00b050",
    "window": "#d000d0",
}
_AXES = {"XY": (0, 1), "YZ": (1, 2), "XZ": (0, 2)}
_GRID = "#e4e4e4"
_TEXT = "#000000"
_OPENING_ALPHA = 0.35
_SHIFT = 4  # cv2 fixed-point bits: lines are placed to 1/16 pixel
_ONE = 1 << _SHIFT
#: 14 x 10 inches at ``dpi``, as the matplotlib figure this replaces
_INCHES = (14.0, 10.0)


def _bgr(hex_colour: str) -> tuple[int, int, int]:
    return tuple(int(hex_colour[i : i + 2], 16) for i in (5, 3, 1))


@dataclass(frozen=True)
class Panel:
    """Where one projection is drawn: metres (plane coordinates) -> canvas pixels.

    ``box`` is the axes rectangle (x0, y0, x1, y1) in pixels, ``lim`` the data
    limits (xmin, xmax, ymin, ymax) in metres, ``k`` pixels per metre (equal
    on both axes).  Pixel centres are at integer coordinates.
    """

    plane: str
    box: tuple[int, int, int, int]
    lim: tuple[float, float, float, float]
    k: float

    def px(self, xy) -> np.ndarray:
        """(..., 2) metres -> (..., 2) float pixel coordinates (column, row)."""
        xy = np.asarray(xy, dtype=np.float64)
        x0, y0, _, _ = self.box
        u = x0 + (xy[..., 0] - self.lim[0]) * self.k
        v = y0 + (self.lim[3] - xy[..., 1]) * self.k
        return np.stack([u, v], axis=-1)


def layout(model: BuildingModel, *, dpi: int = 110):
    """Canvas size (height, width), the three projection panels and the legend's box of the plan.

    Returns ``((H, W), {plane: Panel}, (x0, y0, x1, y1))``.
    """
    s = dpi / 110.0
    W, H = int(round(_INCHES[0] * dpi)), int(round(_INCHES[1] * dpi))
    wf = _pose_wireframe(model)
    size = _pose_size(model, wf)
    # panel sizes follow the room's extent (pose frame), so a long hallway or a
    # narrow stairwell still fills the page; bounded so that no panel vanishes
    wx, wy, wz = (max(float(v), 0.5) for v in size)
    widths = [max(wx, wy), max(wx, 0.6 * max(wx, wy))]
    heights = [max(wy, wz), max(wz, 0.6 * max(wy, wz))]
    top, pad = int(50 * s), int(10 * s)
    cw = _split(W - 2 * pad, widths)
    ch = _split(H - top - pad, heights)
    cells = {
        "XY": (pad, top, pad + cw[0], top + ch[0]),
        "XZ": (pad + cw[0], top, W - pad, top + ch[0]),
        "YZ": (pad, top + ch[0], pad + cw[0], H - pad),
    }
    limits = _limits(model, wf)
    panels = {}
    for plane, (cx0, cy0, cx1, cy1) in cells.items():
        # room for tick labels and axis labels (left, bottom) and the panel title (top)
        ax0, ay0, ax1, ay1 = cx0 + int(62 * s), cy0 + int(30 * s), cx1 - int(12 * s), cy1 - int(48 * s)
        xmin, xmax, ymin, ymax = limits[plane]
        k = min((ax1 - ax0) / (xmax - xmin), (ay1 - ay0) / (ymax - ymin))
        k = max(k, 1e-6)
        # equal aspect: centre the data box in the axes rectangle
        bw, bh = int(round((xmax - xmin) * k)), int(round((ymax - ymin) * k))
        bx0 = ax0 + ((ax1 - ax0) - bw) // 2
        by0 = ay0 + ((ay1 - ay0) - bh) // 2
        panels[plane] = Panel(plane, (bx0, by0, bx0 + bw, by0 + bh), (xmin, xmax, ymin, ymax), k)
    legend = (pad + cw[0] + int(40 * s), top + ch[0] + int(20 * s), W - pad, H - pad)
    return (H, W), panels, legend


def write_plan(path: str | os.PathLike, model: BuildingModel, *, dpi: int = 110) -> None:
    """Draw the projections and the model; write a PNG atomically.

    Parameters
    ----------
    path : path-like
        Output ``.png``.
    model : BuildingModel or Building
        A :class:`~pcrecon.building.model.Building` gets one plan per storey
        (:mod:`pcrecon.export.plan_building`).
    dpi : int
        Resolution of the image (14 x 10 inches: 1540 x 1100 pixels at 110).
    """
    from pcrecon.building.model import Building

    if isinstance(model, Building):  # a whole building: one plan per storey
        from pcrecon.export.plan_building import render_plan_building

        png = _png(render_plan_building(model, dpi=dpi))
    else:
        png = _png(render_plan(model, dpi=dpi))
    with atomic_path(path) as tmp:
        tmp.write_bytes(png)


def _png(bgr: np.ndarray) -> bytes:
    """PNG of an (h, w, 3) uint8 BGR image: 8-bit RGB, rows unfiltered, deflate level 3, no metadata.

    Not ``cv2.imencode``: libpng tries five row filters on every row, which on
    a 1540 x 1100 plot costs as much again as the deflate itself (30 ms vs
    16 ms here, for a file 4 % smaller), and plan.png is the last output the
    build waits for.  Flat colours and thin lines compress about as well
    unfiltered.
    """
    import struct
    import zlib

    h, w, _ = bgr.shape
    raw = np.zeros((h, 1 + 3 * w), np.uint8)  # each row: filter type 0 (none), then R G B ...
    for j in range(3):
        raw[:, 1 + j::3] = bgr[:, :, 2 - j]

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 3)) + chunk(b"IEND", b""))


def render_plan(model: BuildingModel, *, dpi: int = 110) -> np.ndarray:
    """The plan as an (h, w, 3) uint8 BGR image (what :func:`write_plan` encodes)."""
    import cv2

    s = dpi / 110.0
    (H, W), panels, legend = layout(model, dpi=dpi)
    img = np.full((H, W, 3), 255, np.uint8)
    projs = {p.plane: p for p in model.projections}
    wf = _pose_wireframe(model)
    kinds = np.asarray(model.wireframe_kinds).reshape(-1)
    room = wf[kinds == "room"] if len(kinds) == len(wf) else wf
    openings = [(op, to_pose(np.asarray(op.corners), model.rotation, model.pivot)) for op in model.openings]

    for plane in ("XY", "XZ", "YZ"):
        pn = panels[plane]
        i, j = _AXES[plane]
        x0, y0, x1, y1 = pn.box
        ticks_x, ticks_y = _ticks(pn.lim[0], pn.lim[1]), _ticks(pn.lim[2], pn.lim[3])
        # light grid under everything
        for t in ticks_x:
            u = int(round(pn.px([t, 0.0])[0]))
            cv2.line(img, (u, y0), (u, y1), _bgr(_GRID), 1)
        for t in ticks_y:
            v = int(round(pn.px([0.0, t])[1]))
            cv2.line(img, (x0, v), (x1, v), _bgr(_GRID), 1)
        pr = projs.get(plane)
        if pr is not None:
            _draw_occupancy(img, pn, pr)
            b = np.asarray(pr.boundary, dtype=np.float64).reshape(-1, 2)
            if len(b):
                _polyline(img, pn, b, _bgr(COLOURS["boundary"]), 1, closed=True)
            q = np.asarray(pr.polygon, dtype=np.float64).reshape(-1, 2)
            if len(q):
                _polyline(img, pn, q, _bgr(COLOURS["polygon"]), max(1, int(round(3 * s))), closed=True)
        # the model: room edges, then openings on top
        for a, b in room:
            _polyline(img, pn, np.array([a[[i, j]], b[[i, j]]]), _bgr(COLOURS["room"]), 1)
        for n, (op, c) in enumerate(openings):
            col = _bgr(COLOURS.get(op.kind, "#ff0000"))
            pts = c[:, [i, j]]
            span = np.ptp(pts, axis=0)
            if span.min() < 1e-6:  # seen edge-on: a thick segment
                lo = pts[np.lexsort(pts.T[::-1])[0]]
                hi = pts[np.lexsort(pts.T[::-1])[-1]]
                _polyline(img, pn, np.array([lo, hi]), col, max(2, int(round(4 * s))))
            else:
                _fill(img, pn, pts, col, _OPENING_ALPHA)
                _polyline(img, pn, pts, col, max(1, int(round(2 * s))), closed=True)
            u, v = pn.px(pts.mean(axis=0))
            _text(img, f"{op.kind[0].upper()}{n}", (u, v - 9 * s), 0.4 * s, col, align="center")
        if plane == "XY" and model.stats.get("method") == "anyangle":
            _angle_labels(img, pn, model, s)
        # frame, ticks, labels, title, scale bar
        cv2.rectangle(img, (x0, y0), (x1, y1), (0, 0, 0), 1)
        for t in ticks_x:
            u = int(round(pn.px([t, 0.0])[0]))
            cv2.line(img, (u, y1), (u, y1 + int(4 * s)), (0, 0, 0), 1)
            _text(img, _fmt_tick(t, ticks_x), (u, y1 + 18 * s), 0.42 * s, _bgr(_TEXT), align="center")
        for t in ticks_y:
            v = int(round(pn.px([0.0, t])[1]))
            cv2.line(img, (x0 - int(4 * s), v), (x0, v), (0, 0, 0), 1)
            _text(img, _fmt_tick(t, ticks_y), (x0 - 7 * s, v + 5 * s), 0.42 * s, _bgr(_TEXT), align="right")
        _text(img, f"{plane[0].lower()} (m, pose-normalised)", ((x0 + x1) / 2, y1 + 38 * s), 0.45 * s,
              _bgr(_TEXT), align="center")
        _text_vertical(img, f"{plane[1].lower()} (m)", (x0 - 46 * s, (y0 + y1) / 2), 0.45 * s, _bgr(_TEXT))
        _text(img, f"{plane} projection" + ("" if pr is not None else " (no image)"), ((x0 + x1) / 2, y0 - 10 * s),
              0.6 * s, _bgr(_TEXT), align="center")
        _scale_bar(img, pn, s)

    _legend(img, model, legend, s)
    _text(img, "pcrecon: interior reconstruction", (W / 2, 32 * s), 0.85 * s, _bgr(_TEXT), align="center")
    return img


# --------------------------------------------------------------------------- drawing


#: a vertex whose edges turn by less than this is not a corner (no label), degrees
_STRAIGHT_DEG = 0.5


def _angle_labels(img, pn: Panel, model: BuildingModel, s: float) -> None:
    """Walls at any angle (issue 19): the floor outline (blue), each wall's direction in the
    scan's local frame (degrees in [0, 180), beside its middle, outside) and each corner's
    interior angle (degrees, inside).  Only for models of :mod:`pcrecon.anyangle`."""
    floors = [lv for lv in model.levels if lv.kind == "floor"]
    if not floors:
        return
    lv = min(floors, key=lambda v: v.elevation)
    col = _bgr(COLOURS["polygon"])
    for poly in lv.polygons:
        q = np.asarray(poly, dtype=np.float64).reshape(-1, 3)
        if len(q) < 3:
            continue
        ccw = np.sign(polygon_area(q))
        P = to_pose(q, model.rotation, model.pivot)[:, :2]
        _polyline(img, pn, P, col, max(1, int(round(2 * s))), closed=True)
        e = np.roll(q[:, :2], -1, axis=0) - q[:, :2]  # edge k: vertex k -> k + 1 (local frame)
        heading = np.degrees(np.arctan2(e[:, 1], e[:, 0]))
        n = len(q)
        for k in range(n):
            turn = (heading[k] - heading[k - 1] + 180.0) % 360.0 - 180.0
            if abs(turn) >= _STRAIGHT_DEG:
                inner = 180.0 - turn * ccw
                a, b = P[k - 1] - P[k], P[(k + 1) % n] - P[k]
                bis = a / max(np.linalg.norm(a), 1e-9) + b / max(np.linalg.norm(b), 1e-9)
                bis = bis / max(np.linalg.norm(bis), 1e-9) * (1.0 if inner < 180.0 else -1.0)
                u, v = pn.px(P[k] + 0.35 * bis)
                _text(img, f"{inner:.1f}", (u, v + 4 * s), 0.36 * s, _bgr(_TEXT), align="center")
            m = 0.5 * (P[k] + P[(k + 1) % n])
            t = P[(k + 1) % n] - P[k]
            out = np.array([t[1], -t[0]]) * ccw / max(np.linalg.norm(t), 1e-9)  # right of a ccw edge: outside
            u, v = pn.px(m + 0.25 * out)
            _text(img, f"{heading[k] % 180.0:.1f} deg", (u, v + 4 * s), 0.36 * s, col, align="center")


def _draw_occupancy(img: np.ndarray, pn: Panel, pr) -> None:
    """Blend the occupancy image (light grey where occupied) into the panel, area-averaged."""
    import cv2

    occ = np.asarray(pr.image, dtype=bool)
    if occ.ndim != 2 or occ.size == 0:
        return
    h, w = occ.shape
    g = float(pr.grid)
    ox, oy = map(float, np.asarray(pr.origin, dtype=np.float64).reshape(2))
    x0, y0, x1, y1 = pn.box
    # the image's rectangle on the canvas (continuous pixel edges)
    ua, va = x0 + (ox - pn.lim[0]) * pn.k, y0 + (pn.lim[3] - (oy + h * g)) * pn.k
    f = g * pn.k  # canvas pixels per image pixel
    tw, th = max(1, int(round(w * f))), max(1, int(round(h * f)))
    src = np.ascontiguousarray(occ[::-1]).view(np.uint8) * np.uint8(255)
    interp = cv2.INTER_AREA if f < 1.0 else cv2.INTER_NEAREST
    a = cv2.resize(src, (tw, th), interpolation=interp)
    ia, ja = int(round(ua)), int(round(va))
    # clip to the panel's axes box
    cu0, cv0 = max(ia, x0), max(ja, y0)
    cu1, cv1 = min(ia + tw, x1 + 1), min(ja + th, y1 + 1)
    if cu1 <= cu0 or cv1 <= cv0:
        return
    w2 = a[cv0 - ja : cv1 - ja, cu0 - ia : cu1 - ia].astype(np.float32) * np.float32(1.0 / 255.0)
    roi = np.ascontiguousarray(img[cv0:cv1, cu0:cu1])
    grey = np.empty_like(roi)
    grey[:] = _bgr(COLOURS["occupied"])
    img[cv0:cv1, cu0:cu1] = cv2.blendLinear(roi, grey, 1.0 - w2, w2)


def _polyline(img, pn: Panel, pts, colour, thickness: int, closed: bool = False) -> None:
    import cv2

    p = np.rint(pn.px(pts) * _ONE).astype(np.int32).reshape(-1, 1, 2)
    if not np.all(np.abs(p) < 2**30):
        return
    cv2.polylines(img, [p], closed, colour, thickness, cv2.LINE_8, _SHIFT)


def _fill(img, pn: Panel, pts, colour, alpha: float) -> None:
    """A translucent filled polygon, blended only where it covers."""
    import cv2

    p = np.rint(pn.px(pts) * _ONE).astype(np.int32).reshape(-1, 1, 2)
    if not np.all(np.abs(p) < 2**30):
        return
    # the polygon's bounding box, clipped to the panel: only there is anything blended
    x0, y0, x1, y1 = pn.box
    lo = np.maximum((p.reshape(-1, 2).min(axis=0) >> _SHIFT) - 1, [x0, y0])
    hi = np.minimum((p.reshape(-1, 2).max(axis=0) >> _SHIFT) + 2, [x1 + 1, y1 + 1])
    if np.any(hi <= lo):
        return
    mask = np.zeros((hi[1] - lo[1], hi[0] - lo[0]), np.uint8)
    cv2.fillPoly(mask, [p - lo.astype(np.int32) * _ONE], 255, cv2.LINE_8, _SHIFT)
    sel = mask > 0
    roi = img[lo[1] : hi[1], lo[0] : hi[0]]
    roi[sel] = np.rint(roi[sel] * (1.0 - alpha) + np.array(colour, np.float64) * alpha).astype(np.uint8)


_FONT = 0  # cv2.FONT_HERSHEY_SIMPLEX


def _text(img, text: str, at, scale: float, colour, align: str = "left", thickness: int = 1) -> None:
    """Text with its baseline at ``at`` (x is the left, centre or right end per ``align``)."""
    import cv2

    (tw, _), _ = cv2.getTextSize(text, _FONT, scale, thickness)
    x, y = at
    if align == "center":
        x -= tw / 2
    elif align == "right":
        x -= tw
    cv2.putText(img, text, (int(round(x)), int(round(y))), _FONT, scale, colour, thickness, cv2.LINE_AA)


def _text_vertical(img, text: str, centre, scale: float, colour) -> None:
    """Text rotated by 90 degrees (reading bottom to top), centred at ``centre``."""
    import cv2

    (tw, th), base = cv2.getTextSize(text, _FONT, scale, 1)
    tile = np.full((th + base + 2, tw + 2, 3), 255, np.uint8)
    cv2.putText(tile, text, (1, th + 1), _FONT, scale, colour, 1, cv2.LINE_AA)
    tile = cv2.rotate(tile, cv2.ROTATE_90_COUNTERCLOCKWISE)
    hh, ww = tile.shape[:2]
    u0, v0 = int(round(centre[0] - ww / 2)), int(round(centre[1] - hh / 2))
    H, W = img.shape[:2]
    if u0 < 0 or v0 < 0 or u0 + ww > W or v0 + hh > H:
        return
    roi = img[v0 : v0 + hh, u0 : u0 + ww]
    np.minimum(roi, tile, out=roi)  # dark text over the (white) margin


def _ticks(lo: float, hi: float, target: int = 6) -> np.ndarray:
    """Round tick positions in [lo, hi]: steps of 1, 2 or 5 x 10^n, about ``target`` of them."""
    span = hi - lo
    if not np.isfinite(span) or span <= 0:
        return np.zeros(0)
    raw = span / target
    mag = 10 ** math.floor(math.log10(raw))
    step = min((m * mag for m in (1, 2, 5, 10) if m * mag >= raw), default=10 * mag)
    first = math.ceil(lo / step - 1e-9)
    last = math.floor(hi / step + 1e-9)
    return np.array([n * step for n in range(first, last + 1)])


def _fmt_tick(t: float, ticks: np.ndarray) -> str:
    step = float(ticks[1] - ticks[0]) if len(ticks) > 1 else 1.0
    decimals = max(0, -math.floor(math.log10(step) + 1e-9))
    text = f"{t:.{decimals}f}"
    return "0" if float(text) == 0.0 else text


def _scale_bar(img, pn: Panel, s: float) -> None:
    """A scale bar of a round length (about a fifth of the panel width), lower right."""
    import cv2

    width = pn.lim[1] - pn.lim[0]
    if not np.isfinite(width) or width <= 0:
        return
    target = width / 5.0
    mag = 10 ** math.floor(math.log10(target))
    length = max(m for m in (1, 2, 5, 10) if m * mag <= target) * mag
    L = int(round(length * pn.k))
    x0, y0, x1, y1 = pn.box
    label = f"{length:g} m"
    (tw, th), _ = cv2.getTextSize(label, _FONT, 0.45 * s, 1)
    bw, bh = max(L, tw) + int(16 * s), th + int(22 * s)
    bx1, by1 = x1 - int(6 * s), y1 - int(6 * s)
    bx0, by0 = bx1 - bw, by1 - bh
    if bx0 <= x0 or by0 <= y0:
        return
    cv2.rectangle(img, (bx0, by0), (bx1, by1), (255, 255, 255), -1)
    cv2.rectangle(img, (bx0, by0), (bx1, by1), (0, 0, 0), 1)
    cx = (bx0 + bx1) // 2
    cv2.rectangle(img, (cx - L // 2, by0 + int(6 * s)), (cx - L // 2 + L, by0 + int(10 * s)), (0, 0, 0), -1)
    _text(img, label, (cx, by1 - int(5 * s)), 0.45 * s, _bgr(_TEXT), align="center")


def _legend(img, model: BuildingModel, box, s: float) -> None:
    """Legend swatches and the summary numbers in the free quarter of the page."""
    import cv2

    x0, y0, x1, y1 = box
    entries = [
        ("fill", COLOURS["occupied"], "occupied pixels (projection)"),
        ("line1", COLOURS["boundary"], "traced boundary"),
        ("line3", COLOURS["polygon"], "Manhattan polygon"),
        ("line1", COLOURS["room"], "solid wireframe"),
        ("fill", COLOURS["door"], "door"),
        ("fill", COLOURS["window"], "window"),
    ]
    lines = _summary(model).split("\n")
    n = len(entries) + 1 + len(lines)
    lh = int(min(22 * s, max(8.0, (y1 - y0) / max(n, 1))))
    scale = 0.5 * s * min(1.0, lh / (22 * s))
    y = y0 + lh
    for kind, colour, label in entries:
        c = _bgr(colour)
        if kind == "fill":  # openings are drawn translucent: show the colour as it appears
            a = 1.0 if colour == COLOURS["occupied"] else _OPENING_ALPHA
            c = tuple(int(round(255 * (1 - a) + v * a)) for v in c)
            cv2.rectangle(img, (x0, y - int(0.55 * lh)), (x0 + int(1.6 * lh), y), c, -1)
        else:
            t = 3 if kind == "line3" else 1
            cv2.line(img, (x0, y - lh // 4), (x0 + int(1.6 * lh), y - lh // 4), c, max(1, int(round(t * s))))
        _text(img, label, (x0 + int(2.2 * lh), y), scale, _bgr(_TEXT))
        y += lh
    y += lh
    tab = x0 + int(120 * s * lh / (22 * s))
    for line in lines:
        m = re.match(r"^(\S+(?: \S+)?)\s{2,}(.*)$", line)
        if m:
            _text(img, m.group(1), (x0, y), scale, _bgr(_TEXT))
            _text(img, m.group(2), (tab, y), scale, _bgr(_TEXT))
        else:
            _text(img, line.strip(), (x0 + int(12 * s), y), scale, _bgr(_TEXT))
        y += lh


# --------------------------------------------------------------------------- geometry


def _split(total: int, ratios) -> list[int]:
    r = np.asarray(ratios, dtype=np.float64)
    first = int(round(total * r[0] / r.sum()))
    return [first, total - first]


def _pose_wireframe(model: BuildingModel) -> np.ndarray:
    return to_pose(np.asarray(model.wireframe, dtype=np.float64).reshape(-1, 2, 3), model.rotation, model.pivot)


def _limits(model: BuildingModel, wf: np.ndarray) -> dict[str, tuple[float, float, float, float]]:
    """Data limits (metres) of each panel: the projection image, its curves and the model, padded 3 %."""
    projs = {p.plane: p for p in model.projections}
    corners = [to_pose(np.asarray(op.corners), model.rotation, model.pivot) for op in model.openings]
    out = {}
    for plane, (i, j) in _AXES.items():
        pts = [wf.reshape(-1, 3)[:, [i, j]]] + [c[:, [i, j]] for c in corners]
        pr = projs.get(plane)
        if pr is not None:
            img = np.asarray(pr.image)
            ox, oy = map(float, np.asarray(pr.origin, dtype=np.float64).reshape(2))
            g = float(pr.grid)
            if img.ndim == 2 and img.size:
                h, w = img.shape
                pts.append(np.array([[ox, oy], [ox + w * g, oy + h * g]]))
            pts.append(np.asarray(pr.boundary, dtype=np.float64).reshape(-1, 2))
            pts.append(np.asarray(pr.polygon, dtype=np.float64).reshape(-1, 2))
        p = np.vstack(pts) if pts else np.zeros((0, 2))
        p = p[np.isfinite(p).all(axis=1)]
        if len(p) == 0:
            lo, hi = np.zeros(2), np.ones(2)
        else:
            lo, hi = p.min(axis=0), p.max(axis=0)
        span = np.maximum(hi - lo, 0.5)
        mid = (lo + hi) / 2
        lo, hi = mid - span * 0.515, mid + span * 0.515
        out[plane] = (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))
    return out


def _pose_size(model: BuildingModel, wf: np.ndarray) -> np.ndarray:
    """Extent (x, y, z) of the model in the pose frame, from the solid (else the wireframe)."""
    v = np.asarray(model.solid.vertices, dtype=np.float64).reshape(-1, 3)
    pts = to_pose(v, model.rotation, model.pivot) if len(v) else wf.reshape(-1, 3)
    return np.ptp(pts, axis=0) if len(pts) else np.ones(3)


def _summary(model: BuildingModel) -> str:
    v = to_pose(np.asarray(model.solid.vertices, dtype=np.float64).reshape(-1, 3), model.rotation, model.pivot)
    size = np.ptp(v, axis=0) if len(v) else np.zeros(3)
    kinds = [o.kind for o in model.openings]
    off = np.asarray(model.offset, dtype=float).reshape(3)
    lines = [
        f"extent      {size[0]:.3f} x {size[1]:.3f} x {size[2]:.3f} m (pose frame)",
        f"volume      {model.solid.volume if len(v) else 0.0:.3f} m3",
        f"rotation    {math.degrees(model.rotation):.4f} deg",
        f"corners     {len(np.asarray(model.corners).reshape(-1, 3))}",
        f"wall faces  {len(model.wall_faces)}",
        f"doors       {kinds.count('door')}",
        f"windows     {kinds.count('window')}",
    ]
    bottoms = {f.id: float(np.asarray(f.corners)[:, 2].min()) for f in model.wall_faces}
    for n, op in enumerate(model.openings):
        # sill above the bottom of its wall face (the floor there), as in report.json
        sill = op.sill - bottoms.get(op.wall_id, 0.0)
        lines.append(f"  {op.kind[0].upper()}{n} wall {op.wall_id}: {op.width:.3f} x {op.height:.3f} m"
                     + (f", sill {sill:.3f}" if op.kind == "window" else ""))
        if n >= 14:
            lines.append(f"  ... {len(model.openings) - n - 1} more")
            break
    lines.append(f"offset      {off[0]:.3f} {off[1]:.3f} {off[2]:.3f}")
    if model.crs:
        lines.append(f"crs         {model.crs}")
    return "\n".join(lines)
