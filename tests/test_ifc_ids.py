"""GlobalIds (issue 22): what an element is, not where a grid cell boundary happens to fall.

Checked: the ordinal labels keep every label under shifts smaller than the survey
tolerance wherever the values lie (rounding to a 5 cm grid changes the label of a value
near a half-step however small the move); a whole model moved by a few millimetres keeps
every GlobalId (the earlier keys, positions rounded to 5 cm, lost some in every such
move); no GlobalId appears twice in any file we write; different models share none;
door and window types say that the operation was not surveyed (NOTDEFINED).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pcrecon.export.ifc_kernel import cluster_ranks, direction_label, end_labels, frame_angle, rank_labels
from test_export_ifc import SCENES, georef_room, synth_model

TOL = 0.05


def test_cluster_ranks_and_labels_on_known_numbers():
    assert cluster_ranks([0.3, 0.0, 0.04, 1.0, 0.08], TOL).tolist() == [1, 0, 0, 2, 0]  # a chain of small gaps
    # walls: offset across (axis 0), then along (axis 1) within each line
    assert rank_labels([[0, 0], [0, 5], [0.01, 2.5], [3, 0], [3, 0]], TOL) == ["a0.a0", "a0.b0", "a0.a1", "b0.a0",
                                                                            "b0.a0#2"]
    # a wall added at one end of a row renumbers that side only
    row = [[0.0], [1.0], [2.0], [3.0], [4.0]]
    assert rank_labels(row, TOL) == ["a0", "a1", "a2", "b1", "b0"]
    assert rank_labels(row + [[5.0]], TOL)[:2] == ["a0", "a1"]
    assert rank_labels([[-1.0]] + row, TOL)[-2:] == ["b1", "b0"]
    assert rank_labels(np.zeros((0, 2)), TOL) == []


def test_end_labels_count_from_the_end_an_item_lies_near_so_a_lost_one_passes_on_no_label():
    # room_scan2's wall, seed 0: windows at 2.45 and 4.37 m along 4.7 m; thinned, the first is lost
    two = end_labels([[2.45, 2.2], [4.37, 1.3]], 4.7, TOL)
    assert two == ["m.a0.a0", "b0.a0"]
    assert end_labels([[4.37, 1.6]], 4.7, TOL) == [two[1]]  # kept its label (the sill moved 30 cm)
    assert rank_labels([[4.37, 1.6]], TOL) == rank_labels([[2.45, 2.2], [4.37, 1.3]], TOL)[:1]  # (took the lost one's)
    # a row of doors: one lost renumbers only those between it and its end
    row = [[0.5, 0.0], [1.5, 0.0], [2.5, 0.0], [8.5, 0.0], [9.5, 0.0]]
    ref = end_labels(row, 10.0, TOL)
    assert ref == ["a0.a0", "a1.a0", "a2.a0", "b1.a0", "b0.a0"]
    assert end_labels(row[1:], 10.0, TOL) == ["a0.a0", "a1.a0", "b1.a0", "b0.a0"]
    assert end_labels(row[:3] + row[4:], 10.0, TOL) == ref[:3] + ref[4:]
    # one window anywhere in a wall, moved by up to a centimetre: its label stays but within a
    # centimetre of the middle band's edges (0.3 and 0.7 of the length)
    rng = np.random.default_rng(1)
    for u in rng.uniform(0.2, 3.8, 200):
        if min(abs(u - 1.2), abs(u - 2.8)) < 0.011:
            continue
        assert end_labels([[u + rng.uniform(-0.01, 0.01), 1.0]], 4.0 + rng.uniform(-0.01, 0.01), TOL) == \
            end_labels([[u, 1.0]], 4.0, TOL)
    assert end_labels([[1.0, 0.0]], 0.0, TOL) == rank_labels([[1.0, 0.0]], TOL)


def _fillers(path):
    """{GlobalId: placement (mm)} of the doors and windows of a file."""
    import ifcopenshell
    import ifcopenshell.util.placement

    f = ifcopenshell.open(str(path))
    return {e.GlobalId: tuple(np.round(ifcopenshell.util.placement.get_local_placement(e.ObjectPlacement)[:3, 3], 3))
            for e in f.by_type("IfcDoor") + f.by_type("IfcWindow")}


@pytest.mark.parametrize("writer", ["room", "building"])
def test_an_opening_a_resurvey_loses_passes_its_globalid_to_no_other(writer, tmp_path):
    """l_hallway's wall with three doors (the building: at most one of each kind per wall); each
    opening dropped in turn: every other keeps its GlobalId, none takes the lost one's."""
    from building_models import two_storey_building

    from pcrecon.export.ifc import write_ifc

    model = synth_model("l_hallway") if writer == "room" else two_storey_building()
    full = _fillers(write_ifc(tmp_path / "full.ifc", model, timestamp=0))
    ops = model.openings
    for k in range(len(ops)):
        less = dataclasses.replace(model, openings=ops[:k] + ops[k + 1:])
        got = _fillers(write_ifc(tmp_path / f"less{k}.ifc", less, timestamp=0))
        assert len(got) == len(full) - 1
        assert all(full.get(g) == c for g, c in got.items()), (writer, k)


