"""Wall lines at any angle and the plan outline from their arrangement (issue 19).

1. :func:`wall_lines`: per detected direction, the wall points whose normal is
   within ``dir_band_deg`` of it are projected onto the normal; peaks of that
   offset histogram with enough points spread along the line and up the wall
   are wall lines; each is refit (total least squares) on the points of its
   band.  A line within ``snap_deg`` of its direction takes the direction's
   angle (the support-weighted mean of its lines' measured angles); both angles
   are reported.
2. :func:`outline_parts`: the lines, clipped to the room's region grown by 1 m,
   cut the plan into cells (shapely polygonize); a cell is inside when most of
   it lies under the ceiling region; each inside cell gets the ceiling height
   of its ceiling points; cells of one height form one part.  Every outline edge
   therefore lies on a measured wall line (or a curved wall's circle) and every
   corner is the intersection of two of them.  Of two inside cells that meet
   along a stretch of wall with wall points all along it, the one without
   ceiling points is behind the wall and left out (:func:`_drop_behind_walls`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.geometry.grids import disk

#: name -> (value, reason)
THRESHOLDS = {
    "dir_band_deg": (3.0, "degrees: wall points of one direction (PCA normals scatter ~1 degree)"),
    "offset_bin": (0.01, "m, offset histogram bin"),
    "band": (0.03, "m: points of a wall line (noise 2-3 mm, walls 2 cm apart are not expected)"),
    "min_points": (60, "points of the sample on a wall line"),
    "min_length": (0.2, "m spread along the line (5-95 %): a 40 cm wall between two obtuse corners shows only "
                        "~23 cm of points with clean normals (10 cm lost at each corner); a reveal through a 20 cm "
                        "wall shows less, and is harmless anyway (its line cuts cells that are inside on both sides)"),
    "short_length": (0.3, "m: a line spread less than this (a 40 cm wall, or a reveal) must reach up to the ceiling"),
    "short_top": (0.3, "m below the lowest ceiling (5 % of its points) a short line's points must reach (95 %): "
                       "a wall stands up to the ceiling, a reveal ends at its lintel (2.1 m, 0.5-0.8 m lower)"),
    "min_height": (0.25, "m spread up the wall (5-95 %): a ceiling step of 30 cm is a wall line too"),
    "line_sep": (0.06, "m: two peaks closer than this are one wall"),
    "min_wall_gap": (0.2, "m: of two parallel lines closer than this only the better supported is a wall "
                          "(a window pane 9 cm behind its wall face is not; niches shallower than this are lost)"),
    "residual_sep_deg": (2.0, "degrees: a direction of the points no line explains this close to a direction "
                              "already searched is its scatter (clutter, reveals), not a wall of its own"),
    "residual_sharp": (4.0, "a residual direction holds this many times more normals within 1.5 degrees than "
                            "3-6 degrees off (8x the density): a plane's peak; a curved wall's spread holds 0.5x"),
    "snap_deg": (0.5, "degrees: a line this close to its direction is parallel to it, if its angle agrees with "
                      "the others' within its precision (3 standard errors + snap_floor_deg)"),
    "snap_floor_deg": (0.05, "degrees a line may differ from its parallels beyond its standard errors (half the "
                             "0.1 degree asked)"),
    "coverage_grow": (0.15, "m the ceiling region is grown by before cells are judged: ceiling points within "
                             "~10 cm of a wall lose their flat normal (the PCA neighbourhood reaches the wall)"),
    "inside_share": (0.5, "share of a cell under the ceiling region that makes it inside"),
    "height_tol": (0.03, "m: cells with ceilings closer than this are one part"),
    "behind_support": (0.6, "share of a shared cell edge's 5 cm bins with wall points that makes it a wall "
                             "(a window leaves the strip above it; a door the lintel)"),
    "behind_density": (0.1, "ceiling points per m^2 of a cell behind a wall, relative to its neighbour's, "
                             "below which it is outside (a room cell holds thousands, one behind a wall none)"),
    "min_cell_area": (0.02, "m^2: slivers between nearly coincident lines are dropped"),
}


def T(name: str):
    return THRESHOLDS[name][0]


@dataclass(frozen=True)
class WallLine:
    """One wall line in plan: points p with ``p . normal = offset``.

    Parameters
    ----------
    normal : (2,) unit horizontal normal (direction of the detected peak's side)
    offset : float, metres
    measured_deg, snapped_deg : float, degrees in [0, 180): the line's own direction
        (of its normal) and the one it was given
    support : int, points of the sample on it
    """

    normal: tuple
    offset: float
    measured_deg: float
    snapped_deg: float
    support: int


def _tls(xy: np.ndarray) -> tuple[np.ndarray, float]:
    c = xy.mean(axis=0)
    w, v = np.linalg.eigh(np.cov((xy - c).T))
    n = v[:, 0]
    return n, float(n @ c)


def _lines_of(xy, z, n, deg: float, ceiling_low: float = np.inf) -> list:
    """(fitted normal, points of the line) for each wall line of one direction."""
    nrm = np.array([np.cos(np.deg2rad(deg)), np.sin(np.deg2rad(deg))])
    ang = np.rad2deg(np.arctan2(n[:, 1], n[:, 0])) % 180.0
    sel = np.abs((ang - deg + 90.0) % 180.0 - 90.0) < T("dir_band_deg")
    P, Z = xy[sel], z[sel]
    if len(P) < T("min_points"):
        return []
    r = P @ nrm
    b = T("offset_bin")
    edges = np.arange(r.min() - b, r.max() + 2 * b, b)
    h, _ = np.histogram(r, edges)
    w = int(round(T("band") / b))
    cs = np.r_[0, np.cumsum(h)]
    k = np.arange(len(h))
    h = cs[np.minimum(k + w + 1, len(h))] - cs[np.maximum(k - w, 0)]  # points within the band of each bin
    tang = np.array([-nrm[1], nrm[0]])
    out: list = []
    centres: list = []
    for i in np.argsort(-h, kind="stable"):
        if h[i] < T("min_points"):
            break
        c = 0.5 * (edges[i] + edges[i + 1])
        if any(abs(c - o) < T("line_sep") for o in centres):
            continue
        centres.append(c)
        m = np.abs(r - c) < T("band")
        if m.sum() < T("min_points"):
            continue
        s = P[m] @ tang
        spread = np.ptp(np.percentile(s, [5, 95]))
        if spread < T("min_length") or np.ptp(np.percentile(Z[m], [5, 95])) < T("min_height"):
            continue
        if spread < T("short_length") and np.percentile(Z[m], 95) < ceiling_low - T("short_top"):
            continue  # short and ending below the ceiling: the jamb of a door or window, not a wall
        nn, off = _tls(P[m])
        if nn @ nrm < 0:
            nn, off = -nn, -off
        m2 = np.abs(P @ nn - off) < 0.7 * T("band")
        if m2.sum() >= T("min_points"):
            nn, off = _tls(P[m2])
            if nn @ nrm < 0:
                nn, off = -nn, -off
            m = m2
        out.append((nn, P[m]))
    kept: list = []
    for nn, Q in sorted(out, key=lambda it: -len(it[1])):
        off = float(np.mean(Q @ nrm))
        if all(abs(off - float(np.mean(Q2 @ nrm))) >= T("min_wall_gap") for _, Q2 in kept):
            kept.append((nn, Q))
    return kept


def _angle_sigma_deg(nn: np.ndarray, Q: np.ndarray) -> float:
    """Standard error (degrees) of a total-least-squares line's angle: residual RMS over the
    points' spread along it and the square root of their number."""
    t = np.array([-nn[1], nn[0]])
    along, across = Q @ t, Q @ nn
    spread = max(float(np.std(along)), 1e-3)
    return float(np.rad2deg(np.std(across) / (spread * np.sqrt(len(Q)))))


def _directions(st, low: float):
    """(direction in degrees, its lines as :func:`_lines_of` gives them) pairs: the scan's
    directions on all wall points, then the directions of the points no line of those explains
    (a wall 4 degrees off a stronger one: its peak was merged into the stronger one's,
    ``peak_sep_deg``), whose lines are looked for among those points only."""
    from pcrecon.anyangle.curved import free_points
    from pcrecon.anyangle.detect import T as detect_T, _peaks

    out = [(float(d), _lines_of(st.wall_xy, st.wall_z, st.wall_normal, float(d), low)) for d in st.directions_deg]
    first = [WallLine((float(nn[0]), float(nn[1])), float(np.mean(Q @ nn)), 0.0, 0.0, len(Q))
             for _, found in out for nn, Q in found]
    free = free_points(st.wall_xy, st.wall_normal, first)
    if free.sum() < T("min_points"):
        return out
    ang = np.rad2deg(np.arctan2(st.wall_normal[free, 1], st.wall_normal[free, 0])) % 180.0
    dirs, shares = _peaks(ang)
    for d, sh in zip(dirs, shares):
        near = np.abs((np.asarray(st.directions_deg) - d + 90.0) % 180.0 - 90.0)
        if sh * free.sum() < detect_T("peak_share") * len(st.wall_xy) or (len(near) and near.min() < T("residual_sep_deg")):
            continue
        off = np.abs((ang - d + 90.0) % 180.0 - 90.0)
        if (off < 1.5).sum() < T("residual_sharp") * ((off > 3.0) & (off < 6.0)).sum():
            continue  # normals spread evenly (a curved wall), not a plane's narrow peak
        out.append((float(d), _lines_of(st.wall_xy[free], st.wall_z[free], st.wall_normal[free], float(d), low)))
    return out


def wall_lines(st) -> list[WallLine]:
    """Wall lines of a :class:`~pcrecon.anyangle.detect.ScanStructure` (see the module doc)."""
    lines: list = []
    low = float(np.percentile(st.ceiling[:, 2], 5)) if len(st.ceiling) else np.inf
    for deg, found in _directions(st, low):
        meas = [float(np.rad2deg(np.arctan2(nn[1], nn[0])) % 180.0) for nn, _ in found]
        sig = [_angle_sigma_deg(nn, Q) for nn, Q in found]
        dev = lambda m, ref: (m - ref + 90.0) % 180.0 - 90.0  # noqa: E731
        close = [k for k, m in enumerate(meas) if abs(dev(m, deg)) < T("snap_deg")]
        snapped = float(deg)
        while close:
            w = np.array([len(found[k][1]) for k in close], float)
            snapped = float((deg + (w * np.array([dev(meas[k], deg) for k in close])).sum() / w.sum()) % 180.0)
            # a line measured further from the others than its precision allows is not parallel to
            # them (two chamfers 0.5 degrees apart): it keeps its angle, the rest are fitted again
            z = [abs(dev(meas[k], snapped)) - 3.0 * sig[k] - T("snap_floor_deg") for k in close]
            if max(z) <= 0:
                break
            close.pop(int(np.argmax(z)))
        for k, (m, (nn, Q)) in enumerate(zip(meas, found)):
            use = snapped if k in close else m
            u = np.array([np.cos(np.deg2rad(use)), np.sin(np.deg2rad(use))])
            if u @ nn < 0:
                u = -u
            lines.append(WallLine((float(u[0]), float(u[1])), float(np.mean(Q @ u)), m, use, len(Q)))
    lines.sort(key=lambda ln: (round(ln.snapped_deg, 3), ln.offset))
    return lines


def _cells(lines: list, bounds: tuple, arcs: tuple = ()):
    from shapely.geometry import LineString, box
    from shapely.ops import polygonize, unary_union

    x0, y0, x1, y1 = bounds
    frame = box(x0, y0, x1, y1)
    L = max(x1 - x0, y1 - y0) * 3
    segs = [frame.boundary]
    for ln in lines:
        n = np.asarray(ln.normal)
        t = np.array([-n[1], n[0]])
        c = n * ln.offset
        seg = LineString([c - L * t, c + L * t]).intersection(frame)
        if not seg.is_empty:
            segs.append(seg)
    for a in arcs:  # curved walls: their circles, as polygons within seg_tol (pcrecon.anyangle.curved)
        from pcrecon.anyangle.curved import circle_ring

        ring = circle_ring(a)
        seg = LineString(np.vstack([ring, ring[:1]])).intersection(frame)
        if not seg.is_empty:
            segs.append(seg)
    return [c for c in polygonize(unary_union(segs)) if c.area > T("min_cell_area")]


def _coverage(cell, mask: np.ndarray, origin: np.ndarray, g: float) -> float:
    import cv2

    ring = (np.asarray(cell.exterior.coords) - origin) / g
    x0, y0 = np.floor(ring.min(axis=0)).astype(int)
    x1, y1 = np.ceil(ring.max(axis=0)).astype(int) + 1
    img = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillPoly(img, [np.round((ring - [x0, y0]) * 8).astype(np.int32)], 1, shift=3)
    H, W = mask.shape
    sub = np.zeros_like(img, bool)
    ya, yb, xa, xb = max(y0, 0), min(y1, H), max(x0, 0), min(x1, W)
    if ya < yb and xa < xb:
        sub[ya - y0:yb - y0, xa - x0:xb - x0] = mask[ya:yb, xa:xb]
    n = int(img.sum())
    return float((sub & (img > 0)).sum()) / n if n else 0.0


def _ceiling_of(cell, ceil: np.ndarray) -> float | None:
    import shapely

    inside = shapely.contains_xy(cell, ceil[:, 0], ceil[:, 1])
    z = ceil[inside, 2]
    if len(z) < 20:
        return None
    h, e = np.histogram(z, np.arange(z.min() - 0.01, z.max() + 0.02, 0.01))
    i = int(np.argmax(h))
    near = z[np.abs(z - 0.5 * (e[i] + e[i + 1])) < 0.02]
    return float(np.median(near))


def _line_of(p0: np.ndarray, p1: np.ndarray, lines: list):
    for ln in lines:
        n = np.asarray(ln.normal, float)
        if abs(p0 @ n - ln.offset) < 1e-3 and abs(p1 @ n - ln.offset) < 1e-3:
            return ln
    return None


def _walled(ln, p0: np.ndarray, p1: np.ndarray, st, z_top: float) -> bool:
    """Whether wall points stand along the segment p0-p1 of wall line ``ln`` below ``z_top``
    (in ``behind_support`` of its 5 cm bins): a wall there, not a line carried on through a room."""
    n = np.asarray(ln.normal, float)
    cos_tol = np.cos(np.deg2rad(T("dir_band_deg")))
    on = ((np.abs(st.wall_xy @ n - ln.offset) < T("band")) & (np.abs(st.wall_normal @ n) > cos_tol)
          & (st.wall_z < z_top))
    L = float(np.linalg.norm(p1 - p0))
    s = (st.wall_xy[on] - p0) @ ((p1 - p0) / L)
    s = s[(s >= 0) & (s <= L)]
    nb = max(1, int(L / 0.05))
    h, _ = np.histogram(s, bins=nb, range=(0.0, L))
    return bool((h > 0).mean() >= T("behind_support"))


def _drop_behind_walls(inside: list, lines: list, st) -> list:
    """The inside cells without those behind a wall: of two cells that meet along a stretch of
    wall line with wall points all along it (below the lower ceiling: a ceiling step is no
    wall), the one with under ``behind_density`` of the other's ceiling points per m^2 is outside.

    The coverage test grows and closes the ceiling region by tens of centimetres, so a small
    cell just behind a short wall (the triangle beyond the front of a bay whose sides would
    meet 30 cm further out) counts as inside; its ceiling points (none) say it is not.
    """
    import shapely
    from shapely.ops import linemerge

    dens = [float(shapely.contains_xy(c, st.ceiling[:, 0], st.ceiling[:, 1]).sum()) / c.area for c, _ in inside]
    drop: set = set()
    for i in range(len(inside)):
        for j in range(i + 1, len(inside)):
            a, b = inside[i][0], inside[j][0]
            if not a.intersects(b):
                continue
            shared = a.boundary.intersection(b.boundary)
            pieces = [g for g in getattr(shared, "geoms", [shared]) if g.geom_type == "LineString"]
            if not pieces:
                continue
            merged = linemerge(pieces) if len(pieces) > 1 else pieces[0]
            lo, hi = (i, j) if dens[i] <= dens[j] else (j, i)
            if dens[lo] >= T("behind_density") * dens[hi]:
                continue
            z_top = min(z for z in (inside[i][1], inside[j][1], np.inf) if z is not None) - 0.05
            for g in getattr(merged, "geoms", [merged]):
                p0, p1 = np.asarray(g.coords)[[0, -1]]
                if np.linalg.norm(p1 - p0) < T("min_length"):
                    continue
                ln = _line_of(p0, p1, lines)
                if ln is not None and _walled(ln, p0, p1, st, z_top):
                    drop.add(lo)
                    break
    return [it for k, it in enumerate(inside) if k not in drop]


def outline_parts(st, lines: list, arcs: tuple = ()) -> list:
    """``[(shapely Polygon, ceiling z), ...]``: the room's parts by ceiling height, largest first.

    ``arcs``: curved walls (:class:`pcrecon.anyangle.curved.Arc`), whose circles cut the plan too.
    """
    from shapely.ops import unary_union

    H, W = st.mask.shape
    g = st.grid
    bounds = (st.origin[0], st.origin[1], st.origin[0] + W * g, st.origin[1] + H * g)
    import cv2

    r = max(1, int(round(T("coverage_grow") / g)))
    ker = disk(r)
    mask = cv2.dilate(st.mask.astype(np.uint8), ker).astype(bool)
    inside = []
    for c in _cells(lines, bounds, tuple(arcs)):
        if _coverage(c, mask, st.origin, g) >= T("inside_share"):
            inside.append([c, _ceiling_of(c, st.ceiling)])
    if not inside:
        return []
    inside = _drop_behind_walls(inside, lines, st)
    known = [z for _, z in inside if z is not None]
    main = float(np.median(known)) if known else float(st.floor + 2.5)
    for it in inside:
        if it[1] is None:
            it[1] = main
    inside.sort(key=lambda it: it[1])
    groups: list = []
    for c, z in inside:
        if groups and z - groups[-1][1][-1] < T("height_tol"):
            groups[-1][0].append(c)
            groups[-1][1].append(z)
        else:
            groups.append(([c], [z]))
    parts = []
    for cs, zs in groups:
        u = unary_union(cs)
        w = np.array([c.area for c in cs])
        parts.append((u, float(np.sum(np.array(zs) * w) / w.sum())))
    parts.sort(key=lambda p: -p[0].area)
    return parts
