"""Two regions that each hold a station are kept apart across a door-sized piece of their cut with a
lintel over it (issue 18, corr26): generated buildings 2000 and 2004 lost a corridor that way, merged
with a room through its doorway (the lintel seen on a few cells only; a cut of several pieces)."""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.building import rooms as R

CELL = 0.05


def _two_rooms(openings: tuple, lintel_over: tuple, angle_deg: float = 0.0):
    """Two 3 m x 4 m rooms (labels 1 / 2) on either side of a 0.2 m partition at u = 0, joined by
    ``openings`` (v ranges, m) through it; the raw evidence above the door heads lies over the
    partition along ``lintel_over`` (v ranges); the widened lintel map is empty (a lintel seen on a
    few cells only, its widened share under ``lintel_share``).  The plan is turned ``angle_deg``."""
    n = int(10.0 / CELL)
    a = np.radians(angle_deg)
    turn = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    u, v = np.moveaxis(((np.indices((n, n)).T + 0.5) * CELL - 5.0) @ turn, -1, 0)
    inside = (np.abs(u) < 3.1) & (np.abs(v) < 2.0)
    gap = np.zeros_like(inside)
    for v0, v1 in openings:
        gap |= (v >= v0) & (v <= v1)
    free = inside & ((np.abs(u) > 0.1) | gap)
    labels = np.where(free, np.where(u < 0, 1, 2), 0).astype(np.int32)
    raw = np.zeros_like(free)
    for v0, v1 in lintel_over:
        raw |= (np.abs(u) < 0.1) & (v >= v0) & (v <= v1)
    return labels, np.zeros_like(free), free, raw


def _rooms_after(labels, apart, free, raw, scanned):
    out = R._merge_open_necks(labels, apart, free, 0.5, CELL, 0.5, scanned, 1.1, raw, 0.2)
    return len(np.unique(out[out > 0]))


@pytest.mark.parametrize("angle", [0.0, 23.0])
def test_two_stationed_rooms_stay_apart_at_a_doorway_with_a_lintel(angle):
    maps = _two_rooms(((-0.45, 0.45),), ((-0.45, 0.45),), angle)
    assert _rooms_after(*maps, scanned=[1, 2]) == 2
    # without stations the rule does not apply: the widened maps decide as before
    assert _rooms_after(*maps, scanned=None) == 1


@pytest.mark.parametrize("angle", [0.0, 23.0])
def test_cut_of_several_pieces_kept_apart_by_its_door_piece(angle):
    """The door (0.9 m, lintel over it) and a 1.0 m stretch of partition with nothing seen over it
    (hidden behind a bookcase) 1.5 m away: the cut spans 3.4 m, too long for the doorway tests."""
    maps = _two_rooms(((-1.95, -1.05), (0.5, 1.5)), ((-1.95, -1.05),), angle)
    assert _rooms_after(*maps, scanned=[1, 2]) == 2
    # the same cut with no lintel over the door piece joins (a neck of one room)
    maps = _two_rooms(((-1.95, -1.05), (0.5, 1.5)), (), angle)
    assert _rooms_after(*maps, scanned=[1, 2]) == 1


def test_wide_opening_or_neck_between_two_stations_stays_one_room():
    # an open-plan room's 2.4 m opening under a beam: wider than any doorway
    assert _rooms_after(*_two_rooms(((-1.2, 1.2),), ((-1.2, 1.2),)), scanned=[1, 2]) == 1
    # a door-sized neck with nothing above it (furniture)
    assert _rooms_after(*_two_rooms(((-0.45, 0.45),), ()), scanned=[1, 2]) == 1
    # evidence along a third of the neck only (a sign at one end)
    assert _rooms_after(*_two_rooms(((-0.45, 0.45),), ((0.15, 0.45),)), scanned=[1, 2]) == 1
