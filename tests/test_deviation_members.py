"""Per-member deviations on small synthetic structures with known moves (ground truth).

Each case is ray-cast from known stations (:func:`pcrecon.synth.steel.simulate_steel_scan`,
identity pose) and analysed in the design frame by
:func:`pcrecon.workflows.deviation.measure_members`, so the numbers test the member stage
alone, not the registration.
"""

from __future__ import annotations

import numpy as np
import pytest

from steel_models import TOL, UNDER_BAR as _UNDER_BAR, bar_frame as _bar_frame, box as _box, err as _err, run as _run

from pcrecon.deviation.extract import front_facing
from pcrecon.errors import InputFileNotFound, InvalidParameter

def _frame():
    """A plate seen from below, a beam and a column (the simulator wants 3 members or more)."""
    return [_box("plate", (0, 0, 3.0), (1.2, 0.6, 3.02), "IfcPlate"),
            _box("beam", (0, 1.5, 2.8), (1.2, 1.6, 3.0)),
            _box("column", (2.0, 0.0, 0.0), (2.2, 0.2, 3.0), "IfcColumn")]


@pytest.mark.parametrize("per_point", [True, False, None],
                         ids=["station per point", "stations only", "stations estimated"])
def test_plate_moved_by_more_than_half_its_thickness_with_one_face_visible(per_point):
    # 13 mm up: the bottom-face points lie 7 mm under the design's *top* face and 13 mm over
    # its bottom face; only the bottom face faces the stations below
    t = (0.0, 0.0, 0.013)
    sim, mm = _run(_frame(), {0: t}, [[0.6, 0.3, 0.5], [0.3, 0.9, 0.8]], per_point=per_point)
    plate = mm.members[0]
    assert plate.status == "out of tolerance"
    assert not any(abs(w[2]) > 0.5 for w in plate.weak_directions)  # the move across the plate is measured
    assert _err(plate, t) <= 0.002, (plate.displacement, plate.weak_directions)
    for m in mm.members[1:]:
        if m.status != "not scanned":
            assert m.status == "within tolerance" and _err(m, np.zeros(3)) <= 0.002, m


def test_clutter_behind_a_member_is_not_taken_for_it():
    # a sheet 15 mm behind the beam's back face, taller and longer than the beam, is not in the
    # design: its points next to the beam's outline are within reach of the beam's back face
    els = [_box("beam", (0, 0.0, 2.0), (2.0, 0.1, 2.2)),
           _box("column", (3.0, 0.0, 0.0), (3.2, 0.2, 3.0), "IfcColumn"),
           _box("beam 2", (3.3, 0.0, 2.0), (5.0, 0.1, 2.2)),
           _box("sheet", (-0.3, 0.115, 1.7), (2.3, 0.125, 2.5), "IfcPlate")]
    sim, mm = _run(els, {}, [[1.0, -4.0, 1.6], [4.0, -4.0, 1.6]], analysed=3)
    assert (sim.element == 3).sum() > 500  # the clutter is in the scan
    beam = mm.members[0]
    assert beam.status == "within tolerance", beam.as_dict()
    assert _err(beam, np.zeros(3)) <= 0.002
    assert beam.p95 <= 0.005, beam.p95


def test_axial_move_is_measured_when_the_end_is_visible_and_weak_when_not():
    # cantilever: its free end (x = 2.0) faces a station; the other beam's ends are against columns
    els = [_box("cantilever", (0.2, 0.0, 2.0), (2.0, 0.1, 2.2)),
           _box("column a", (0.0, 0.0, 0.0), (0.2, 0.2, 3.0), "IfcColumn"),
           _box("column b", (0.0, 2.0, 0.0), (0.2, 2.2, 3.0), "IfcColumn"),
           _box("between", (0.05, 0.2, 2.0), (0.15, 2.0, 2.2))]
    t1, t2 = (0.015, 0.0, 0.0), (0.0, 0.012, 0.0)
    _, mm = _run(els, {0: t1, 3: t2}, [[4.0, -3.0, 1.6], [4.0, 3.0, 1.6], [-3.0, 1.0, 1.6]])
    cant, between = mm.members[0], mm.members[3]
    assert not any(abs(w[0]) > 0.5 for w in cant.weak_directions), cant.weak_directions
    assert abs(cant.displacement[0] - 0.015) <= 0.002 and _err(cant, t1) <= 0.002
    assert cant.status == "out of tolerance"
    # the other beam's ends touch the columns: its axial shift is not observable, reported as a
    # weak direction and as zero, not as noise
    assert any(abs(w[1]) > 0.9 for w in between.weak_directions), between.weak_directions
    assert abs(between.displacement[1]) < 1e-9 and _err(between, t2) <= 0.002


