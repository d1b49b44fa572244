"""Stations estimated from the scan itself (pcrecon.manhattan.stations, issue 18: rooms without station positions)."""

import numpy as np
import pytest

from pcrecon import synth
from pcrecon.manhattan.extent import dominant_planes
from pcrecon.manhattan.reconstruct import reconstruct
from pcrecon.manhattan.stations import station_levels


@pytest.fixture(scope="module")
def two_ceilings():
    # a room with two ceiling heights (2.80 and 2.54 m), the scanner 1.6 m up right by the step:
    # in its column each ceiling holds more points than the floor ring outside the blind cone
    sc = synth.manhattan_scene([((0, 0, 0), (3.0, 4.0, 2.8)), ((3.0, 0, 0), (6.0, 4.0, 2.54))],
                               stations=[[3.05, 2.0, 1.6]], exterior=False)
    return synth.scan(sc, step_deg=1.0, seed=0)


def test_estimated_station_stands_on_the_floor_not_between_two_ceilings(two_ceilings):
    cloud, gt = two_ceilings
    xyz = gt.to_room(cloud.xyz)
    lv = station_levels(xyz, dominant_planes(xyz, 2, 0.02, min_coverage=1.0, cell=0.1), 0.04, None)
    assert lv.estimated and len(lv.floors) == 1
    assert abs(lv.floors[0] - 0.0) < 0.02  # (before: the 2.54 m ceiling, 26 cm under the other)
    assert lv.ceilings[0] - lv.floors[0] > 2.5
    assert np.linalg.norm(lv.stations[0, :2] - [3.05, 2.0]) < 0.5


def test_room_with_two_ceilings_modelled_without_stations_as_with_them(two_ceilings):
    cloud, gt = two_ceilings
    without = reconstruct(cloud)
    known = reconstruct(cloud, stations=gt.stations)

    def levels(m):
        return sorted((lv.kind, round(lv.elevation, 2)) for lv in m.levels)

    # before: a 0.26 m tall room over half the plan (floor on the lower ceiling), no error
    assert levels(without) == levels(known)
    floor = [lv for lv in without.levels if lv.kind == "floor"]
    assert len(floor) == 1 and abs(floor[0].elevation) < 0.02
    area = sum(abs(_area(np.asarray(p)[:, :2])) for p in floor[0].polygons)
    assert abs(area - 24.0) < 0.5  # 6 x 4 m


def _area(ring):
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * (x @ np.roll(y, -1) - y @ np.roll(x, -1))
