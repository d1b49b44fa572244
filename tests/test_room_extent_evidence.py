"""The room's extent from what the stations saw, on the shapes of the Duplex IFC model (issue 17).

The Duplex utility rooms A205 and B205 (scanned from the IFC model), and ray-cast scans of boxes (one
station, estimated) shaped like its hallway with a stairwell in its floor (A201 / B201) and
its roof under the open sky (R301).
"""
import numpy as np
import pytest

from pcrecon.errors import ReconstructionError
from pcrecon.manhattan.reconstruct import reconstruct
from test_openings import _scan_boxes, _swap_xy, _wall_x
from test_slopes import _iou

T = 0.1  # wall thickness


def _walls_around(x1, y1, z0, z1, holes_y1=()):
    # the four walls of a room x 0..x1, y 0..y1 (their inner faces there)
    return (_wall_x(-T, x1 + T, -T, 0.0, z0, z1, []) + _wall_x(-T, x1 + T, y1, y1 + T, z0, z1, list(holes_y1))
            + _swap_xy(_wall_x(-T, y1 + T, -T, 0.0, z0, z1, [])) + _swap_xy(_wall_x(-T, y1 + T, x1, x1 + T, z0, z1, [])))


def _scan(boxes, station, seed=0):
    return _scan_boxes(boxes, station, 0.4, np.random.default_rng(seed), 0.002)


def _duplex_space(shared_data, name):
    # the Duplex IfcSpace ``name`` scanned from its station at 0.5 deg (doors and windows open)
    from pcrecon.synth.ifcscan import _ifc_spaces, _open, _survey_classes, ifc_space_stations, scan_ifc

    path = shared_data / "ifc" / "Ifc2x3_Duplex_Architecture.ifc"
    stations, guids = ifc_space_stations(path)
    guid = [sp.guid for sp in _ifc_spaces(_open(path)) if sp.name == name][0]
    cloud, _ = scan_ifc(path, stations[[g == guid for g in guids]][:1], step_deg=0.5,
                        classes=_survey_classes(path), ground=True)
    return cloud


def test_the_duplex_utility_room_without_a_floor_is_refused_for_that(shared_data):
    # Duplex A205 (1.52 x 0.93 m): the model has no floor in it, and through its door the
    # scanner sees the larger ceiling of the bathroom next door (main took that room's ceiling
    # for the room's and failed on its outline: "the boundary gave 1 Manhattan lines")
    with pytest.raises(ReconstructionError, match="no floor inside the walls"):
        reconstruct(_duplex_space(shared_data, "A205"))


def test_a_hallway_open_to_a_stairwell_is_refused_as_open_to_the_storey_below():
    # 2.4 x 5 m hallway; a 1.2 x 1.6 m stairwell in its floor against the east wall, a flight
    # going down in it to the storey below (2.8 m lower): a box would take the void for floor
    H, L = 2.6, 2.4
    boxes = [((-T, -T, -0.3), (L + T, 2.4, 0.0)), ((-T, 2.4, -0.3), (1.2, 5 + T, 0.0)),
             ((1.2, 4.0, -0.3), (L + T, 5 + T, 0.0)),  # the floor round the void
             ((-5, -5, -3.0), (7, 10, -2.8)), ((-T, -T, H), (L + T, 5 + T, H + 0.2))]
    boxes += _walls_around(L, 5.0, -2.8, H)
    boxes += [((1.2, 2.4 + 0.25 * k, -2.8), (L, 2.65 + 0.25 * k, -0.2 - 0.2 * k)) for k in range(13)]  # the flight
    with pytest.raises(ReconstructionError, match="open to the storey below"):
        reconstruct(_scan(boxes, (0.8, 1.0, 1.5)))


def test_a_roof_under_the_open_sky_is_refused_as_having_no_ceiling():
    # a 6 x 8 m roof inside 0.4 m thick parapets 0.15 m high (their tops a plane, as on the
    # Duplex roof R301), the scanner 1.5 m above it, the ground 7 m below
    P = 0.4
    boxes = [((-20, -20, -7.2), (30, 30, -7.0)), ((-P, -P, -0.3), (6 + P, 8 + P, 0.0))]
    boxes += (_wall_x(-P, 6 + P, -P, 0.0, -7.0, 0.15, []) + _wall_x(-P, 6 + P, 8.0, 8 + P, -7.0, 0.15, [])
              + _swap_xy(_wall_x(-P, 8 + P, -P, 0.0, -7.0, 0.15, []))
              + _swap_xy(_wall_x(-P, 8 + P, 6.0, 6 + P, -7.0, 0.15, [])))
    with pytest.raises(ReconstructionError, match="no ceiling over a floor"):
        reconstruct(_scan(boxes, (3.0, 3.5, 1.5)))