def test_front_facing_uses_the_point_station_or_any_station():
    n = np.array([[0, 0, 1.0], [0, 0, -1.0]])
    p = np.zeros((2, 3))
    up, down = np.array([0, 0, 5.0]), np.array([0, 0, -5.0])
    assert front_facing(n, p, origin=np.array([up, up])).tolist() == [True, False]
    assert front_facing(n, p, origin=np.array([down, [np.nan] * 3]), stations=np.array([up])).tolist() == [False, False]
    assert front_facing(n, p, stations=np.array([up, down])).tolist() == [True, True]
    # (n, K, 3) candidates per point
    assert front_facing(np.stack([n, n]), p, origin=np.array([up, down])).tolist() == [[True, False], [False, True]]
    assert front_facing(n, p).all()  # nothing known: every face may have produced the point


def test_stations_file_and_bad_station_input(tmp_path):
    from pcrecon.cloud import PointCloud
    from pcrecon.io import read_scan
    from pcrecon.io.stations import read_stations

    f = tmp_path / "st.txt"
    f.write_text("# x y z\n1 2 3\n4,5,6  # second\n")
    assert read_stations(f).tolist() == [[1, 2, 3], [4, 5, 6]]
    j = tmp_path / "st.json"
    j.write_text('{"stations": [[1, 2, 3]]}')
    assert read_stations(j).shape == (1, 3)
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2\n")
    with pytest.raises(InvalidParameter):
        read_stations(bad)
    with pytest.raises(InputFileNotFound):
        read_stations(tmp_path / "missing.txt")
    # (the deviation workflow takes its stations from the one scan type, pcrecon.io.read_scan)
    cloud = PointCloud(np.zeros((3, 3)))
    with pytest.raises(InvalidParameter):
        read_scan(cloud, None, station_index=np.zeros(3))  # an index without stations
    with pytest.raises(InvalidParameter):
        read_scan(cloud, np.zeros((2, 3)), station_index=np.array([0, 1, 2]))  # index past the stations
    with pytest.raises(InvalidParameter):
        read_scan(cloud, np.zeros((2, 3)), station_index=np.array([0, 1]))  # wrong length
    sc = read_scan(cloud, np.ones((2, 3)))
    assert sc.stations.shape == (2, 3) and sc.station_index is None and sc.stations_from == "given"
    two = PointCloud(np.zeros((2, 3)), offset=np.array([1.0, 1.0, 1.0]))
    sc = read_scan(two, str(f), station_index=np.array([1, -1]))  # a stations file
    assert sc.global_stations().tolist() == [[1, 2, 3], [4, 5, 6]] and sc.station_index.tolist() == [1, -1]
    assert sc.stations.tolist() == [[0, 1, 2], [3, 4, 5]] and sc.stations_from == "stations file"
    assert read_scan(cloud, False).stations is None  # --no-stations


@pytest.mark.parametrize("shift", [0.02, -0.02], ids=["towards +y", "towards -y"])
def test_flat_bar_moved_across_its_width_seen_face_on_is_measured(shift):
    # the underside is parallel to the move: point-to-plane sees nothing, but the scanned
    # underside overhangs the design edge by the shift and stops short of the other edge by as
    # much; the ends are not seen (a face-on view from between them), so the axial shift is weak
    t = (0.0, shift, 0.0)
    sim, mm = _run(_bar_frame(), {0: t}, _UNDER_BAR)
    bar = mm.members[0]
    assert (sim.element == 0).sum() > 500
    assert not any(abs(w[1]) > 0.5 for w in bar.weak_directions), bar.weak_directions
    assert any(abs(w[0]) > 0.9 for w in bar.weak_directions), bar.weak_directions
    assert _err(bar, t) <= 0.002 and abs(bar.displacement[1] - shift) <= 0.002, bar.displacement
    assert bar.status == "out of tolerance"
    for m in mm.members[1:]:
        assert m.status == "within tolerance" and _err(m, np.zeros(3)) <= 0.002, m


