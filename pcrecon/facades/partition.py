"""Regions of Influence (RoIs) from building footprints (seed 004, section 4.1).

Pipeline (paper Figure 2):

1. footprints that overlap or touch are merged into *groups* (they share walls; the
   paper's RoIs also hold "one or a few adjacent buildings");
2. constrained Delaunay triangulation (CDT) of the domain with the groups as holes
   (``shapely.constrained_delaunay_triangles``), after densifying every ring so that
   the triangulation, hence its dual, follows the free space closely;
3. dual graph: each triangle's centroid joined to the midpoints of its interior
   edges (footprint edges are ignored; domain-boundary edges get a dual edge too so
   that the domain border does not chain all buildings into one region);
4. second constrained triangulation: every CDT triangle is split along its dual edges
   into six sub-triangles ``(centroid, corner, edge midpoint)`` -- a triangulation of the
   domain that has every dual edge as a constraint edge;
5. BFS region growing over sub-triangles, never crossing a dual edge
   (:func:`pcrecon.geometry.graphs.components`).  Each maximal region holds the
   sub-triangles around the vertices of one footprint group: a Voronoi-like cell of
   the group (the dual graph approximates the medial axis).  Cells of vertices on the
   domain border are split: each of their sub-triangles joins the nearest footprint group;
6. RoI polygon = union of its sub-triangles and its footprints.

Points are assigned with :func:`pcrecon.geometry.polygons.points_in_polygon` (shapely,
holes supported, boundary points inside).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.facades.footprints import FootprintSet
from pcrecon.geometry.graphs import components
from pcrecon.geometry.polygons import points_in_polygon


@dataclass(frozen=True)
class Regions:
    """The subdivision of the domain into Regions of Influence.

    Attributes
    ----------
    polygons : tuple of shapely.Polygon or MultiPolygon
        One RoI each (XY metres, same frame as the footprints given), may have holes;
        a RoI can be in several parts where the dual graph cuts a narrow passage.
    buildings : tuple of tuple of int
        Footprint indices (``Footprint.index``) inside each RoI.
    domain : shapely.Polygon
        The area subdivided.
    triangles : (m, 3, 2) float64
        First CDT (for plots).
    dual_segments : (k, 2, 2) float64
        Dual graph edges, centroid -> edge midpoint.
    sub_triangles : (6m, 3, 2) float64
        Second triangulation.
    sub_region : (6m,) int64
        RoI id of each sub-triangle.
    problems : tuple of str
        Footprints dropped or clipped while building the partition.
    """

    polygons: tuple
    buildings: tuple
    domain: object
    triangles: np.ndarray
    dual_segments: np.ndarray
    sub_triangles: np.ndarray
    sub_region: np.ndarray
    problems: tuple = ()

    def __len__(self) -> int:
        return len(self.polygons)


def default_domain(footprints: FootprintSet | None, xy: np.ndarray | None = None,
                   pad: float = 5.0, kind: str = "bbox"):
    """Domain polygon: bounding box (or convex hull) of footprints and points, padded.

    The paper uses the hull or box of the footprints; the points are included too so
    that every point of the cloud falls in some RoI.
    """
    import shapely
    from shapely.geometry import MultiPoint, box

    pts = []
    if footprints is not None and len(footprints):
        pts.append(shapely.get_coordinates(shapely.GeometryCollection(footprints.polygons())))
    if xy is not None and len(xy):
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        pts.append(np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]]))
    if not pts:
        raise InvalidParameter("a domain needs footprints or points; got neither")
    allp = np.vstack(pts)
    if kind == "hull":
        return MultiPoint(allp).convex_hull.buffer(pad, join_style="mitre")
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    return box(lo[0] - pad, lo[1] - pad, hi[0] + pad, hi[1] + pad)


def _groups(footprints: FootprintSet, domain, merge_distance: float):
    """Union footprints that overlap / touch / are closer than ``merge_distance``."""
    import shapely

    polys = footprints.polygons()
    problems = []
    inner = domain.buffer(-0.05)
    keep = []
    for i, p in enumerate(polys):
        if not p.intersects(inner):
            problems.append(f"footprint {footprints.footprints[i].name} lies outside the domain, ignored")
            continue
        keep.append(i)
    if not keep:
        return [], [], problems
    kp = [polys[i] for i in keep]
    tree = shapely.STRtree(kp)
    a, b = tree.query(kp, predicate="dwithin", distance=max(merge_distance, 1e-6))
    n = len(kp)
    ncomp, lab = components(n, a, b)
    groups, members = [], []
    for c in range(ncomp):
        idx = np.flatnonzero(lab == c)
        u = shapely.union_all([kp[i].buffer(merge_distance / 2 + 1e-6, join_style="mitre")
                               for i in idx]) if len(idx) > 1 or merge_distance > 0 else kp[idx[0]]
        u = u.intersection(inner)
        if u.geom_type == "MultiPolygon":
            u = max(u.geoms, key=lambda q: q.area)
        if u.is_empty or u.geom_type != "Polygon":
            continue
        groups.append(shapely.geometry.Polygon(u.exterior.coords))
        members.append(tuple(footprints.footprints[keep[i]].index for i in idx))
    # Groups may still touch after buffering; fuse such pairs once more.
    return groups, members, problems


def compute_regions(footprints: FootprintSet | None, domain=None, xy: np.ndarray | None = None,
                    segment: float = 2.0, merge_distance: float = 0.0) -> Regions:
    """Build the Regions of Influence.

    Parameters
    ----------
    footprints : FootprintSet or None
        None or empty -> one RoI covering the domain.
    domain : shapely.Polygon, optional
        Area boundary; default :func:`default_domain` of footprints and ``xy``.
    xy : (n, 2) float64, optional
        Point XY, only used for the default domain.
    segment : float
        Rings are densified to edges of at most this length (m) before the CDT.
    merge_distance : float
        Footprints closer than this (m) share one RoI (the paper's suggestion against
        footprint displacement in dense blocks).
    """
    import shapely
    from shapely.geometry import Polygon

    if segment <= 0:
        raise InvalidParameter(f"segment length must be > 0 m, got {segment}")
    if domain is None:
        domain = default_domain(footprints, xy)
    if not domain.is_valid:
        domain = shapely.make_valid(domain)
        if domain.geom_type == "MultiPolygon":
            domain = max(domain.geoms, key=lambda q: q.area)
    domain = Polygon(domain.exterior.coords)
    empty3 = np.zeros((0, 3, 2))
    if footprints is None or len(footprints) == 0:
        return Regions((domain,), ((),), domain, empty3, np.zeros((0, 2, 2)), empty3,
                       np.zeros(0, np.int64), ())
    groups, members, problems = _groups(footprints, domain, merge_distance)
    if not groups:
        return Regions((domain,), ((),), domain, empty3, np.zeros((0, 2, 2)), empty3,
                       np.zeros(0, np.int64), tuple(problems))

    T, holes = _free_space_triangles(domain, groups, segment)
    vid, owner, einv, has_dual = _topology(T, holes)
    C = T.mean(axis=1)  # (m, 2)
    M = 0.5 * (T + np.roll(T, -1, axis=1))  # midpoint of edge k
    dual = np.stack([np.repeat(C[:, None], 3, 1), M], axis=2)[has_dual]
    S, comp, ncomp = _sub_triangles(T, C, M, vid, einv, has_dual)
    # Owner group of each component = owner of the corner vertex of its sub-triangles.
    corner_v = np.repeat(vid, 2, axis=1).reshape(-1)
    comp_owner = np.full(ncomp, -1, np.int64)
    ov = owner[corner_v]
    np.maximum.at(comp_owner, comp, ov)
    sub_region_group = comp_owner[comp]
    polys, blds, sub_region = _region_polygons(S, sub_region_group, groups, members)
    return Regions(tuple(polys), tuple(blds), domain, T, dual, S, sub_region, tuple(problems))


def _free_space_triangles(domain, groups: list, segment: float) -> tuple:
    """``(T (m, 3, 2), holes)``: constrained Delaunay triangles of the domain less the footprint
    groups (rings densified to ``segment``), and the densified groups."""
    import shapely
    from shapely.geometry import Polygon

    dom_d = shapely.segmentize(domain, segment)
    holes = [shapely.segmentize(g, segment) for g in groups]
    free = Polygon(dom_d.exterior.coords, [h.exterior.coords for h in holes])
    if not free.is_valid:
        # Holes touching each other after densification: let GEOS fix, keep polygons.
        free = shapely.make_valid(free)
        if free.geom_type != "Polygon":
            free = max([q for q in getattr(free, "geoms", [free]) if q.geom_type == "Polygon"],
                       key=lambda q: q.area)
    tris = shapely.constrained_delaunay_triangles(free)
    T = np.array([np.asarray(t.exterior.coords)[:3] for t in tris.geoms], dtype=np.float64)
    return T, holes


def _topology(T: np.ndarray, holes: list) -> tuple:
    """``(vid (m, 3), owner (v,), einv (m, 3), has_dual (m, 3))``: vertex ids, their owner
    (hole group, -1 for the domain border), each edge's id, and which edges get a dual edge
    (all but the footprint edges)."""
    m = len(T)
    # Vertex ids and their owner (hole group or -1 for the domain border).
    flat = T.reshape(-1, 2)
    key = np.round(flat, 6)
    uniq, vid = np.unique(key, axis=0, return_inverse=True)
    vid = vid.reshape(m, 3)
    owner = np.full(len(uniq), -1, np.int64)
    for gi, h in enumerate(holes):
        hc = np.round(np.asarray(h.exterior.coords), 6)
        # Map ring coordinates onto vertex ids through a structured view (exact match).
        hv = _lookup(uniq, hc)
        owner[hv[hv >= 0]] = gi
    # Edges and their multiplicity.
    e0 = vid
    e1 = np.roll(vid, -1, axis=1)  # edge k joins corner k -> k+1
    ekey = np.sort(np.stack([e0, e1], -1).reshape(-1, 2), axis=1)
    _, einv, ecount = np.unique(ekey, axis=0, return_inverse=True, return_counts=True)
    einv = einv.reshape(m, 3)
    boundary = ecount[einv] == 1  # (m, 3)
    ow0, ow1 = owner[e0], owner[e1]
    footprint_edge = boundary & (ow0 >= 0) & (ow0 == ow1)
    has_dual = ~footprint_edge  # interior and domain-border edges get a dual edge
    return vid, owner, einv, has_dual


def _sub_triangles(T, C, M, vid, einv, has_dual) -> tuple:
    """``(S (6m, 3, 2), comp (6m,), ncomp)``: the six sub-triangles of every triangle and
    their components when joined across everything but the dual edges."""
    m = len(T)
    # Sub-triangles: s = 6t + 2k + j; j=0 -> (C, corner k, mid of edge k),
    # j=1 -> (C, corner k, mid of edge k-1).
    S = np.empty((m, 3, 2, 3, 2))
    for k in range(3):
        S[:, k, 0] = np.stack([C, T[:, k], M[:, k]], 1)
        S[:, k, 1] = np.stack([C, T[:, k], M[:, (k - 1) % 3]], 1)
    S = S.reshape(-1, 3, 2)
    t_idx = np.arange(m)
    sid = lambda t, k, j: 6 * t + 2 * k + j  # noqa: E731
    rows, cols = [], []
    for k in range(3):
        # same corner, both halves: always joined (they share centroid-corner).
        rows.append(sid(t_idx, k, 0)); cols.append(sid(t_idx, k, 1))
        # across the dual edge of edge k: joined only when edge k has no dual edge.
        ok = ~has_dual[:, k]
        rows.append(sid(t_idx[ok], k, 0)); cols.append(sid(t_idx[ok], (k + 1) % 3, 1))
    # Across interior edges into the neighbour triangle: same vertex, same edge.
    # Half-edge (triangle t, edge k) at vertex a: sub (t, k, 0) for a = corner k,
    # sub (t, k+1, 1) for a = corner k+1.
    he_edge = einv.reshape(-1)
    he_t = np.repeat(t_idx, 3)
    he_k = np.tile(np.arange(3), m)
    va = vid[he_t, he_k]
    vb = vid[he_t, (he_k + 1) % 3]
    s_a = sid(he_t, he_k, 0)
    s_b = sid(he_t, (he_k + 1) % 3, 1)
    # (edge, vertex) -> sub-triangle; pairs with equal key from two triangles join.
    keys = np.concatenate([np.stack([he_edge, va], 1), np.stack([he_edge, vb], 1)])
    subs = np.concatenate([s_a, s_b])
    order = np.lexsort((keys[:, 1], keys[:, 0]))
    ks, ss = keys[order], subs[order]
    same = (ks[1:] == ks[:-1]).all(axis=1)
    rows.append(ss[:-1][same]); cols.append(ss[1:][same])
    r = np.concatenate(rows); c = np.concatenate(cols)
    ncomp, comp = components(6 * m, r, c)
    return S, comp, ncomp


def _region_polygons(S, sub_region_group, groups: list, members: list) -> tuple:
    """``(polygons, buildings, sub_region (6m,))`` of the groups: the union of each group's
    sub-triangles and footprints; sub-triangles of domain-border cells go to the nearest group."""
    import shapely

    # Cells of domain-border vertices: each of their sub-triangles goes to the nearest
    # footprint group (what the Voronoi cell of the groups would do there).
    border = np.flatnonzero(sub_region_group < 0)
    if len(border):
        tree = shapely.STRtree(groups)
        cen = shapely.points(S[border].mean(axis=1))
        qi, gi = tree.query_nearest(cen, all_matches=False)
        sub_region_group[border[qi]] = gi

    polys, blds = [], []
    region_of_group = {}
    for gi in range(len(groups)):
        sel = sub_region_group == gi
        parts = [shapely.Polygon(s) for s in S[sel]]
        parts = [p for p in parts if p.area > 1e-12]
        u = shapely.union_all(parts + [groups[gi]]) if parts else groups[gi]
        u = u.buffer(0)
        if u.geom_type == "MultiPolygon":  # drop rounding slivers, keep real parts
            parts = [q for q in u.geoms if q.area > 1e-6]
            u = parts[0] if len(parts) == 1 else shapely.MultiPolygon(parts)
        region_of_group[gi] = len(polys)
        polys.append(u)
        blds.append(tuple(sorted(members[gi])))
    sub_region = np.array([region_of_group.get(int(g), -1) for g in sub_region_group], np.int64)
    return polys, blds, sub_region


def _lookup(uniq: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Row index of each row of ``q`` in the sorted unique array ``uniq`` (or -1)."""
    # np.unique(axis=0) sorts lexicographically: search on a complex view.
    u = uniq[:, 0] + 1j * uniq[:, 1]
    v = q[:, 0] + 1j * q[:, 1]
    idx = np.searchsorted(u, v)
    idx = np.clip(idx, 0, len(u) - 1)
    hit = u[idx] == v
    return np.where(hit, idx, -1)


def assign_points(xy: np.ndarray, regions: Regions) -> np.ndarray:
    """RoI id of every point, (n,) int32; -1 for points outside the domain.

    Each RoI is tested with :func:`points_in_polygon`; a point on a shared border goes to
    the first RoI (stable order).  Points inside the domain that fall in no RoI (rounding
    at borders) go to the RoI of the nearest sub-triangle centroid.
    """
    xy = np.asarray(xy, dtype=np.float64)
    roi = np.full(len(xy), -1, np.int32)
    for i, poly in enumerate(regions.polygons):
        free = np.flatnonzero(roi < 0)
        if len(free) == 0:
            break
        hit = points_in_polygon(xy[free], poly)
        roi[free[hit]] = i
    left = np.flatnonzero(roi < 0)
    if len(left) and len(regions.sub_triangles):
        in_dom = points_in_polygon(xy[left], regions.domain)
        left = left[in_dom]
        if len(left):
            from scipy.spatial import cKDTree

            ok = regions.sub_region >= 0
            cent = regions.sub_triangles[ok].mean(axis=1)
            _, j = cKDTree(cent).query(xy[left])
            roi[left] = regions.sub_region[ok][j]
    return roi
