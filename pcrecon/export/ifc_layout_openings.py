"""Openings of the IFC layout (:func:`pcrecon.export.ifc_layout.plan_layout`): each door and window
goes to every coplanar wall it overlaps and is filled in the wall of its own face; one in a
curved wall goes to the arc wall its facet was merged into."""

from __future__ import annotations

import numpy as np

from pcrecon.errors import IfcError
from pcrecon.export.ifc_plans import OpeningPlan


def _arc_plan(k: int, o, walls, contained_in) -> OpeningPlan:
    """The plan of opening ``k`` in a curved wall (:func:`pcrecon.export.ifc_arc_openings.arc_cut`)."""
    from pcrecon.export.ifc_arc_openings import arc_cut

    fid = (contained_in or {}).get(o.wall_id, o.wall_id)
    wp = next((w for w in walls if w.face_id == fid and w.arc is not None), None)
    got = None if wp is None else arc_cut(wp, o.corners, ARC_VOID_MARGIN)
    if got is None:
        raise IfcError(f"{o.kind} {k} is on curved-wall face {o.wall_id}, but no curved wall holds it on its circle")
    return OpeningPlan(k, o.kind, fid, (got[0],), got[1])


#: the void of an opening in a curved wall reaches this far beyond the wall's faces (metres):
#: the writer's default ``opening_margin`` (no face of the cut coplanar with one of the wall)
ARC_VOID_MARGIN = 0.05


def _plan_openings(model, frames, walls, plane_tol: float = 0.01, contained_in=None) -> tuple:
    """Assign each opening to the coplanar walls it overlaps (see :class:`OpeningPlan`)."""
    out = []
    # (an opening in a curved wall has its corners on the circle, not on one facet's plane: it
    # goes to the arc wall its facet was merged into, pcrecon.export.ifc_arc_openings)
    on_arc = {i for a in ((model.stats or {}).get("anyangle") or {}).get("curved_walls") or [] for i in a["faces"]}
    for k, o in enumerate(model.openings):
        if o.wall_id in on_arc:
            out.append(_arc_plan(k, o, walls, contained_in))
            continue
        if o.kind not in ("door", "window"):
            raise IfcError(f"opening {k}: kind must be 'door' or 'window', got {o.kind!r}")
        c = np.asarray(o.corners, float)
        if c.shape != (4, 3) or not np.all(np.isfinite(c)):
            raise IfcError(f"opening {k}: corners must be (4, 3) finite numbers, got shape {c.shape}")
        if o.wall_id not in frames:
            raise IfcError(f"{o.kind} {k} is on wall face {o.wall_id}, which is not in model.wall_faces; "
                           "the reconstruction result is inconsistent")
        start, xdir, ydir, *_ = frames[o.wall_id]
        off_plane = float(np.abs((c - start) @ ydir).max())
        if off_plane > plane_tol:
            raise IfcError(f"{o.kind} {k} is not a rectangle inside wall face {o.wall_id}: its corners are up "
                           f"to {off_plane:.3f} m off the face's plane (tolerance {plane_tol} m)")
        cuts = []
        for wp in walls:
            if float(wp.ydir @ ydir) < 0.999 or abs(float((wp.origin - start) @ ydir)) > plane_tol:
                continue
            uvw = wp.to_wall(c)
            u0, u1 = float(uvw[:, 0].min()), float(uvw[:, 0].max())
            z0, z1 = float(uvw[:, 2].min()), float(uvw[:, 2].max())
            area = max(0.0, min(u1, wp.length) - max(u0, 0.0)) * max(0.0, min(z1, wp.height) - max(z0, 0.0))
            if area > 1e-6:
                cuts.append((wp.face_id, u0, u1, z0, z1, area))
        total = sum(cu[5] for cu in cuts)
        w, h = o.width, o.height
        if w < 1e-3 or h < 1e-3 or total < 0.5 * w * h:
            raise IfcError(
                f"{o.kind} {k} on wall face {o.wall_id} is not a rectangle inside that face: only "
                f"{total:.3f} of its {w * h:.3f} m^2 lie on walls in that plane")
        cuts.sort(key=lambda cu: (cu[0] != o.wall_id, -cu[5], cu[0]))
        out.append(OpeningPlan(k, o.kind, cuts[0][0], tuple(cuts)))
    return tuple(out)