def test_flat_bar_beside_a_flange_is_not_moved_by_the_flange_or_by_what_the_flange_hides():
    # a flange 4 mm under the bar's underside level runs along the bar's -y edge (the stripstaal
    # next to an HEA180 in IFC-staal).  Its points just past the bar's edge are the flange's,
    # not an overhang of the bar; a bar moved into the flange's footprint hides its overhang
    # there (only the empty strip along the other edge shows it, and a strip without points is
    # no evidence: it may be occluded), so that move is weak, not measured as zero or as noise;
    # moved away from the flange, its overhang is in the open and is measured
    flange = _box("flange", (0.0, -0.18, 2.996), (3.0, 0.0, 3.006), "IfcPlate")
    for shift in (0.0, -0.02, 0.02):
        t = (0.0, shift, 0.0)
        _, mm = _run(_bar_frame(flange), {0: t} if shift else {}, _UNDER_BAR)
        bar = mm.members[0]
        across_weak = any(abs(w[1]) > 0.5 for w in bar.weak_directions)
        if shift > 0:
            assert not across_weak and bar.status == "out of tolerance", bar.as_dict()
            assert _err(bar, t) <= 0.002, bar.displacement
        elif shift < 0:
            assert across_weak and abs(bar.displacement[1]) < 1e-9, bar.as_dict()
            assert _err(bar, t) <= 0.002, bar.displacement
        else:
            # the flange's points would pull the bar by a millimetre towards the flange
            assert bar.status == "within tolerance" and _err(bar, t) <= 0.0005, bar.displacement
        for m in mm.members[1:]:
            assert m.status == "within tolerance" and _err(m, np.zeros(3)) <= 0.002, (m.name, m.displacement)


@pytest.mark.parametrize("shift", [0.0, -0.02], ids=["in place", "moved 20 mm across its width"])
def test_flat_bar_side_seen_by_a_few_points_flags_a_move_it_does_not_measure(shift):
    # Stations below and beside the bar see its underside and its 8 mm +y side, the side by
    # only 8 points: too few for the fit to step across the width (that direction stays weak and
    # is reported as 0), but enough to flag a side found 20 mm inside its design position
    stations = [[0.8, 2.0, 1.0], [2.2, 2.0, 1.0]]
    t = (0.0, shift, 0.0)
    sim, mm = _run(_bar_frame(), {0: t} if shift else {}, stations, density=500.0)
    bar = mm.members[0]
    p = sim.design_xyz[sim.element == 0]
    on_side = (p[:, 2] > 3.002) & (p[:, 2] < 3.0075) & (np.abs(p[:, 1] - (0.08 + shift)) < 0.004)
    assert 6 <= on_side.sum() <= 15, on_side.sum()
    assert any(abs(w[1]) > 0.9 for w in bar.weak_directions), bar.weak_directions
    assert abs(bar.displacement[1]) < 1e-9 and _err(bar, t) <= 0.002, bar.displacement
    assert bar.status == ("out of tolerance" if shift else "within tolerance"), bar.as_dict()
    # what flagged it, and by how much, is reported apart from the displacement
    assert bar.flagged_by == (("weak_shift",) if shift else ()), bar.flagged_by
    assert abs(bar.weak_shift - abs(shift)) <= 0.004, bar.weak_shift
    for m in mm.members[1:]:
        assert m.status == "within tolerance" and _err(m, np.zeros(3)) <= 0.002, (m.name, m.displacement)


@pytest.mark.parametrize("per_point", [True, False], ids=["station per point", "stations only"])
def test_a_flat_bar_not_built_beside_a_flange_is_not_scanned(shared_data, per_point):
    # IFC-staal: stripstaal 37 runs along the bottom flange of an HEA180, its underside in line
    # with the flange's.  Not built, the flange's points next to its edge lie on its design
    # underside (100 of them, over a third of its face): they are the flange's, and show
    # nothing of the bar, which is "not scanned", not "within tolerance"
    from pcrecon.deviation.sample_ifc import Design, load_design, sample_design
    from pcrecon.synth.steel import simulate_steel_scan
    from pcrecon.workflows.deviation import measure_members

    full = load_design(shared_data / "ifc" / "IFC-staal.ifc")
    bar = full.elements[37]
    lo, hi = bar.vertices.min(axis=0) - 0.5, bar.vertices.max(axis=0) + 0.5
    near = [e for e in full.elements if np.all(e.vertices.min(axis=0) <= hi) and np.all(e.vertices.max(axis=0) >= lo)]
    assert bar in near and len(near) >= 6
    c = 0.5 * (lo + hi)
    stations = [[c[0] + 6 * np.cos(a), c[1] + 6 * np.sin(a), full.bounds()[0][2] + 1.6] for a in (0.3, 1.9, 3.5, 5.1)]
    built = Design(tuple(e for e in near if e is not bar), "built", "test")
    sim = simulate_steel_scan(built, seed=0, density=2500.0, n_moved=0, n_bent=0, unbuilt_fraction=0.0,
                              stations=np.array(stations), ground=False, outliers=0.0, transform=np.eye(4))
    d = Design(tuple(near), "design", "test")
    mm = measure_members(d, sample_design(d, 0.02), sim.design_xyz, tolerance=TOL, stations=sim.stations,
                         station_index=sim.station_index if per_point else None)
    i = near.index(bar)
    # the case: the scan has the flange's points on the bar's design underside (the member stage
    # may give them to the flange, whose fitted surface explains them, or leave them to the bar)
    on_bar = np.all((sim.design_xyz >= bar.vertices.min(axis=0) - 0.005)
                    & (sim.design_xyz <= bar.vertices.max(axis=0) + 0.005), axis=1)
    assert on_bar.sum() >= 50, on_bar.sum()
    assert mm.members[i].status == "not scanned", mm.members[i].as_dict()
    for k, m in enumerate(mm.members):
        if k != i:
            assert m.status == "within tolerance" and _err(m, np.zeros(3)) <= 0.002, (m.name, m.as_dict())


