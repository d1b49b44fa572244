"""Long corridors in whole-building scans (issue 18): the far end on the plan map, the push across
the unseen bites of a sparsely seen middle, and a generated building's 57 m corridor modelled whole."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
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


def test_the_plan_grid_holds_a_corridors_sparse_far_end_not_a_neighbour_seen_through_a_window():
    from pcrecon.building.free_space import GRID_MARGIN, plan_grid

    rng = np.random.default_rng(0)
    near = np.c_[rng.uniform(0, 40, 200_000), rng.uniform(0, 2, 200_000)]
    # the far end seen in rings 0.2-0.45 m apart, each a line of points across the corridor: 0.1 % of the points
    rings = np.concatenate([np.c_[np.full(12, x), np.linspace(0, 2, 12)] for x in 40 + np.cumsum(np.linspace(0.2, 0.45, 20))])
    assert len(rings) < 0.002 * len(near)
    stray = np.c_[rng.uniform(70, 72, 60), rng.uniform(8, 9, 60)]  # a neighbour's facade at ceiling height
    g = plan_grid(np.concatenate([near, rings, stray]), 0.05, 4e7)
    hi = g.origin + np.multiply(g.shape, g.cell)
    assert hi[0] >= rings[:, 0].max() + GRID_MARGIN - 0.05
    assert hi[0] < 60.0 and hi[1] < 5.0
    # a ceiling without a far piece: the grid is its points' box with the margin
    g0 = plan_grid(near, 0.05, 4e7)
    assert np.allclose(g0.origin, near.min(axis=0) - GRID_MARGIN)


def test_a_57_m_corridor_of_a_generated_storey_is_modelled_whole():
    # tuning seed 5: one storey, 13 rooms off a 57 m corridor whose stations see its ends 20-30 m away
    from pcrecon.building.evaluate import score
    from pcrecon.building.reconstruct import reconstruct_building
    from pcrecon.synth.building import random_building, scan_building

    b = random_building(5)
    cloud, st = scan_building(b, seed=0, step_deg=1.0)
    s = score(reconstruct_building(cloud, stations=st - np.asarray(cloud.offset)), b.truth)
    corridor = [r for r, t in zip(s.rooms, b.truth.rooms) if t.kind == "corridor"]
    assert len(corridor) == 1 and corridor[0].found >= 0
    assert corridor[0].iou >= 0.95  # (main: 0.898, its last 5 m off the plan map)
    assert (s.merged, s.split, s.dropped, s.spurious) == (0, 0, 0, 0)
    assert s.min_room_iou >= 0.95
    assert s.wall_iou >= 0.95  # (main: 0.896)
