"""Tests of pcrecon.manhattan.openings (seed 001, section 2.4.2).

The scenes are ray cast in this module (a union of boxes: 20 cm walls with
holes cut through them, a closed door leaf, a cabinet and a desk casting
occlusion shadows, the next room behind the door and a building outside the
windows), so these tests do not depend on pcrecon.synth.  Scenes on the synth
generator are in the second half (skipped while it has not landed).
"""

import numpy as np
import pytest

from pcrecon.errors import InvalidParameter, InvalidPointCloud
from pcrecon.manhattan.openings import detect_openings, detect_openings_detailed
from pcrecon.model import Level, WallFace

def _ray_boxes(origin, dirs, lo, hi):
    """First hit distance of rays against a union of boxes (slab method)."""
    best = np.full(len(dirs), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
    for a, b in zip(lo, hi):
        t1 = (a - origin) * inv
        t2 = (b - origin) * inv
        tmin = np.nanmax(np.minimum(t1, t2), axis=1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=1)
        hit = (tmax >= tmin) & (tmax > 0) & (tmin > 1e-6)
        best = np.where(hit & (tmin < best), tmin, best)
    return best

def _wall_x(x0, x1, y0, y1, z0, z1, holes):
    """Boxes of a wall running along x with rectangular holes (a, b, zlo, zhi)."""
    boxes = []
    cuts = sorted([x0, x1] + [h[0] for h in holes] + [h[1] for h in holes])
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b - a < 1e-9: continue
        m = 0.5 * (a + b)
        hs = [h for h in holes if h[0] < m < h[1]]
        zs = [z0]
        for h in sorted(hs, key=lambda h: h[2]):
            zs += [h[2], h[3]]
        zs.append(z1)
        for za, zb in zip(zs[::2], zs[1::2]):
            if zb - za > 1e-9:
                boxes.append(((a, y0, za), (b, y1, zb)))
    return boxes

def _swap_xy(boxes):
    return [((l[1], l[0], l[2]), (h[1], h[0], h[2])) for l, h in boxes]

def _face(p0, p1, z0, z1, normal):
    """WallFace from the two bottom ends; orders corners CCW seen from inside."""
    n = np.asarray(normal, float)
    u = np.cross([0, 0, 1.0], n)
    p0 = np.array([*p0, z0]); p1 = np.array([*p1, z0])
    if (p1 - p0) @ u < 0: p0, p1 = p1, p0
    c = np.array([p0, p1, p1 + [0, 0, z1 - z0], p0 + [0, 0, z1 - z0]])
    return c, n

def _scan_boxes(boxes, station, step_deg, rng, noise, max_range=40.0):
    """(n, 3) points of one panoramic station's scan of a union of boxes: a ray every
    ``step_deg`` in azimuth (randomly phased) and elevation (-60 to 90 degrees), range noise."""
    lo = np.array([b[0] for b in boxes], float)
    hi = np.array([b[1] for b in boxes], float)
    st = np.asarray(station, float)
    az = np.deg2rad(np.arange(0, 360, step_deg) + rng.uniform(0, step_deg))
    el = np.deg2rad(np.arange(-60, 90, step_deg))
    A, E = np.meshgrid(az, el)
    d = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], -1).reshape(-1, 3)
    with np.errstate(invalid="ignore"):  # (a ray along an axis: 0 * inf in the slab test, no hit)
        t = _ray_boxes(st, d, lo, hi)
    ok = np.isfinite(t) & (t < max_range)
    return st + d[ok] * (t[ok] + rng.normal(0, noise, ok.sum()))[:, None]

def _room_faces(L, W, H, south_y=0.0):
    """The four wall faces of an L x W x H room with its south-west floor corner at the origin
    (``south_y`` < 0: the south face set inside the wall, behind its surface)."""
    faces = []
    for i, (p0, p1, nrm) in enumerate([((0, south_y), (L, south_y), (0, 1, 0)), ((L, 0), (L, W), (-1, 0, 0)),
                                        ((L, W), (0, W), (0, -1, 0)), ((0, W), (0, 0), (1, 0, 0))]):
        c, n = _face(p0, p1, 0.0, H, nrm)
        faces.append(WallFace(i, c, n))
    return tuple(faces)