@pytest.mark.parametrize("per_point", [True, False], ids=["station per point", "stations only"])
def test_a_stub_not_built_is_not_scanned_when_its_neighbour_moved_into_it(shared_data, per_point):
    # IFC-staal: HEB220 44 is a short stub at the top of HEB220 76.  Not built, with 76 moved
    # 30 mm towards it along 76's axis (a direction 76's fit reports as weak: its far end is not
    # seen), the end of 76 lies inside the stub's design; those points are 76's (its fit's
    # unreported shift along that direction explains them), so the stub is "not scanned", and
    # 76 is out of tolerance
    from steel_models import box

    from pcrecon.deviation.sample_ifc import Design, load_design, sample_design
    from pcrecon.synth.steel import simulate_steel_scan
    from pcrecon.workflows.deviation import measure_members

    full = load_design(shared_data / "ifc" / "IFC-staal.ifc")
    stub, beam = full.elements[44], full.elements[76]
    lo, hi = stub.vertices.min(axis=0) - 1.0, stub.vertices.max(axis=0) + 1.0
    near = [e for e in full.elements if np.all(e.vertices.min(axis=0) <= hi) and np.all(e.vertices.max(axis=0) >= lo)]
    c0 = stub.vertices.min(axis=0) + [3.0, 0.0, -3.0]
    near.append(box("column", c0, c0 + [0.2, 0.2, 2.5], "IfcColumn"))  # (the simulator wants 3 built members)
    built = [e for e in near if e is not stub]
    c = 0.5 * (lo + hi)
    stations = [[c[0] + 6 * np.cos(a), c[1] + 6 * np.sin(a), full.bounds()[0][2] + 1.6] for a in (0.3, 1.9, 3.5, 5.1)]
    move = np.array([-0.0302, -0.0123, -0.0066])
    sim = simulate_steel_scan(Design(tuple(built), "built", "test"), seed=3, density=2500.0, n_bent=0,
                              unbuilt_fraction=0.0, stations=np.array(stations), ground=False, outliers=0.0,
                              transform=np.eye(4), moved={built.index(beam): (move, np.eye(3))})
    d = Design(tuple(near), "design", "test")
    mm = measure_members(d, sample_design(d, 0.02), sim.design_xyz, tolerance=TOL, stations=sim.stations,
                         station_index=sim.station_index if per_point else None)
    s, b = mm.members[near.index(stub)], mm.members[near.index(beam)]
    # the case: the scan has points of 76 inside the stub's design
    in_stub = np.all((sim.design_xyz >= stub.vertices.min(axis=0)) & (sim.design_xyz <= stub.vertices.max(axis=0)), axis=1)
    assert in_stub.sum() >= 15 and s.status == "not scanned", (in_stub.sum(), s.as_dict())
    assert b.status == "out of tolerance" and _err(b, move) <= 0.002, b.as_dict()
    for k, m in enumerate(mm.members):
        if near[k] is not stub and near[k] is not beam:
            assert m.status == "within tolerance" and _err(m, np.zeros(3)) <= 0.002, (m.name, m.as_dict())