def test_the_duplex_utility_room_b205_seeing_a_floor_only_through_its_door_is_refused(shared_data):
    # Duplex B205 (1.52 x 0.92 m) has no floor in the scan either, but its door, in its corner,
    # opens on a 0.8 m wide room whose floor it sees: merge14 took that room in (faces 0.48 and
    # 0.72 m beyond the true walls) and stood the model on its floor.  Every floor point of
    # the extent lies beyond the door's wall plane from the station.
    with pytest.raises(ReconstructionError, match="no floor on the scanner's side of the wall plane y"):
        reconstruct(_duplex_space(shared_data, "B205"))


def _utility_room(floor_under_it, w, station):
    # a w x 0.9 m room whose door (0.8 m, in its corner) opens on a 0.8 x 2.8 m room; one
    # ceiling over both at 2.6 m; the room beyond has its floor, this one has one or not
    d, bw, bl, h = 0.9, 0.8, 2.8, 2.6
    boxes = [((-T, d + T, -0.2), (bw, d + T + bl, 0.0)), ((-T, -T, h), (w + T, d + 2 * T + bl, h + 0.2))]
    boxes += [((-T, -T, -0.2), (w + T, d + T, 0.0))] if floor_under_it else []
    boxes += (_wall_x(-T, w + T, -T, 0.0, -0.2, h, []) + _wall_x(-T, w + T, d, d + T, -0.2, h, [(0.0, bw, 0.0, 2.0)])
              + _wall_x(-T, bw + T, d + T + bl, d + 2 * T + bl, -0.2, h, [])
              + _swap_xy(_wall_x(-T, d + 2 * T + bl, -T, 0.0, -0.2, h, []))
              + _swap_xy(_wall_x(-T, d + T, w, w + T, -0.2, h, []))
              + _swap_xy(_wall_x(d + T, d + 2 * T + bl, bw, bw + T, -0.2, h, [])))
    return _scan(boxes, station)


def test_a_room_with_no_floor_whose_door_shows_the_next_rooms_floor_is_refused():
    # the scanner (1.4 m up, blind 30 deg round the nadir) sees the feet of the walls round it
    # and no floor in front of them: merge14 gave a 1.5 x 0.9 m box on the next room's floor
    with pytest.raises(ReconstructionError, match="no floor on the scanner's side of the wall plane"):
        reconstruct(_utility_room(False, 1.5, (1.0, 0.45, 1.4)))


def test_a_wc_whose_whole_floor_lies_in_the_blind_cone_is_not_refused_for_it():
    # 1.2 x 0.9 m, the scanner in its middle: its floor and the near walls' feet are all in the
    # blind cone (0.8 m round the station), so no evidence says the floor is missing
    m = reconstruct(_utility_room(True, 1.2, (0.6, 0.45, 1.4)))
    assert abs(min(lv.elevation for lv in m.levels)) < 0.02


def test_a_gallery_with_a_stair_opening_in_its_floor_is_written_with_a_note(shared_data):
    # AC20-FZK-Haus, the Galerie (IfcSpace "7", 84 m^2 of floor seen) from its own station: its
    # stair opening shows 0.9 m^2 of the storey below, 1 % of the floor (a hallway over a
    # stairwell: 14-38 %); merge14 refused it as open to the storey below
    from pcrecon.model import Mesh
    from pcrecon.synth.ifcscan import _ifc_spaces, _open, _survey_classes, ifc_space_stations, scan_ifc

    path = shared_data / "ifc" / "AC20-FZK-Haus.ifc"
    stations, guids = ifc_space_stations(path)
    sp = [s for s in _ifc_spaces(_open(path)) if s.long_name == "Galerie"][0]
    cloud, _ = scan_ifc(path, stations[[g == sp.guid for g in guids]][:1], step_deg=0.5,
                        classes=_survey_classes(path), ground=True)
    m = reconstruct(cloud)
    assert len(m.stats["slopes"]) == 2
    assert _iou(m.solid, Mesh(sp.vertices - cloud.offset, sp.triangles)) >= 0.99
    assert any("the floor has an opening of about" in n for n in m.stats["notes"]), m.stats["notes"]
