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