def _angle_faces(leg=0.08, t=0.008, length=2.0):
    """The six long faces of an angle L leg x leg x t along x: (corner, edge along x, edge across, outward normal)."""
    ex = np.array([length, 0.0, 0.0])
    y, z = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    return [(np.zeros(3), ex, leg * y, -z), (t * z, ex, (leg - t) * y + 0 * z, z),  # horizontal leg under / over
            (leg * y, ex, t * z, y), (np.zeros(3), ex, leg * z, -y),  # its tip; the vertical leg's back
            (t * y + t * z, ex, (leg - t) * z, y), (leg * z, ex, t * y, z)]  # vertical leg's front, its tip


def _angle_cloud(rng, R, shift, stations, spacing, noise=0.0):
    pts, nrm = [], []
    for c, a, b, n in _angle_faces():
        na, nb = max(2, int(np.linalg.norm(a) / spacing)), max(2, int(np.linalg.norm(b) / spacing))
        if noise:
            u, v = rng.random(na * nb), rng.random(na * nb)
        else:
            u, v = [g.ravel() for g in np.meshgrid((np.arange(na) + 0.5) / na, (np.arange(nb) + 0.5) / nb)]
        pts.append(c + u[:, None] * a + v[:, None] * b)
        nrm.append(np.repeat(n[None], len(u), axis=0))
    p, n = np.concatenate(pts) @ R.T + shift, np.concatenate(nrm) @ R.T
    if noise:
        # a face is scanned when it faces a station
        seen = front_facing(n, p, stations=stations)
        p = p[seen] + rng.normal(0, noise, (seen.sum(), 3))
    return p, n


@pytest.mark.parametrize("shift", [(0.0, 0.0176, 0.0323), (0.0, -0.025, 0.02), (0.0, 0.03, -0.045)])
def test_angle_turned_45_degrees_moved_more_than_a_leg_thickness_is_fitted_at_its_move(shift):
    # IFC-staal's "hoeklijn bordes": an angle whose legs are at 45 degrees to the axes, moved up by
    # 32 mm, was fitted 10 mm short (the start searched one leg normal at a time and stopped in
    # the basin where a leg's scanned face lies on the design's other face of that leg)
    from pcrecon.deviation.members import fit_member
    from pcrecon.synth.steel import rotation_matrix

    rng = np.random.default_rng(3)
    R = rotation_matrix(np.array([1.0, 0.0, 0.0]), np.radians(45.0))
    stations = np.array([[1.0, -3.0, -1.0], [1.0, 3.0, -1.0], [1.0, 0.0, 4.0]])
    design_pts, design_nrm = _angle_cloud(rng, R, np.zeros(3), stations, 0.02)
    scan, _ = _angle_cloud(rng, R, np.asarray(shift), stations, 0.012, noise=0.002)
    corners = np.array([c + s * _angle_faces()[0][1] for c, _, b, _ in _angle_faces() for s in (0, 1)]) @ R.T
    fit = fit_member(scan, design_pts, design_nrm, corners, design_pts.mean(axis=0), stations=stations)
    assert _err(fit, shift) <= 0.002, (fit.displacement, fit.weak_directions)
    assert any(abs(w[0]) > 0.9 for w in fit.weak_directions)  # no end face seen: the axis is weak


def test_largest_vertex_displacement_is_the_built_pose_s():
    # a 2 m beam turned 4 mrad about its centroid and moved 6 mm along its axis: the far
    # vertices move by the turn and the shift together (the fit's rotation, not its inverse)
    from scipy.spatial.transform import Rotation

    from pcrecon.deviation.member_fit import fit_member

    rng = np.random.default_rng(0)
    lo, hi = np.zeros(3), np.array([2.0, 0.2, 0.3])
    pts, nrm = [], []
    for ax in range(3):
        for side, val in ((-1.0, lo[ax]), (1.0, hi[ax])):
            u = rng.uniform(lo, hi, (3000, 3))
            u[:, ax] = val
            n = np.zeros((3000, 3))
            n[:, ax] = side
            pts.append(u)
            nrm.append(n)
    P, N = np.concatenate(pts), np.concatenate(nrm)
    V = np.array([[x, y, z] for x in (0, 2.0) for y in (0, 0.2) for z in (0, 0.3)], float)
    c = V.mean(axis=0)
    Rb = Rotation.from_rotvec([0.0, 0.0, 0.004]).as_matrix()
    d = np.array([0.006, 0.0, 0.0])
    fit = fit_member((P - c) @ Rb.T + c + d, P, N, V, c)
    true = np.linalg.norm((V - c) @ Rb.T + c + d - V, axis=1).max()
    assert abs(fit.max_displacement - true) < 1e-6, (fit.max_displacement, true)