def _office(seed=0, step_deg=0.3, noise=0.002, stations=((3.0, 2.0, 1.5), (1.6, 3.0, 1.4))):
    L, W, H, T = 6.0, 4.0, 3.0, 0.2
    door = (1.0, 1.9, 0.0, 2.1); win = (3.0, 4.5, 0.9, 2.1); closed = (4.9, 5.8, 0.0, 2.1)
    nwin = (2.0, 3.2, 1.0, 2.2)
    boxes = []
    boxes += [((-6, -6, -T), (12, 10, 0.0))]                              # floor + ground
    boxes += [((-T, -T, H), (L + T, W + T, H + T))]                        # ceiling
    boxes += _wall_x(-T, L + T, -T, 0.0, 0.0, H, [door, win, closed])       # south wall
    boxes += [((closed[0], -0.07, 0.0), (closed[1], -0.03, closed[3]))]    # closed leaf
    boxes += _wall_x(-T, L + T, W, W + T, 0.0, H, [nwin])                   # north wall
    boxes += _swap_xy(_wall_x(-T, W + T, -T, 0.0, 0.0, H, []))               # west wall
    boxes += _swap_xy(_wall_x(-T, W + T, L, L + T, 0.0, H, []))              # east wall
    boxes += [((5.3, 1.0, 0.0), (5.9, 2.2, 1.95))]                         # cabinet near east wall
    boxes += [((0.5, 3.2, 0.72), (1.7, 3.9, 0.75)), ((2.0, 3.3, 0.0), (2.6, 3.9, 0.7))]  # desk + drawer
    boxes += [((-6, -3.2, 0.0), (12, -3.0, 3.0))]                          # next room's far wall
    boxes += [((-6, 12.0, 0.0), (12, 12.5, 8.0))]                          # building outside
    lo = np.array([b[0] for b in boxes], float); hi = np.array([b[1] for b in boxes], float)
    rng = np.random.default_rng(seed)
    pts = []
    for st in stations:
        st = np.asarray(st, float)
        az = np.deg2rad(np.arange(0, 360, step_deg) + rng.uniform(0, step_deg))
        el = np.deg2rad(np.arange(-60, 90, step_deg))
        A, E = np.meshgrid(az, el)
        d = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], -1).reshape(-1, 3)
        for ch in np.array_split(np.arange(len(d)), 8):
            t = _ray_boxes(st, d[ch], lo, hi)
            ok = np.isfinite(t) & (t < 60)
            r = t[ok] + rng.normal(0, noise, ok.sum())
            pts.append(st + d[ch][ok] * r[:, None])
    pts = np.concatenate(pts)
    faces = []
    for i, (p0, p1, nrm) in enumerate([((0, 0), (L, 0), (0, 1, 0)), ((L, 0), (L, W), (-1, 0, 0)),
                                        ((L, W), (0, W), (0, -1, 0)), ((0, W), (0, 0), (1, 0, 0))]):
        c, n = _face(p0, p1, 0.0, H, nrm)
        faces.append(WallFace(i, c, n))
    levels = (Level("floor", 0.0, ()), Level("ceiling", H, ()))
    truth = [("door", 0, door), ("window", 0, win), ("window", 2, nwin)]
    return pts, tuple(faces), levels, truth


def _truth_corners(faces, truth):
    """Ground-truth opening corners (4, 3) in the same ordering as the faces."""
    out = []
    for kind, wid, (a, b, z0, z1) in truth:
        c = np.asarray(faces[wid].corners)
        u = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
        # a, b are world x (south/north walls) positions; map to the face frame
        axis = 0 if abs(u[0]) > 0.5 else 1
        pa = c[0].copy(); pa[axis] = a
        pb = c[0].copy(); pb[axis] = b
        if (pb - pa) @ u < 0:
            pa, pb = pb, pa
        corners = np.array([pa + [0, 0, z0], pb + [0, 0, z0], pb + [0, 0, z1], pa + [0, 0, z1]])
        corners[:, 2] = [z0, z0, z1, z1]
        out.append((kind, wid, corners))
    return out