def test_labels_survive_every_shift_below_the_tolerance_even_across_grid_half_steps():
    rng = np.random.default_rng(0)
    # positions on a survey-like layout, several of them 1 mm from a 5 cm half-step (x.x25 m)
    base = np.r_[np.arange(8) * 0.9 + 0.025 - 0.001, np.arange(5) * 1.7 + 0.3].reshape(-1, 1)
    base = np.c_[base, rng.uniform(0, 10, len(base)).round(2)]
    ref = rank_labels(base, TOL)
    for _ in range(50):
        moved = base + rng.uniform(-0.012, 0.012, base.shape)
        assert rank_labels(moved, TOL) == ref
    # what the grid would have done to the same moves
    grid = lambda v: [round(x / TOL) for x in v[:, 0]]  # noqa: E731
    assert any(grid(base + d) != grid(base) for d in (0.002, -0.002))


def test_the_frame_and_direction_labels_ignore_small_rotations_and_the_wall_side():
    for theta in (0.0, 0.41, -0.77, 1.2):
        normals = [(np.cos(theta + k * np.pi / 2), np.sin(theta + k * np.pi / 2), 0.0) for k in range(4)]
        th0 = frame_angle(normals)
        labels = [direction_label(n, th0, 10.0) for n in normals]
        assert sorted(labels) == ["d0", "d1", "d2", "d3"]
        jitter = np.radians(0.5)
        th1 = frame_angle([(np.cos(a + jitter), np.sin(a + jitter), 0.0) for a in np.arctan2(
            [n[1] for n in normals], [n[0] for n in normals])])
        assert [direction_label((np.cos(np.arctan2(n[1], n[0]) + jitter), np.sin(np.arctan2(n[1], n[0]) + jitter)),
                                th1, 10.0) for n in normals] == labels


def _ids(path):
    import ifcopenshell

    f = ifcopenshell.open(str(path))
    return {e.GlobalId: e.is_a() for e in f.by_type("IfcRoot")}


def _element_ids(path):
    import ifcopenshell

    f = ifcopenshell.open(str(path))
    return {e.GlobalId: e.is_a() for e in f.by_type("IfcElement") + f.by_type("IfcSpatialElement")
            + f.by_type("IfcTypeObject")}


@pytest.mark.parametrize("scene", ["office", "l_hallway", "stairway"])
def test_a_model_moved_by_millimetres_keeps_every_globalid(scene, tmp_path):
    from pcrecon.export.ifc import write_ifc

    model = synth_model(scene)
    a = _element_ids(write_ifc(tmp_path / "a.ifc", model, timestamp=0))
    for k, d in enumerate([(0.013, -0.021, 0.004), (-0.017, 0.009, -0.006), (0.022, 0.018, 0.0)]):
        moved = dataclasses.replace(model, offset=np.asarray(model.offset, float) + d)
        b = _element_ids(write_ifc(tmp_path / f"b{k}.ifc", moved, timestamp=0))
        assert a == b, (scene, d, len(set(a) & set(b)), len(a))
    assert len(a) >= 10


