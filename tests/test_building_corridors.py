"""Long corridors in whole-building scans (issue 18): the push of a corridor's model across the
unseen bites of its sparsely seen middle."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from shapely.geometry import Polygon
from test_building_walls import _corridor_scene, rect


def _bitten(split, x0, x1, share, unseen):
    """The corridor's region with a bite across ``share`` of its width over x0..x1 (grid frame, angle 0);
    the bitten cells unseen (no evidence) or, with ``unseen`` False, seen free space of no room."""
    g = split.grid
    x = np.indices(split.labels.shape)[0] * g.cell + g.origin[0] + g.cell / 2
    y = np.indices(split.labels.shape)[1] * g.cell + g.origin[1] + g.cell / 2
    bite = (split.labels == 1) & (x > x0) & (x < x1) & (y < 0.1 + share * 1.8)
    labels = np.where(bite, 0, split.labels).astype(np.int32)
    free = split.free & ~bite if unseen else split.free
    outside = (split.labels == 0) & ~bite
    return replace(split, labels=labels, free=free, unseen=(bite if unseen else np.zeros_like(bite)) | outside)


def test_a_corridor_push_crosses_an_unseen_bite_and_stops_at_seen_evidence():
    from pcrecon.building.room_extent import extend_room

    room, split, P, _ = _corridor_scene(0.0)
    # midway between two stations the rings of the floor and ceiling are metres apart: 70 % of the
    # corridor's width unseen over 10-11.5 m (they run out through the dotted exterior wall)
    out, note = extend_room(room, _bitten(split, 10.0, 11.5, 0.7, True), 1, P)
    assert note and "pushed out" in note
    true = Polygon(rect(0, 0, 20, 2))
    got = Polygon(out.footprint)
    assert got.intersection(true).area / got.union(true).area > 0.98
    assert abs(np.asarray(out.footprint)[:, 0].max() - 20.0) < 0.01  # (on the end wall's points)
    # the same cells seen (free space of no room there): the room stops before them
    out, note = extend_room(room, _bitten(split, 10.0, 11.5, 0.7, False), 1, P)
    assert 9.5 < np.asarray(out.footprint)[:, 0].max() < 10.2


def _far_corridor_ceiling(seed=0):
    """Ceiling points of a 2 m wide corridor 0..30 m: dense over 0..20 m (its stations), its last
    10 m seen only as rings 0.4 m apart with a point every 0.25 m (0.05 % of the points, below the
    0.1 % the percentile box keeps), and three stray returns a kilometre away."""
    rng = np.random.default_rng(seed)
    near = np.c_[rng.uniform(0.0, 20.0, 400_000), rng.uniform(0.0, 2.0, 400_000)]
    xr, yr = np.meshgrid(np.arange(20.2, 29.9, 0.4), np.arange(0.05, 2.0, 0.25), indexing="ij")
    far = np.c_[xr.ravel(), yr.ravel()]
    stray = np.array([[1000.0, 1000.0], [1000.2, 1000.1], [-900.0, 40.0]])
    assert len(far) < 0.001 * len(near)
    return np.vstack([near, far, stray])


def test_plan_grid_holds_a_far_corridor_end_and_ignores_stray_returns():
    """Tuning seeds 5 and 8: the plan grid spanned the 0.1-99.9 percentiles of the ceiling points, and
    a corridor's far end (seed 5: the last 2.3 m) or a whole room beyond it (seed 8) fell off the map.
    The grid now holds the ceiling connected to the bulk, with its margin, and stray returns a
    kilometre off (not connected) leave it as it is; the cells of the bulk keep their places."""
    from pcrecon.building.free_space import GRID_MARGIN, plan_grid

    xy = _far_corridor_ceiling()
    g = plan_grid(xy, 0.05, 4e7)
    top = g.origin + np.asarray(g.shape) * g.cell
    assert 29.8 + GRID_MARGIN <= top[0] <= 29.8 + GRID_MARGIN + 0.2  # the last ring on the map, not the strays
    assert -GRID_MARGIN - 0.1 <= g.origin[0] <= 0.0 and top[1] <= 2.0 + GRID_MARGIN + 0.2
    # (the percentile box's cells where they were: the grid grown by whole cells)
    shift = (np.percentile(xy, 0.1, axis=0) - GRID_MARGIN - g.origin) / g.cell
    assert np.allclose(shift, np.round(shift), atol=1e-6)


def _room_through_doorway(cell=0.05):
    """Seed 6's far corridor end as the regions stage left it: a corridor (y 0..1.6 m) along x, its
    body region 1 and its end piece 3 (beyond a neck narrowed by unseen blobs), and a room (y 1.72..6 m,
    region 2) whose region reached 1.1 m through its 0.85 m doorway (x 9.0..9.85) into the corridor.
    The partition's lintel-band evidence runs along y 1.66 across the doorway; the cuts between 2
    and 1 / 3 lie in the corridor, a metre from it."""
    n_x, n_y = int(12.0 / cell), int(6.0 / cell)
    x = (np.arange(n_x)[:, None] + 0.5) * cell
    y = (np.arange(n_y)[None, :] + 0.5) * cell
    corridor = (y < 1.6) & (x < 11.8)
    room = (y > 1.72) & (x > 6.0) & (x < 11.8)
    door = (y >= 1.6) & (y <= 1.72) & (x > 9.0) & (x < 9.85)
    labels = np.zeros((n_x, n_y), np.int32)
    labels[corridor & (x < 9.0)] = 1
    labels[corridor & (x >= 9.0)] = 3
    labels[room | door | (corridor & (x > 8.6) & (x < 10.3) & (y > 0.5))] = 2
    free = labels > 0
    lintel = np.zeros_like(free)  # (the widened map: nothing over the cuts, as on seed 6)
    over = (np.abs(y - 1.66) < 0.5 * cell) & np.ones_like(free)  # the partition's face, seen from the room
    over &= ~((x > 5.0) & (x < 5.3))  # (a gap in it elsewhere, behind a cabinet)
    return labels, lintel, free, over


def test_doorway_cut_decided_on_the_lintel_the_room_side_saw():
    """Tuning seed 6 with the grid holding its 63 m corridor's far end: the room there reached through
    its doorway into the corridor, the cut between the two regions lay a metre from the doorway with
    no lintel evidence along it, and the corridor and the room merged (wall IoU 0.930 -> 0.653).  The
    lintel over the doorway, seen from the room, lies across every way from the room to the corridor:
    the two stay apart; the corridor's two pieces (no lintel between them) still merge."""
    from pcrecon.building import rooms as R

    labels, lintel, free, over = _room_through_doorway()
    # (the cover of the cuts alone, as before: all three regions one)
    out = R._merge_open_necks(labels, lintel, free, 0.5, 0.05, 0.5, None, 1.1, over, 0.2)
    assert len(np.unique(out[out > 0])) == 1
    out = R._merge_open_necks(labels, lintel, free, 0.5, 0.05, 0.5, None, 1.1, over, 0.2, over=over)
    assert out[20, 10] == out[230, 5] and out[20, 10] != out[200, 80]  # corridor one room, the room apart
    assert len(np.unique(out[out > 0])) == 2
    # the same cuts with no lintel line over the doorway (an opening without a lintel): one region
    no_lintel = over & ~((np.arange(labels.shape[0]) * 0.05 > 8.8)[:, None] & (np.arange(labels.shape[0]) * 0.05
                                                                              < 10.1)[:, None])
    out = R._merge_open_necks(labels, lintel, free, 0.5, 0.05, 0.5, None, 1.1, no_lintel, 0.2, over=no_lintel)
    assert len(np.unique(out[out > 0])) == 1