def _match(found, truth_corners, tol=0.10):
    """Pairs (found opening, truth) matched on wall and corners; kinds are compared by the caller."""
    pairs, used = [], set()
    for kind, wid, tc in truth_corners:
        best, bd = None, np.inf
        for i, o in enumerate(found):
            if i in used or o.wall_id != wid:
                continue
            dist = np.linalg.norm(np.asarray(o.corners) - tc, axis=1).max()
            if dist < bd:
                best, bd = i, dist
        if best is not None and bd < tol:
            used.add(best)
            pairs.append((found[best], kind, tc))
    return pairs


@pytest.fixture(scope="module")
def office():
    pts, faces, levels, truth = _office()
    res = detect_openings_detailed(pts, faces, levels)
    return pts, faces, levels, _truth_corners(faces, truth), res


def test_every_door_and_window_of_the_office_is_found_with_the_right_kind(office):
    _, _, _, truth, res = office
    pairs = _match(res.openings, truth)
    recall = len(pairs) / len(truth)
    precision = len(pairs) / max(len(res.openings), 1)
    assert recall == 1.0 and precision == 1.0, [(o.kind, o.wall_id, o.corners.round(2)) for o in res.openings]
    for o, kind, _ in pairs:
        assert o.kind == kind


def test_opening_corners_lie_within_two_centimetres_of_the_truth(office):
    _, _, _, truth, res = office
    errors = [np.linalg.norm(np.asarray(o.corners) - tc, axis=1) for o, _, tc in _match(res.openings, truth)]
    errors = np.concatenate(errors)
    assert errors.max() < 0.02, errors
    assert np.sqrt(np.mean(errors**2)) < 0.01, errors


def test_corners_keep_the_ordering_of_their_wall_face(office):
    _, faces, _, _, res = office
    for o in res.openings:
        f = faces[o.wall_id]
        c = np.asarray(o.corners)
        fc = np.asarray(f.corners)
        u = fc[1] - fc[0]
        assert (c[1] - c[0]) @ u > 0  # bottom-left -> bottom-right along the face
        assert c[3, 2] > c[0, 2] and c[2, 2] > c[1, 2]
        # on the face plane
        assert np.abs((c - fc[0]) @ np.asarray(f.normal)).max() < 1e-9


def test_door_reaches_the_floor_and_window_sill_is_above_it(office):
    _, _, _, _, res = office
    doors = [o for o in res.openings if o.kind == "door"]
    windows = [o for o in res.openings if o.kind == "window"]
    assert len(doors) == 1 and len(windows) == 2
    assert doors[0].sill == pytest.approx(0.0, abs=1e-9)
    assert doors[0].height == pytest.approx(2.1, abs=0.02)
    assert min(w.sill for w in windows) > 0.8


def test_closed_door_leaf_is_wall_not_an_opening(office):
    _, faces, _, _, res = office
    # the closed door is at x in [4.9, 5.8] of the south wall (face 0); face 0 runs
    # along -x from x = 6, so its s range is [0.2, 1.1]: the leaf fills it, no candidate
    for c in res.candidates:
        if c.wall_id == 0:
            assert c.s[1] < 0.2 or c.s[0] > 1.1, c
    for o in res.openings:
        xs = np.asarray(o.corners)[:, 0]
        assert not (o.wall_id == 0 and xs.min() > 4.7), o.corners


def test_occlusion_shadow_of_the_cabinet_is_rejected_as_nothing_is_seen_through_it(office):
    _, _, _, _, res = office
    shadows = [c for c in res.candidates if c.wall_id == 1 and not c.accepted]
    assert shadows, "the cabinet in front of the east wall must leave an empty region"
    big = max(shadows, key=lambda c: (c.s[1] - c.s[0]) * (c.t[1] - c.t[0]))
    assert "occlusion shadow" in big.reason
    assert big.t[1] - big.t[0] > 1.5  # tall, reaches the floor: it would pass as a door
    assert not [o for o in res.openings if o.wall_id == 1]