def test_no_globalid_twice_in_any_file_and_none_shared_between_models(tmp_path):
    from building_models import two_storey_building

    from pcrecon.export.ifc import write_ifc

    seen = {}
    scenes = dict(SCENES, building=two_storey_building)
    for name, make in scenes.items():
        model = make()
        for schema in ("IFC4", "IFC2X3"):
            import ifcopenshell

            f = ifcopenshell.open(str(write_ifc(tmp_path / f"{name}_{schema}.ifc", model, schema=schema,
                                                timestamp=0)))
            ids = [e.GlobalId for e in f.by_type("IfcRoot")]
            assert len(ids) == len(set(ids)), (name, schema)
            if schema == "IFC4":
                seen[name] = set(ids)
    # (rect and two_level are one 5 x 4 x 3 m room at one place, two_level with a platform built
    # in: a re-survey of the same room, whose walls are meant to keep their ids)
    same_room = {("rect", "two_level")}
    names = sorted(seen)
    shared = {(a, b): len(seen[a] & seen[b]) for i, a in enumerate(names) for b in names[i + 1:]
              if (a, b) not in same_room and seen[a] & seen[b]}
    assert not shared, shared
    assert seen["rect"] & seen["two_level"]


def test_door_and_window_types_say_the_operation_was_not_surveyed(tmp_path):
    import ifcopenshell

    from pcrecon.export.ifc import write_ifc

    for schema in ("IFC4", "IFC2X3"):
        f = ifcopenshell.open(str(write_ifc(tmp_path / f"g_{schema}.ifc", georef_room(), schema=schema)))
        doors = f.by_type("IfcDoorType" if schema == "IFC4" else "IfcDoorStyle")
        windows = f.by_type("IfcWindowType" if schema == "IFC4" else "IfcWindowStyle")
        assert len(doors) == 1 and len(windows) == 1
        assert doors[0].OperationType == "NOTDEFINED" and "operation not surveyed" in doors[0].Name
        if schema == "IFC4":
            assert windows[0].PartitioningType == "NOTDEFINED" and "not surveyed" in windows[0].Name
            # BLT001: the occurrence leaves the operation to its type
            assert all(d.OperationType is None for d in f.by_type("IfcDoor"))
        panels = f.by_type("IfcDoorPanelProperties")
        assert panels and all(p.PanelOperation == "NOTDEFINED" for p in panels)


def test_the_stairway_sample_keeps_every_element_id_across_a_seed_and_a_scan_thinned_by_half(tmp_path):
    """All 36 elements and spaces (the bench: 32 at seed 1 and 30 thinned before the step test of
    the outline's Douglas-Peucker; treads were lost, and the wall pieces beside them merged)."""
    from pathlib import Path

    from pcrecon import io
    from pcrecon.export.ifc import write_ifc
    from pcrecon.workflows.build import build

    scan = Path(__file__).resolve().parents[1] / "samples" / "stairway.laz"
    c = io.read(scan)
    half = tmp_path / "half.laz"
    io.write(half, c.subset(np.arange(len(c)) % 2 == 0))
    ids = []
    for k, (src, seed) in enumerate([(scan, 0), (scan, 1), (half, 0)]):
        model = build(src, write=False, params={"seed": seed})
        assert sum(lv.kind == "floor" for lv in model.levels) == 13  # 12 risers: the floor, 11 treads, the landing
        ids.append(_element_ids(write_ifc(tmp_path / f"m{k}.ifc", model, timestamp=0)))
    assert len(ids[0]) >= 36
    assert ids[1] == ids[0] and ids[2] == ids[0]
