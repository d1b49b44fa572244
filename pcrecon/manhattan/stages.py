"""Stages of :func:`pcrecon.manhattan.reconstruct.reconstruct` added for scans made by others (issue 17).

* :func:`levels_of`: horizontal planes and the floor / ceiling of the scanner stations;
* :func:`support_pass`: an outline's boundary lines checked against the points of their
  faces, the unsupported ones dropped (:mod:`pcrecon.manhattan.support`);
* :func:`opening_stats`: kind, size and reveal depth of every opening.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import ReconstructionError
from pcrecon.manhattan import boundary as bnd
from pcrecon.manhattan.params import THRESHOLDS as T
from pcrecon.manhattan.projection import PLANES

#: largest sample the support of the faces is measured on (10 cm cells need no more)
SAMPLE_SUPPORT = 100_000

#: cell of the "anything seen" plan image that decides which cells of the
#: supported-wall arrangement are inside: coarse enough that the sparse floor
#: and ceiling at a far end, seen at grazing incidence, fill it
SEEN_CELL = 0.3


def seen(counts: np.ndarray, g: float) -> np.ndarray:
    # plan pixels whose coarse cell holds any point (full resolution, bool)
    k = max(1, int(round(SEEN_CELL / g)))
    h, w = counts.shape
    H, W = -(-h // k), -(-w // k)
    padded = np.zeros((H * k, W * k), dtype=np.int64)
    padded[:h, :w] = counts
    any_ = padded.reshape(H, k, W, k).sum(axis=(1, 3)) > 0
    return np.repeat(np.repeat(any_, k, axis=0), k, axis=1)[:h, :w]


def support_pass(name, img, origin, g, boundary, lines, L, lo, hi, sigma, p, pts2, open_sides=(),
                 inside_img=None, stations=None):
    """Drop the boundary lines no face evidence supports and rebuild the outline
    (:mod:`pcrecon.manhattan.support`) on the supported lines and the extent's
    bounding planes (walls not on an open side, the stations' floor and ceiling);
    ``inside_img`` decides which cells are inside (default ``img``).
    Returns (image, boundary, lines, number dropped)."""
    from pcrecon.manhattan.support import SUPPORT_MIN_COVER, line_support, regularised_image

    a, b, _ = PLANES[name]
    walls = tuple(tuple(v for v, side in ((lo[ax], "min"), (hi[ax], "max")) if f"{'xyz'[ax]}{side}" not in open_sides)
                  for ax in (a, b))

    band = max(3 * sigma, 0.02)
    # 10 cm cells need no 400 k points: every k-th of the line sample (~100 k)
    Ls = L[::max(1, len(L) // SAMPLE_SUPPORT)]
    cover = line_support(Ls, PLANES[name], lines, lo, hi, band)
    keep = cover >= SUPPORT_MIN_COVER  # (NaN: undecided, not kept)
    if stations is not None:
        # a face no station could see (something stands in front of it) is not
        # refuted by its lack of points
        from pcrecon.manhattan.support import face_centres, hidden

        ctr = face_centres(PLANES[name], lines, lo, hi)
        for k in np.flatnonzero((cover < SUPPORT_MIN_COVER) & ~np.isnan(cover)):
            keep[k] = hidden(Ls, stations, ctr[k])
    if (keep | np.isnan(cover)).all():
        return img, boundary, lines, 0  # every decidable line is a face: the outline stays
    new = regularised_image(img, origin, g, lines, keep, walls, inside_img)
    if new is None:
        return img, boundary, lines, 0
    boundary2, lines2 = bnd.model_boundary(new, origin, g, pts2, p[f"dp_{name.lower()}"], sigma, p["snap"],
                                           min_depth=p["min_element"] * 0.99,
                                           max_turn=np.deg2rad(p["merge_angle"]), surface=surface_search(name))
    return new, boundary2, lines2, max(0, len(lines) - len(lines2))


def surface_search(name: str) -> tuple:
    """The wall-surface search of a plane's boundary lines (``bnd.model_boundary``'s ``surface``):
    on the plan only, where every line is a wall.  (A side view's wall line may be a shadow's
    slope above a wardrobe, whose front is a plane in front of it; the plan's faces bound the
    room's solid where the side views reach farther.)"""
    return (T.surface_depth, T.surface_ratio, False) if name == "XY" else (0.0, np.inf, False)


#: m, a face farther than this from its measured wall surface is not on it: the reveal depth
#: is measured from the surface (Duplex window walls put 22-29 cm inside the wall; a face
#: within 2 cm is the surface, as the reveals' 1 cm bins were set on)
SURFACE_SHIFT_MIN = 0.02


def opening_stats(openings, faces, cols, p, surfaces: dict | None = None) -> list:
    """Per opening: kind, wall, width and height (m) and reveal depth (m, None if unseen).

    ``surfaces``: {face id: offset (m, + into the room) of the measured wall surface from
    the face} (the opening stage's ``surface_offset``): a reveal runs from the surface.
    """
    from pcrecon.manhattan.reveals import reveal_depths

    normal = {f.id: np.asarray(f.normal, dtype=np.float64) for f in faces}
    gap = max(0.03, 2 * p["spacing_far"])
    known = [o for o in openings if o.wall_id in normal]

    def on_surface(o):
        c = np.asarray(o.corners, dtype=np.float64)
        d0 = float((surfaces or {}).get(o.wall_id, 0.0))
        if abs(d0) <= SURFACE_SHIFT_MIN:
            return c
        n = normal[o.wall_id].copy()
        n[2] = 0.0
        return c + d0 * n / np.linalg.norm(n)

    depths = dict(zip(map(id, known), reveal_depths(cols, [(on_surface(o), normal[o.wall_id]) for o in known], gap)))
    out = []
    for o in openings:
        c = np.asarray(o.corners, dtype=np.float64)
        depth = depths.get(id(o))
        out.append({"kind": o.kind, "wall_id": int(o.wall_id), "width": round(float(np.linalg.norm(c[1] - c[0])), 4),
                    "height": round(float(c[:, 2].max() - c[:, 2].min()), 4),
                    "reveal_depth": None if depth is None else round(depth, 3)})
    return out


def levels_of(S: np.ndarray, p: dict, stations) -> tuple[list, object]:
    """Horizontal dominant planes of the sample and the levels of the stations.

    Returns ``(horizontal planes, StationLevels or None)``; None when the stations'
    floor and ceiling cannot be decided (the extent then follows the scan's
    planes alone, and the model's notes say so).
    """
    from pcrecon.manhattan.extent import dominant_planes
    from pcrecon.manhattan.stations import station_levels

    horizontal = dominant_planes(S, 2, p["plane_bin"], min_coverage=p["min_wall_area"], cell=0.1)
    band = max(2 * p["plane_bin"], 0.01)
    lv = station_levels(S, horizontal, band, stations)
    if not lv.estimated:
        bad = np.flatnonzero(~np.isfinite(lv.ceilings))
        if bad.size == len(lv.ceilings):
            raise ReconstructionError("no ceiling plane above the scanner station(s) "
                                      f"{np.round(lv.stations[bad], 2).tolist()}: a scan without a ceiling "
                                      "cannot be modelled as a closed room")
    else:
        _refuse_no_height(S, horizontal, lv)
    if not np.isfinite(lv.floors).any() or not np.isfinite(lv.ceilings).any():
        return horizontal, None
    return horizontal, lv


def _refuse_no_height(S: np.ndarray, horizontal: list, lv) -> None:
    # estimated stations whose columns hold no two planes a storey apart, and (almost) nothing
    # seen above the highest plane: there is no ceiling over a floor (a roof or a terrace under
    # the open sky, its parapets' tops the "ceiling"); with points above, something else is
    # wrong (a vault, a sloped or unlevelled scan) and the later stages name it
    from pcrecon.manhattan.stations import ESTIMATED_MIN_HEIGHT

    gap = lv.ceilings - lv.floors
    ok = np.isfinite(gap)
    if not ok.any() or np.any(gap[ok] >= ESTIMATED_MIN_HEIGHT) or not horizontal:
        return
    top = max(pl.position for pl in horizontal)
    above = float(np.mean(S[:, 2] > top + OPEN_SKY_CLEARANCE))
    if above > OPEN_SKY_SHARE:
        return
    z = sorted(round(pl.position, 2) for pl in horizontal)
    raise ReconstructionError(
        f"no ceiling over a floor: the horizontal planes of the scan ({z} m) are at most {float(gap[ok].max()):.2f} m "
        f"apart where the stations stand (a room needs {ESTIMATED_MIN_HEIGHT:.1f} m or more), and {above:.1%} of the "
        f"points lie more than {OPEN_SKY_CLEARANCE:.1f} m above the highest: nothing was seen above the scanner (open "
        "sky: a roof or a terrace), so the scan cannot be modelled as a closed room")


#: open sky over estimated stations: at most this share of the points lies higher than
#: OPEN_SKY_CLEARANCE (m) above the highest horizontal plane (a roof's parapets, a chimney:
#: a fraction of a per cent; a room's ceiling, vault or pitched roof: a large share)
OPEN_SKY_SHARE = 0.005
OPEN_SKY_CLEARANCE = 0.5