def test_without_the_seen_through_test_the_cabinet_shadow_would_be_a_false_door(office):
    pts, faces, levels, _, _ = office
    found = detect_openings(pts, faces, levels, {"min_behind_support": 0.0})
    assert [o for o in found if o.wall_id == 1 and o.kind == "door"]


def test_parameters_are_chosen_from_the_data_and_reported(office):
    _, _, _, _, res = office
    p = res.parameters
    assert p["buffer"] == 0.20
    for wid in range(4):
        assert 0.015 <= p["grid"][wid] <= 0.05
        assert abs(p["surface_offset"][wid]) < 0.005
        assert 0.0005 < p["noise_sigma"][wid] < 0.005  # 2 mm range noise


def test_openings_are_found_in_any_orientation_of_the_walls(office):
    pts, faces, levels, truth, res = office
    a = np.deg2rad(33.0)
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    sub = pts[::2] @ R.T + [100.0, -50.0, 3.0]
    faces_r = tuple(WallFace(f.id, np.asarray(f.corners) @ R.T + [100.0, -50.0, 3.0], R @ f.normal) for f in faces)
    levels_r = tuple(Level(lv.kind, lv.elevation + 3.0, ()) for lv in levels)
    found = detect_openings(sub, faces_r, levels_r)
    truth_r = [(k, w, c @ R.T + [100.0, -50.0, 3.0]) for k, w, c in truth]
    pairs = _match(found, truth_r)
    assert len(pairs) == len(truth) == len(found)
    err = np.concatenate([np.linalg.norm(np.asarray(o.corners) - tc, axis=1) for o, _, tc in pairs])
    assert err.max() < 0.02


def test_a_door_across_two_coplanar_faces_is_found_once(office):
    pts, faces, levels, truth, _ = office
    # split the south face at x = 1.45, through the middle of the door
    c = np.asarray(faces[0].corners)
    cut = c[0].copy(); cut[0] = 1.45
    left = np.array([c[0], cut, cut + [0, 0, 3.0], c[3]])
    right = np.array([cut, c[1], c[2], cut + [0, 0, 3.0]])
    split = (WallFace(0, left, faces[0].normal), WallFace(4, right, faces[0].normal)) + faces[1:]
    found = detect_openings(pts, split, levels)
    doors = [o for o in found if o.kind == "door"]
    assert len(doors) == 1
    assert np.linalg.norm(np.asarray(doors[0].corners) - truth[0][2], axis=1).max() < 0.02


def test_no_points_gives_no_openings_and_bad_points_raise():
    f = WallFace(0, np.array([[0, 0, 0], [1, 0, 0], [1, 0, 2], [0, 0, 2.0]]), np.array([0, 1.0, 0]))
    assert detect_openings(np.zeros((0, 3)), (f,), ()) == ()
    with pytest.raises(InvalidPointCloud):
        detect_openings(np.zeros((5, 2)), (f,), ())
    with pytest.raises(InvalidPointCloud):
        detect_openings(np.full((5, 3), np.nan), (f,), ())
    with pytest.raises(InvalidParameter):
        detect_openings(np.zeros((5, 3)), (f,), (), {"grid": -1})
    with pytest.raises(InvalidParameter):
        detect_openings(np.zeros((5, 3)), (f,), (), {"no_such_parameter": 1})
    with pytest.raises(InvalidParameter):
        detect_openings(np.zeros((5, 3)), (f,), (), {"sides": "hough"})


def _same(a, b, tol=1e-9):
    assert len(a.openings) == len(b.openings)
    for x, y in zip(a.openings, b.openings):
        assert x.kind == y.kind and x.wall_id == y.wall_id
        assert np.abs(np.asarray(x.corners) - np.asarray(y.corners)).max() <= tol
    assert [(c.wall_id, c.accepted, c.reason) for c in a.candidates] == \
        [(c.wall_id, c.accepted, c.reason) for c in b.candidates]


