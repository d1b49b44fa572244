"""Image analysis of one wall plane: empty regions of the wall image, their tests, the
refined rectangle of each accepted one (the method of the paper, steps 2-6, with the
hole-versus-shadow evidence of :mod:`.evidence` and the sides of :mod:`.sides`).

:func:`find_in_wall` takes a :class:`~.passes.WallEvidence` and returns a
:class:`~.results.WallResult`; :func:`wall_image` builds the frozen :class:`WallImage`
every candidate test reads; :func:`examine` decides one connected component.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.manhattan.openings.evidence import (IN_SIGHT_MIN, IN_SIGHT_THROUGH, MERGED_HOLE_EMPTY,
                                                 SEEN_THROUGH_INSET, SEEN_THROUGH_MIN_COVER, SEEN_THROUGH_TRIM,
                                                 reveal_core, support)
from pcrecon.manhattan.openings.frame import floor_below, owner
from pcrecon.manhattan.openings.outline import BOUNDED_SIDE_COVER, side_bounded, side_hits
from pcrecon.manhattan.openings.results import Candidate, WallResult, empty_info
from pcrecon.manhattan.openings.sides import locate_side
from pcrecon.model import Opening

MIN_SEGMENT = 0.10  # m, shortest perimeter segment of the support (and >= 2.5 spacings, >= 3 px)
EDGE_MARGIN = 0.06  # m, a hole keeps this (and >= 3 px) from the side and top outline of its wall
# the closing fills empty runs between the wall surface's samples up to this many sparse
# spacings: what the 3x3 closing fills on an uncapped pixel of two spacings, so a wall whose
# pixel is capped (5 cm) below two spacings is read at its own spacing, not as porous (see
# closing_pixels, closed_occupancy)
CLOSE_SPACINGS = 4.0
# an opening's sides span at least this many sparse point spacings of its wall: a shorter
# empty run on a wall that sparse is not told from the gaps between samples (room_scan2's
# wall 0, 7-10 cm spacing: its 0.3 m "windows" split, merged and moved by 0.2-0.4 m when
# every second point was dropped); binds only on walls sparser than min side / 4 (6 cm)
SPARSE_SIDE_SPACINGS = 4.0
# a hole whose pixels hold points just behind the wall surface (within reveal_depth) at least
# this share as often as the pixels around it hold wall-surface points is a surface sampled
# like the wall, a few cm behind it (a leaning or recessed panel, a closed leaf), not a hole:
# the PCL room's end wall (room_scan1 and room_scan2, 600-700 points/m2 on and behind it) holds
# a panel leaning back 5 cm per m whose top lies beyond the surface tolerance; each station read
# another 0.3-0.4 m "window" where it crossed the tolerance (1.6-5.8 on them).  A pane returns a
# few pulses (synth glass: 8 %), a reveal seen at an angle fills a strip at the hole's side
FILLED_SHARE = 0.5
SMALL_FACTOR = 0.6  # components narrower / lower than this share of min_width / min_height are noise
MERGED_CORE_SHARE = 0.95  # a merged hole's core is a proper part of the component's box
MERGED = "merged"  # core_box's note: the core is a merged component's tall columns
# a hole near a floor is a window when the wall runs on below it (:func:`has_sill`):
SILL_MIN = 0.03  # m, lowest sill told from a door's threshold (a door reaches the floor)
SILL_CLEAR = 0.015  # m (and >= 4 sigma): the floor's own line at the wall foot is no sill
SILL_COVER = 0.5  # share of the width (bins along it) where the wall surface runs on below the hole
# a seen-through side trimmed off a hidden strip stops at a jamb in it: a pixel column whose reveal
# points hold this share of the candidate's height segments (a jamb runs the opening's height; a
# shadow's hidden wall has no points behind it; half, as the support reads a perimeter segment)
TRIM_JAMB_COVER = 0.5


@dataclass(frozen=True, eq=False)
class WallImage:
    """The wall image of one plane and the per-wall values the candidate tests use.

    inside : (H, W) bool, pixel centres inside the outline (union of the face rectangles);
    inv : (H, W) uint8, empty pixels inside the outline (after the closing of ``occ``,
    :func:`closed_occupancy`);
    lab, stats : connected components of ``inv`` (OpenCV, 4-connected);
    br, bc, bd : row, column and dr (m) of the seen-into-the-wall points in the image;
    pad_forbidden : outside pixels a hole may not reach (sides and top), padded by ``mrg``;
    mrg : that margin in pixels; seg_px : perimeter segment of the support, pixels;
    door_tol : a bottom within this of a floor is a door's (m).
    """

    ev: object  # WallEvidence
    inside: np.ndarray
    inv: np.ndarray
    nlab: int
    lab: np.ndarray
    stats: np.ndarray
    br: np.ndarray
    bc: np.ndarray
    bd: np.ndarray
    pad_forbidden: np.ndarray
    mrg: int
    kernel: np.ndarray
    seg_px: int
    door_tol: float


def wall_image(ev, p) -> WallImage:
    """Outline mask, empty-pixel image and its components, reveal pixels of one plane."""
    import cv2

    G, P, gr = ev.plane, ev.parts, ev.grid
    g, W, H = gr.g, gr.W, gr.H
    # perimeter segments for the seen-into-the-wall support: long enough to hold
    # a point of a reveal at the measured spacing
    seg_px = max(3, int(np.ceil(max(MIN_SEGMENT, 2.5 * gr.spacing) / g)))
    door_tol = float(p.door_floor_tol) if p.door_floor_tol is not None else max(0.06, 3.0 * g)

    # outline mask: union of the face rectangles (pixel centres inside)
    cc = G.smin + (np.arange(W) + 0.5) * g
    rr = G.tmin + (np.arange(H) + 0.5) * g
    inside = np.zeros((H, W), dtype=bool)
    for (s0, s1, t0, t1, _) in G.rects:
        inside[np.ix_((rr > t0) & (rr < t1), (cc > s0) & (cc < s1))] = True

    # closing fills the gaps between neighbouring points but keeps holes' straight sides
    occ = closed_occupancy(ev)
    inv = (inside & (occ == 0)).astype(np.uint8)

    # seen-into-the-wall points: just behind the wall surface
    bc = np.floor((P.HS - G.smin) / g).astype(np.int64)
    br = np.floor((P.HT - G.tmin) / g).astype(np.int64)
    okb = (br >= 0) & (br < H) & (bc >= 0) & (bc < W)
    br, bc, bd = br[okb], bc[okb], P.HR[okb]

    # outside pixels that are allowed to touch an opening: below the outline (doors)
    col_has = inside.any(axis=0)
    col_bottom = np.where(col_has, inside.argmax(axis=0), H)
    rows = np.arange(H)[:, None]
    forbidden = (~inside) & (rows >= col_bottom[None, :])
    # pixels outside the image count as forbidden on the sides/top, allowed below
    # a hole must keep a margin from the side and top outline: a component that
    # reaches it continues beyond the face (a gap of the model, a reflex corner
    # whose perpendicular wall closes the image), so it is not this wall's opening
    mrg = max(3, int(np.ceil(EDGE_MARGIN / g)))
    pad_forbidden = np.pad(forbidden, mrg, constant_values=True)
    pad_forbidden[:mrg, :] = False  # below the image

    nlab, lab, stats, _ = cv2.connectedComponentsWithStats(inv, connectivity=4)
    kernel = np.ones((2 * mrg + 1, 2 * mrg + 1), np.uint8)
    return WallImage(ev, inside, inv, nlab, lab, stats, br, bc, bd, pad_forbidden, mrg, kernel, seg_px, door_tol)


def closing_pixels(spacing: float, g: float) -> int:
    """Side (pixels, odd) of the square closing of the wall image: it fills empty runs of about
    CLOSE_SPACINGS sparse point spacings, and at least 2 pixels (3x3: unchanged wherever the
    pixel is the automatic two spacings or a dense wall's 1.5 cm floor)."""
    # odd (a centred square: an even one shifts the closed image by a pixel, a door's foot
    # by 17 cm on the stairway sample); radius rounded, so a wall just above the cap keeps 3x3
    r = int(np.floor(0.5 * CLOSE_SPACINGS * spacing / g + 0.5))
    return 2 * max(1, r) + 1


def closed_occupancy(ev) -> np.ndarray:
    """The occupancy image closed so that the gaps between neighbouring samples of the wall
    are filled but holes keep their straight sides: the wall surface's points by the square
    of :func:`closing_pixels` (its sparse spacing), every point of the band by 3x3.

    The points off the surface (a door's leaf, a frame, things seen in a hole within the
    band) are no samples of the wall at its spacing: closed by the wall's square, the few
    points seen in a door's foot on a sparse corridor wall (7.1 cm, a 7x7 square) merged
    with its jamb into a 0.4 m sill and the door came out a window.
    """
    import cv2

    k = closing_pixels(ev.grid.spacing, ev.grid.g)
    out = cv2.morphologyEx(ev.occ, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    if k > 3:
        out |= cv2.morphologyEx(surface_image(ev), cv2.MORPH_CLOSE, np.ones((k, k), np.uint8))
    return out


def surface_image(ev) -> np.ndarray:
    """(H, W) uint8: 1 where a pixel holds a point of the wall surface in the band (the
    surface part of ``ev.occ``)."""
    G, P, gr = ev.plane, ev.parts, ev.grid
    out = np.zeros((gr.H, gr.W), dtype=np.uint8)
    for S, T, sb in zip(P.S, P.T, P.SB):
        if sb is not None:
            S, T = S[sb], T[sb]
        c = np.floor((S - G.smin) / gr.g).astype(np.intp)
        r = np.floor((T - G.tmin) / gr.g).astype(np.intp)
        ok = (c >= 0) & (c < gr.W) & (r >= 0) & (r < gr.H)
        out[r[ok], c[ok]] = 1
    return out


def resolvable_side(spacing: float) -> float:
    """Shortest opening side (m) a wall of this sparse point spacing tells from its sampling gaps."""
    return SPARSE_SIDE_SPACINGS * spacing


def find_in_wall(ev, floors: list, p, through=None) -> WallResult:
    """Wall image -> components -> tests -> refined sides, for one wall plane.

    ``through``: the :class:`~.evidence.SightLines` of the seen-through test, or None.
    """
    img = wall_image(ev, p)
    info = empty_info()
    for i in (r[4] for r in ev.plane.rects):
        info["grid"][i] = ev.grid.g
        info["surface_tol"][i] = ev.fit.tol
        info["surface_offset"][i] = ev.fit.d0
        info["noise_sigma"][i] = ev.fit.sigma
        info["door_floor_tol"][i] = img.door_tol
        if resolvable_side(ev.grid.spacing) > min(float(p.min_width), float(p.min_height)):
            info["too_sparse"][i] = resolvable_side(ev.grid.spacing)
    found: list = []
    cands: list = []
    for k in range(1, img.nlab):
        verdict = examine(img, k, floors, p, through)
        if verdict is None:
            continue
        cand, opening = verdict
        cands.append(cand)
        if opening is not None:
            found.append(opening)
    return WallResult(tuple(found), tuple(cands), info)


def examine(img: WallImage, k: int, floors: list, p, through) -> tuple | None:
    """``(Candidate, (Opening, support) or None)`` of component ``k``; None when it is too
    small to report (noise, gaps, pictures' shadows)."""
    G, g = img.ev.plane, img.ev.grid.g
    x0, y0, w, h, area = (int(v_) for v_ in img.stats[k])
    min_w, min_h = float(p.min_width), float(p.min_height)
    min_px = (min_w * min_h) / (g * g) * 0.5
    if area < min_px or w * g < SMALL_FACTOR * min_w or h * g < SMALL_FACTOR * min_h:
        return None
    s_c = (G.smin + x0 * g, G.smin + (x0 + w) * g)
    t_c = (G.tmin + y0 * g, G.tmin + (y0 + h) * g)
    wall_id = owner(G.rects, 0.5 * sum(s_c), 0.5 * sum(t_c))

    def reject(reason, sup=0.0, kind=None):
        return Candidate(wall_id, s_c, t_c, kind, False, reason, float(sup)), None

    core, why = core_box(img, k, (x0, y0, w, h, area), p)
    if core is None:
        return reject(why)
    merged = why == MERGED
    X0, X1, Y0, Y1 = core
    # seen-into-the-wall support in the footprint dilated by two pixels
    H, W = img.inv.shape
    fy0, fy1 = max(Y0 - 2, 0), min(Y1 + 2, H)
    fx0, fx1 = max(X0 - 2, 0), min(X1 + 2, W)
    sup = support(img.br, img.bc, img.bd, fy0, fy1, fx0, fx1, core, float(p.max_wall_thickness), img.seg_px)
    kind, (s0, s1, t0, t1) = refine_rect(img, core, floors, p)
    if merged and kind != "door":
        # (the tall-column core is a door's beside a low shadow at its foot; a window's
        # there took the shadow's edge for a side: synth.wild seeds 5 and 6, 4-5 cm off)
        return reject("not rectangular: a merged component's tall columns are kept as a door only", sup, kind)
    if merged and not floor_through(img.ev.parts, (s0, s1), t0, g, img.ev.fit.sigma, float(p.max_wall_thickness)):
        # a shadow at the hole's foot hides its bottom: neither a door's floor running
        # through the wall nor a window's wall below it was seen (Duplex A203: a window
        # whose 8 cm sill lies in a stair's shadow came out a door)
        return reject("merged with a shadow at its foot: its bottom (a floor running through, or a sill) "
                      "was not seen, door or window cannot be told", sup, kind)
    filled = filled_share(img, (s0, s1, t0, t1), p)
    if filled >= FILLED_SHARE:
        return reject(f"a surface just behind the wall fills it ({filled:.2f} of the wall's own sampling around it, "
                      f"within {float(p.reveal_depth):.2f} m behind): a panel or a closed leaf, no hole", sup, kind)
    # (the size tests below read the refined rectangle before a seen-through trim)
    width, height = s1 - s0, t1 - t0
    seen = getattr(through, "in_sight", None)
    sight = seen(G.o, G.u, G.v, G.n, (s0, s1, t0, t1)) if seen is not None else None
    if sight is not None and sight < IN_SIGHT_MIN:
        # (the wall there is hidden from every station by something in front of it: an open
        # leaf's shadow beside its door takes the door's jamb for its reveal support)
        return reject(f"occlusion shadow: hidden from every station by an object in front of the wall "
                      f"({sight:.2f} of it in sight, support {sup:.3f})", sup, kind)
    if sup < p.min_behind_support:
        through_share, (c0, c1) = (through.share(G.o, G.u, G.v, G.n, (s0, s1, t0, t1), float(p.max_wall_thickness))
                                   if through is not None and getattr(through, "through", True) else (0.0, (s0, s1)))
        if through_share < SEEN_THROUGH_MIN_COVER:
            return reject(f"occlusion shadow: nothing seen through it (support {sup:.3f}, "
                          f"seen through {through_share:.2f})", sup, kind)
        if sight is not None and sight < IN_SIGHT_THROUGH:
            return reject(f"occlusion shadow: sight lines cross it but {sight:.2f} of it is in sight of a station "
                          f"(support {sup:.3f})", sup, kind)
        niche = filled_share(img, (s0, s1, t0, t1), p, float(p.max_wall_thickness), SEEN_THROUGH_INSET)
        if niche >= FILLED_SHARE:
            # (a hole's reveals and frame project onto its sides: inside them, a surface within
            # the wall's thickness sampled like the wall is a niche or a panel set back, and the
            # few sight lines crossing it ran past its edges; room_scan1's end wall: 0.58 m)
            return reject(f"a surface within the wall's thickness behind it fills it ({niche:.2f} of the wall's own "
                          f"sampling, {SEEN_THROUGH_INSET:.2f} m in from its sides): a niche or a panel, not seen "
                          f"through (support {sup:.3f})", sup, kind)
        # a hole merged with an occlusion shadow (an open leaf beside a door):
        # the sight lines end at the hole's jambs; a side of the region beyond
        # them is the shadow's, not the hole's, when that strip is hidden from the
        # stations (the crossings on the wall's surface plane stop short of a jamb the
        # station looks past at a slant, with the strip in sight: a 0.37 m reveal took
        # 0.30 m off synth.wild 6's window)
        if c0 > s0 + SEEN_THROUGH_TRIM and _hidden(G, seen, (s0, c0, t0, t1)):
            s0 = trim_to_jamb(img, (s0, c0), (t0, t1), -1, p)
        if c1 < s1 - SEEN_THROUGH_TRIM and _hidden(G, seen, (c1, s1, t0, t1)):
            s1 = trim_to_jamb(img, (c1, s1), (t0, t1), +1, p)
    if kind == "door" and (width < p.min_door_width or height < p.min_door_height):
        return reject(f"reaches the floor but {width:.2f} x {height:.2f} m is no door", sup, kind)
    if width < min_w or height < min_h:
        return reject(f"too small ({width:.2f} x {height:.2f} m)", sup, kind)
    spacing = img.ev.grid.spacing
    if min(width, height) < resolvable_side(spacing):
        return reject(f"wall too sparse: a {width:.2f} x {height:.2f} m hole is not told from the gaps between "
                      f"its samples (spacing {spacing * 100:.1f} cm, sides of at least "
                      f"{resolvable_side(spacing):.2f} m are)", sup, kind)
    wall_id = owner(G.rects, 0.5 * (s0 + s1), 0.5 * (t0 + t1))
    st = np.array([[s0, t0], [s1, t0], [s1, t1], [s0, t1]])
    corners = G.o[None, :] + st[:, :1] * G.u[None, :] + st[:, 1:] * G.v[None, :]
    opening = Opening(kind=kind, wall_id=wall_id, corners=corners)
    return Candidate(wall_id, (s0, s1), (t0, t1), kind, True, "opening", sup), (opening, sup)


def core_box(img: WallImage, k: int, box: tuple, p) -> tuple:
    """``((X0, X1, Y0, Y1), None)``: the pixel rectangle of a hole in component ``k``, or
    ``(None, reason)`` when the component is no hole of this wall."""
    import cv2

    x0, y0, w, h, area = box
    g, mrg = img.ev.grid.g, img.mrg
    sub = (img.lab[y0 : y0 + h, x0 : x0 + w] == k)
    # inside the wall outline: the component may not touch outside pixels (but below)
    ys, xs = slice(y0, y0 + h + 2 * mrg), slice(x0, x0 + w + 2 * mrg)
    subp = np.pad(sub, mrg).astype(np.uint8)
    dil = cv2.dilate(subp, img.kernel).astype(bool)
    hit = dil & img.pad_forbidden[ys, xs]
    if hit.any():
        why = outline_reason(img, hit, (x0, y0, w, h), p)
        if why is not None:
            return None, why
    # rectangularity (paper Fig. 11): rows and columns above half the peak
    rowh = sub.sum(axis=1)
    colh = sub.sum(axis=0)
    frac_r = float(np.mean(rowh > 0.5 * rowh.max()))
    frac_c = float(np.mean(colh > 0.5 * colh.max()))
    fill = area / float(w * h)
    if min(frac_r, frac_c) < p.rectangularity or fill < p.min_fill:
        # An occlusion shadow (an open door leaf, furniture) merged with a hole
        # makes the region irregular; the hole is where its reveals are: the
        # box of the points just behind the surface, if that box is empty.
        min_w, min_h = float(p.min_width), float(p.min_height)
        core = reveal_core(img.br, img.bc, img.bd, (x0, x0 + w, y0, y0 + h), float(p.reveal_depth),
                           SMALL_FACTOR * min_w / g, SMALL_FACTOR * min_h / g)
        if core is None or img.inv[core[2]:core[3], core[0]:core[1]].mean() < MERGED_HOLE_EMPTY:
            # (one jamb seen only, or none: the reveals do not box the hole) the columns
            # that run the component's height: a hole with a low shadow at its foot (a
            # fixture's, a stair's beside the wall) is its tall columns; the candidate still
            # needs its reveal support (a shadow alone has none)
            core = column_core(sub, x0, y0)
            if (core is None or (core[1] - core[0]) * g < SMALL_FACTOR * min_w
                    or (core[3] - core[2]) * g < SMALL_FACTOR * min_h
                    or (core[1] - core[0]) * (core[3] - core[2]) >= MERGED_CORE_SHARE * w * h
                    or img.inv[core[2]:core[3], core[0]:core[1]].mean() < MERGED_HOLE_EMPTY):
                return None, f"not rectangular (rows {frac_r:.2f}, columns {frac_c:.2f}, fill {fill:.2f})"
            return core, MERGED
        return core, None
    core = column_core(sub, x0, y0)
    if core is None:
        return None, "empty core rectangle"
    return core, None


def _hidden(G, seen, rect: tuple) -> bool:
    # a strip of a candidate (s0, s1, t0, t1) that no station has in sight.  Without the test
    # (a curved wall's sight lines) True: the trim as it was before the test.  When the test
    # has no say (None: no station in front, or the stations given do not explain the wall's
    # points around it) False: unknown is not hidden, and the strip stays (synth.wild 709: a
    # 0.95 m door cut 16 cm narrow to the crossings of the one station the estimate found)
    if seen is None:
        return True
    share = seen(G.o, G.u, G.v, G.n, rect)
    return share is not None and share < IN_SIGHT_THROUGH


def trim_to_jamb(img: WallImage, strip: tuple, t: tuple, side: int, p) -> float:
    """Where a seen-through candidate's side goes when the hidden ``strip`` (a, b) along the
    wall beyond the crossings' span is cut off (``side`` -1: the strip is left of the span,
    +1: right): the jamb nearest the span inside it, else the span's end.

    The crossings stop short of a jamb where an open leaf hinged on it hides the wedge next
    to it from the station; the jamb itself was seen into (its reveal or frame: points behind
    the surface at one s, over the opening's height), a shadow's wall behind an occluder is
    not (synth.wild 709: the door's hinge jamb 0.15 m beyond the crossings, 18 points at
    5.5 cm depth over its height).  A jamb is a pixel column of the strip whose reveal points
    (within the wall's thickness behind the surface) hold TRIM_JAMB_COVER of the height's
    segments (the support's segment length); the side is their median s.
    """
    a, b = strip
    P, g, tol = img.ev.parts, img.ev.grid.g, img.ev.fit.tol
    end = b if side < 0 else a
    t0, t1 = t
    _, _, RS, RT, _ = P.strip(a, b, t0, t1, tol, float(p.max_wall_thickness))
    if not len(RS):
        return end
    seg = img.seg_px * g
    nt = max(1, int(round((t1 - t0) / seg)))
    col = np.floor((RS - a) / g).astype(np.int64)
    row = np.clip(((RT - t0) / seg).astype(np.int64), 0, nt - 1)
    cols = np.unique(col)
    jambs = [k for k in cols if len(np.unique(row[col == k])) >= TRIM_JAMB_COVER * nt]
    if not jambs:
        return end
    k = max(jambs) if side < 0 else min(jambs)  # (nearest the span)
    return float(np.median(RS[col == k]))


def filled_share(img: WallImage, rect: tuple, p, depth: float | None = None, inset: float = 0.0) -> float:
    """How densely a hole ``rect`` (s0, s1, t0, t1; m) is sampled by points just behind the wall
    surface (within ``reveal_depth``, or ``depth``): the share of its pixels (``inset`` m in from
    its sides) that hold one, over the share of the pixels around it (two spacings, inside the
    outline) that hold a wall-surface point."""
    G, P, gr = img.ev.plane, img.ev.parts, img.ev.grid
    g = gr.g
    H, W = img.inv.shape
    s0, s1, t0, t1 = rect
    X0, X1 = (int(np.clip(np.floor((v - G.smin) / g + 0.5), 0, W)) for v in (s0, s1))
    Y0, Y1 = (int(np.clip(np.floor((v - G.tmin) / g + 0.5), 0, H)) for v in (t0, t1))
    if X1 <= X0 or Y1 <= Y0:
        return 0.0
    rp = max(2, int(np.ceil(2.0 * gr.spacing / g)))
    a0, a1, b0, b1 = max(X0 - rp, 0), min(X1 + rp, W), max(Y0 - rp, 0), min(Y1 + rp, H)

    def pixels(S, T):
        c = np.floor((S - G.smin) / g).astype(np.intp) - a0
        r = np.floor((T - G.tmin) / g).astype(np.intp) - b0
        out = np.zeros((b1 - b0, a1 - a0), dtype=bool)
        ok = (c >= 0) & (c < a1 - a0) & (r >= 0) & (r < b1 - b0)
        out[r[ok], c[ok]] = True
        return out

    box = (G.smin + a0 * g, G.smin + a1 * g, G.tmin + b0 * g, G.tmin + b1 * g)
    DS, DT, DR = P.deep.query(*box)
    near = DR > -float(p.reveal_depth if depth is None else depth)
    behind = pixels(DS[near], DT[near])
    surf = pixels(*P.surf.query(*box))
    hole = np.zeros_like(behind)
    hole[Y0 - b0:Y1 - b0, X0 - a0:X1 - a0] = True
    ring = img.inside[b0:b1, a0:a1] & ~hole
    wall = float(surf[ring].mean()) if ring.any() else 0.0
    k = int(round(inset / g))
    core = np.zeros_like(hole)
    core[Y0 - b0 + k:Y1 - b0 - k, X0 - a0 + k:X1 - a0 - k] = True
    if not core.any():
        return 0.0
    return float(behind[core].mean()) / wall if wall > 0 else 0.0


def floor_through(P, s: tuple, floor_t: float, g: float, sigma: float, thick: float) -> bool:
    """Whether the floor runs on into the wall under a hole: points behind the surface
    (within ``thick``) at the floor's height, within SILL_CLEAR (>= 4 sigma), over
    SILL_COVER of the hole's width ``s``."""
    clear = max(SILL_CLEAR, 4.0 * sigma)
    lo, hi, nb = width_bins(s, g)
    DS, _, DR = P.deep.query(lo, hi, floor_t - clear, floor_t + clear)
    return width_cover(DS[DR > -thick], lo, hi, nb) >= SILL_COVER


def width_bins(s: tuple, g: float) -> tuple:
    """``(lo, hi, n)``: the inner part of a hole's width ``s`` (2 pixels in from each side,
    unless that leaves less than two bins) and its number of bins of max(2 g, 3 cm)."""
    h = max(2.0 * g, 0.03)
    lo, hi = s[0] + 2.0 * g, s[1] - 2.0 * g
    if hi - lo < 2 * h:
        lo, hi = s[0], s[1]
    return lo, hi, max(int((hi - lo) / h), 1)


def width_cover(a: np.ndarray, lo: float, hi: float, nb: int) -> float:
    """Share of the ``nb`` bins between ``lo`` and ``hi`` holding at least two of ``a``."""
    if hi <= lo:
        return 0.0
    k = np.clip(((a - lo) / (hi - lo) * nb).astype(np.int64), 0, nb - 1)
    return float(np.mean(np.bincount(k, minlength=nb) >= 2))


def column_core(sub: np.ndarray, x0: int, y0: int):
    """The core rectangle of a component mask ``sub`` (its box at column ``x0``, row ``y0``):
    the columns above half the peak of the column histogram, then the rows within them
    that are more than half empty; ``(X0, X1, Y0, Y1)`` pixels, or None."""
    colh = sub.sum(axis=0)
    cols = np.flatnonzero(colh > 0.5 * colh.max())
    ca, cb = int(cols.min()), int(cols.max()) + 1
    rowh2 = sub[:, ca:cb].sum(axis=1)
    rws = np.flatnonzero(rowh2 > 0.5 * (cb - ca))
    if len(rws) == 0:
        return None
    ra, rb = int(rws.min()), int(rws.max()) + 1
    return x0 + ca, x0 + cb, y0 + ra, y0 + rb


def refine_rect(img: WallImage, core: tuple, floors: list, p) -> tuple:
    """``(kind, (s0, s1, t0, t1))``: the sides of a hole re-estimated on the original points
    (wall frame, m); a door's bottom is the floor it reaches."""
    G, P, g = img.ev.plane, img.ev.parts, img.ev.grid.g
    tol, sigma = img.ev.fit.tol, img.ev.fit.sigma
    thick = float(p.max_wall_thickness)
    how = p.sides
    X0, X1, Y0, Y1 = core
    s0c, s1c = G.smin + X0 * g, G.smin + X1 * g
    t0c, t1c = G.tmin + Y0 * g, G.tmin + Y1 * g

    # each side is refined on the original points of a strip around it (every
    # selection of the refinement lies within 4 pixels across and inside the side's
    # extent along it); reveal candidates: the jambs, sill and lintel of a hole cut
    # through a thick wall are planes across the wall (behind the surface,
    # -thick < dr < -tol); their points fix a side exactly, whatever the density
    def across_s(a_c):
        return P.strip(a_c - 4.5 * g, a_c + 4.5 * g, t0c - g, t1c + g, tol, thick)

    def across_t(a_c, b0, b1):
        S_, T_, RS_, RT_, RD_ = P.strip(b0 - g, b1 + g, a_c - 4.5 * g, a_c + 4.5 * g, tol, thick)
        return T_, S_, RT_, RS_, RD_

    a_, b_, ra, rb, rd = across_s(s0c)
    s0 = locate_side(a_, b_, ra, rb, s0c, t0c, t1c, g, sigma, -1, how, columns=True, rd=rd)
    a_, b_, ra, rb, rd = across_s(s1c)
    s1 = locate_side(a_, b_, ra, rb, s1c, t0c, t1c, g, sigma, +1, how, columns=True, rd=rd)
    a_, b_, ra, rb, rd = across_t(t1c, s0, s1)
    t1 = locate_side(a_, b_, ra, rb, t1c, s0, s1, g, sigma, +1, how, rd=rd)
    floor_t = floor_below(floors, G.o[2], t0c, G.rects, 0.5 * (s0 + s1), img.door_tol)
    a_, b_, ra, rb, rd = across_t(t0c, s0, s1)
    t0 = locate_side(a_, b_, ra, rb, t0c, s0, s1, g, sigma, -1, how, rd=rd)
    if floor_t is not None and not has_sill(P, (s0, s1), floor_t, t0, g, sigma):
        return "door", (s0, s1, floor_t, t1)
    return "window", (s0, s1, t0, t1)


def has_sill(P, s: tuple, floor_t: float, t0: float, g: float, sigma: float) -> bool:
    """Whether a hole whose bottom lies within ``door_floor_tol`` of a floor is a window:
    its refined bottom ``t0`` stands ``SILL_MIN`` above the floor, and the wall surface runs
    on below it (between the floor and ``t0``, over ``SILL_COVER`` of its width).  A door's
    floor runs through the wall: below its bottom there is no wall surface, only the
    floor's line at the wall foot (within ``SILL_CLEAR`` of the floor), and its bottom plane
    is the floor; a window with a low sill (Duplex: 8 cm, below a 5 cm pixel's door
    tolerance) has its wall there.  (A sill hidden by a shadow at the wall's foot is not
    seen: such a hole is called a door.)"""
    clear = max(SILL_CLEAR, 4.0 * sigma)
    if t0 - floor_t < max(SILL_MIN, 2 * clear):
        return False
    lo, hi, nb = width_bins(s, g)
    S, _ = P.surf.query(lo, hi, floor_t + clear, t0 - 0.5 * clear)
    return width_cover(S, lo, hi, nb) >= SILL_COVER


def outline_reason(img: WallImage, hit: np.ndarray, box: tuple, p) -> str | None:
    """Why a component within the margin of the side / top outline is no hole of this
    wall, or None when every side near the outline is bounded by this wall's points
    (:mod:`.outline`: a window 5 cm from a corner is enclosed, a gap at the face's end
    is not)."""
    sides, notch = side_hits(hit, box, img.mrg)
    if notch:
        return "touches the wall outline (not enclosed by this wall)"
    for side in sides:
        cover = side_bounded(img, box, side, img.ev.fit.tol, float(p.max_wall_thickness))
        if cover < BOUNDED_SIDE_COVER:
            return f"touches the wall outline (not enclosed by this wall: {side} strip {cover:.2f} covered)"
    return None
