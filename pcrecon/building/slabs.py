"""Floor and roof slabs of a building from its storeys' rooms and walls (issue 18).

The slab between storey k-1 and k spans from the lower storey's ceiling (the
highest ceiling of its rooms below the upper floor: lower ceilings are soffits,
a stair space reaching the upper storey is left out) to the upper storey's
floor; both faces were scanned, so its thickness is measured
(``thickness_from_scan``).  The lowest floor and the roof have one face only:
they get the default thicknesses below and a note.  A slab's footprint is the
union of its storey's room footprints and wall bodies (the outer outline of the
storey).

Thresholds (name: default, reason) in :data:`SLAB_PARAMS`.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pcrecon.building.model import Slab, polygon_area

SLAB_PARAMS: dict = {
    "floor_slab": (0.30, "thickness of the lowest floor slab, whose underside is not scanned, m (a ground "
                         "slab on insulation: 0.25-0.35 m)"),
    "roof_slab": (0.30, "thickness of the roof / top ceiling slab, whose upper face is not scanned, m"),
    "close_gap": (0.02, "plan gaps narrower than this between rooms and walls are closed in a slab "
                        "outline, m (face positions are found to a few mm)"),
}


def wall_body(wall) -> np.ndarray:
    """(4, 2) plan rectangle of a wall body: its axis +- thickness / 2, counter-clockwise.

    ``wall``: anything with ``axis`` ((2, 2) plan end points) and ``thickness`` (metres): a found
    :class:`~pcrecon.building.model.Wall` or a truth wall.
    """
    a = np.asarray(wall.axis, dtype=np.float64)
    d = a[1] - a[0]
    d = d / np.linalg.norm(d)
    n = np.array([-d[1], d[0]]) * (0.5 * wall.thickness)
    return np.array([a[0] - n, a[1] - n, a[1] + n, a[0] + n])


def storey_outline(rooms: Sequence, walls: Sequence, close_gap: float) -> tuple[np.ndarray, int]:
    """(outer outline (k, 2) ccw of the rooms' footprints and walls' bodies, number of parts it had)."""
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    polys = [Polygon(np.asarray(r.footprint)[:, :2]) for r in rooms if len(r.footprint) >= 3]
    polys += [Polygon(wall_body(w)) for w in walls]
    u = unary_union([q.buffer(0) for q in polys]).buffer(0.5 * close_gap, join_style=2).buffer(
        -0.5 * close_gap, join_style=2)
    parts = [u] if u.geom_type == "Polygon" else sorted(u.geoms, key=lambda g: -g.area)
    outer = parts[0].simplify(1e-3)
    ring = np.asarray(outer.exterior.coords)[:-1]
    if polygon_area(ring) < 0:
        ring = ring[::-1]
    return ring, len(parts)


def sloped(model) -> bool:
    """A room model under sloped ceilings (:mod:`pcrecon.manhattan.sloped_model`)."""
    return model is not None and bool((model.stats or {}).get("slopes"))


def _top_ceiling(rooms: Sequence, below: float) -> float | None:
    """Highest ceiling of the reconstructed rooms that is below ``below`` (None: none seen)."""
    cs = [r.ceiling for r in rooms if r.model is not None and r.ceiling < below]
    return max(cs) if cs else None


def floor_slabs(rooms: Sequence, storeys: Sequence, walls: Sequence, p: dict) -> tuple[tuple, list]:
    """(slabs, notes): one floor slab per storey and a roof slab above the top storey."""
    sts = sorted(storeys, key=lambda s: s.index)
    slabs, notes = [], []
    for k, st in enumerate(sts):
        rs = [r for r in rooms if r.storey == st.index]
        if not rs:
            continue
        fp, parts = storey_outline(rs, [w for w in walls if w.storey == st.index], p["close_gap"])
        if parts > 1:
            notes.append(f"storey {st.name}: rooms and walls form {parts} separate parts; "
                         "its slabs follow the largest")
        top = float(st.elevation)
        bottom = _top_ceiling([r for r in rooms if r.storey == sts[k - 1].index], top) if k else None
        seen = bottom is not None and any(r.model is not None for r in rs)
        if not seen:
            bottom = top - p["floor_slab"]
            notes.append(f"storey {st.name}: floor slab {p['floor_slab']:.2f} m thick is the default "
                         "(its underside was not scanned)")
        slabs.append(Slab(id=len(slabs), storey=st.index, kind="floor", footprint=fp, bottom=float(bottom),
                          top=top, thickness_from_scan=bool(seen)))
        if k == len(sts) - 1 and all(sloped(r.model) for r in rs):
            # under a pitched roof: the roof is its slopes (the IFC writer's slab per slope), not a flat top
            notes.append(f"storey {st.name}: the roof is its rooms' sloped ceilings, a slab per slope "
                         f"{p['roof_slab']:.2f} m thick by default (its upper face was not scanned)")
        elif k == len(sts) - 1:
            # (over the box rooms: a sloped room's ridge is not the flat roof's underside)
            c = _top_ceiling([r for r in rs if not sloped(r.model)], np.inf)
            c = float(max(r.ceiling for r in rs)) if c is None else c
            slabs.append(Slab(id=len(slabs), storey=st.index, kind="roof", footprint=fp, bottom=c,
                              top=c + p["roof_slab"], thickness_from_scan=False))
            notes.append(f"storey {st.name}: roof slab {p['roof_slab']:.2f} m thick is the default "
                         "(its upper face was not scanned)")
    return tuple(slabs), notes