def test_columns_give_the_same_openings_as_the_point_array(office):
    pts, faces, levels, _, res = office
    cols = tuple(np.ascontiguousarray(pts[:, k]) for k in range(3))
    _same(res, detect_openings_detailed(None, faces, levels, columns=cols))
    # strided views and float32 columns are read too (float32: rounded coordinates)
    _same(res, detect_openings_detailed(None, faces, levels, columns=(pts[:, 0], pts[:, 1], pts[:, 2])))
    r32 = detect_openings_detailed(pts.astype(np.float32), faces, levels)
    _same(res, r32, tol=1e-3)


def test_result_does_not_depend_on_chunks_threads_or_far_points(office, monkeypatch):
    from pcrecon.manhattan.openings import index as mod  # the chunking and threads

    pts, faces, levels, _, res = office
    # far points (another building, an outlier cloud) are never selected
    rng = np.random.default_rng(5)
    far = rng.uniform(-50, 50, (50_000, 3)) + [200.0, 0.0, 0.0]
    mixed = np.concatenate([far[:20_000], pts, far[20_000:]])
    monkeypatch.setattr(mod, "CHUNK", 1 << 13)
    monkeypatch.setattr(mod, "SUB", 1 << 11)
    _same(res, detect_openings_detailed(mixed, faces, levels))
    monkeypatch.setattr(mod, "workers", lambda: 1)
    _same(res, detect_openings_detailed(pts[::-1].copy(), faces, levels))


def test_bad_columns_raise(office):
    pts, faces, levels, _, _ = office
    x, y, z = (np.ascontiguousarray(pts[:100, k]) for k in range(3))
    with pytest.raises(InvalidPointCloud):
        detect_openings(None, faces, levels, columns=(x, y, z[:-1]))
    with pytest.raises(InvalidPointCloud):
        detect_openings(None, faces, levels, columns=(x, y))
    with pytest.raises(InvalidParameter):
        detect_openings(pts, faces, levels, columns=(x, y, z))
    bad = y.copy()
    bad[57] = np.inf
    with pytest.raises(InvalidPointCloud):
        detect_openings(None, faces, levels, columns=(x, bad, z))
    big = pts.copy()
    big[len(big) // 2, 2] = np.nan  # in the middle of a chunk
    with pytest.raises(InvalidPointCloud):
        detect_openings(big, faces, levels)


# --------------------------------------------------------------------------- synth scenes
# Ground-truth wall faces from pcrecon.synth, so these measure the opening stage alone
# (independent of the reconstruction core).  Default scan density of each scene.


def _synth_case(name, seed=0, step_deg=None, **kw):
    synth = pytest.importorskip("pcrecon.synth")
    scene = synth.SCENES[name](seed=seed, **kw)
    cloud, gt = synth.scan(scene, seed=seed, step_deg=step_deg)
    res = detect_openings_detailed(cloud.xyz, gt.wall_faces, gt.levels)
    return cloud, gt, res


def _corner_errors(gt, res, pairs):
    return np.concatenate(
        [np.linalg.norm(np.asarray(res.openings[fj].corners) - np.asarray(gt.openings[ti].corners), axis=1)
         for ti, fj, _ in pairs]
    )


@pytest.fixture(scope="module")
def synth_office():
    return _synth_case("office", seed=0)


@pytest.fixture(scope="module")
def synth_hallway():
    return _synth_case("hallway", seed=1)


def test_synth_office_openings_have_precision_and_recall_one_with_the_right_kind(synth_office):
    _, gt, res = synth_office
    m = gt.match_openings(res.openings, tol=0.10)
    assert len(gt.openings) >= 3
    assert m["recall"] == 1.0 and m["precision"] == 1.0 and m["kind_errors"] == 0, m


def test_synth_office_opening_corners_are_within_two_centimetres(synth_office):
    _, gt, res = synth_office
    err = _corner_errors(gt, res, gt.match_openings(res.openings)["pairs"])
    assert err.max() < 0.02, err
    assert np.sqrt(np.mean(err**2)) < 0.01


def test_synth_office_closed_door_and_clutter_shadows_are_not_openings(synth_office):
    _, gt, res = synth_office
    assert len(gt.closed_doors) == 1
    closed = np.asarray(gt.closed_doors[0].corners)
    for o in res.openings:
        assert np.linalg.norm(np.asarray(o.corners) - closed, axis=1).mean() > 0.3
    # the clutter leaves empty regions that were examined and rejected as shadows
    assert any("occlusion shadow" in c.reason for c in res.candidates)


def test_synth_hallway_doors_are_all_found_within_two_centimetres(synth_hallway):
    _, gt, res = synth_hallway
    m = gt.match_openings(res.openings, tol=0.10)
    assert sum(o.kind == "door" for o in gt.openings) >= 5
    assert m["recall"] == 1.0 and m["precision"] == 1.0 and m["kind_errors"] == 0, m
    err = _corner_errors(gt, res, m["pairs"])
    assert err.max() < 0.02, err


def test_synth_hallway_with_frames_and_rooms_behind_the_doors():
    """Frames set into the holes and offices seen through the doors: still the structural holes."""
    _, gt, res = _synth_case("hallway", seed=0, frames=True, rooms_behind=True)
    m = gt.match_openings(res.openings, tol=0.10)
    assert m["recall"] == 1.0 and m["precision"] == 1.0 and m["kind_errors"] == 0, m
    err = _corner_errors(gt, res, m["pairs"])
    assert err.max() < 0.02, err


def test_synth_stairway_door_on_the_upper_landing_is_a_door():
    _, gt, res = _synth_case("stairway", seed=0, step_deg=0.4)
    m = gt.match_openings(res.openings, tol=0.10)
    assert m["recall"] == 1.0 and m["precision"] == 1.0 and m["kind_errors"] == 0, m
    doors = sorted((o for o in res.openings if o.kind == "door"), key=lambda o: o.sill)
    assert len(doors) == 2
    ground = min(lv.elevation for lv in gt.levels if lv.kind == "floor")
    # the upper door stands on the upper landing, 12 risers of 17.5 cm above the ground floor
    assert doors[0].sill - ground == pytest.approx(0.0, abs=1e-6)
    assert doors[1].sill - ground == pytest.approx(12 * 0.175, abs=0.005)


def test_end_to_end_build_of_the_synth_office_finds_every_opening(tmp_path):
    """Through the whole reconstruction (pcrecon.workflows.build), not ground-truth faces."""
    synth = pytest.importorskip("pcrecon.synth")
    build = pytest.importorskip("pcrecon.workflows.build").build
    cloud, gt = synth.scan(synth.office(seed=0), seed=0, step_deg=0.35)
    model = build(cloud, outdir=tmp_path / "office_bim", ifc=False)
    m = gt.match_openings(model.openings, tol=0.10)
    assert m["recall"] == 1.0 and m["precision"] == 1.0 and m["kind_errors"] == 0, m
    err = np.concatenate([np.linalg.norm(np.asarray(model.openings[fj].corners) - np.asarray(gt.openings[ti].corners),
                                         axis=1) for ti, fj, _ in m["pairs"]])
    assert err.max() < 0.02, err
    # every output of the exporters is there, and the report lists the openings
    import json

    out = tmp_path / "office_bim"
    assert {"model.obj", "wireframe.dxf", "plan.png", "report.json"} <= {p.name for p in out.iterdir()}
    rep = json.loads((out / "report.json").read_text())
    assert [o["kind"] for o in rep["openings"]] == [o.kind for o in model.openings]


def test_a_params_object_and_its_dict_give_the_same_openings(office):
    from pcrecon.manhattan.openings import OpeningParams

    pts, faces, levels, _, res = office
    _same(res, detect_openings_detailed(pts, faces, levels, OpeningParams()))
    p = OpeningParams(sides="surface")
    a = detect_openings_detailed(pts, faces, levels, p)
    _same(a, detect_openings_detailed(pts, faces, levels, p.to_dict()))
    assert a.parameters["sides"] == "surface" and res.parameters["sides"] == "auto"
