"""Line frames from edges (seed 000): features, clustering, metric, ground truth, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pcrecon.edges.candidates import edge_candidates
from pcrecon.edges.cluster import dbscan
from pcrecon.edges.evaluate import segment_scores
from pcrecon.edges.features import pca_features
from pcrecon.edges.lines import dominant_directions, fit_segments, merge_collinear
from pcrecon.edges.pipeline import EdgeParams, extract_edges
from pcrecon.errors import InvalidParameter, InvalidPointCloud
from pcrecon.synth.edges import box_union_edges, case_a, scan


def _grid_plane(n=40, step=0.02, z=0.0):
    u = np.arange(n) * step
    X, Y = np.meshgrid(u, u, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z)])


def test_pca_features_are_flat_inside_a_plane_and_curved_on_a_crease():
    floor = _grid_plane()
    wall = _grid_plane()[:, [2, 1, 0]]  # x = 0 plane, z up
    wall = wall[wall[:, 2] > 0]
    xyz = np.concatenate([floor, wall])
    f = pca_features(xyz, k=10)
    inside = np.flatnonzero((np.abs(xyz[:, 0] - 0.4) < 0.05) & (np.abs(xyz[:, 1] - 0.4) < 0.05)
                            & (xyz[:, 2] == 0))
    crease = np.flatnonzero((np.abs(xyz[:, 0]) < 1e-9) & (xyz[:, 2] == 0)
                            & (xyz[:, 1] > 0.1) & (xyz[:, 1] < 0.7))
    assert f.curvature[inside].max() < 1e-6
    assert np.allclose(np.abs(f.normals[inside, 2]), 1.0, atol=1e-6)
    assert f.verticality[inside].max() < 1e-6
    assert f.curvature[crease].min() > 0.02
    assert f.anisotropy[crease].max() < f.anisotropy[inside].min()
    # the paper's mean thresholds select the crease and nothing from the plane interior
    c = edge_candidates(f, mode="mean")
    assert c.mask[crease].all() and not c.mask[inside].any()


def test_pca_features_reject_too_few_points_and_small_k():
    with pytest.raises(InvalidPointCloud):
        pca_features(np.zeros((5, 3)), k=10)
    with pytest.raises(InvalidParameter):
        pca_features(np.zeros((50, 3)), k=2)


def test_dbscan_without_sklearn_gives_the_same_clusters_as_sklearn():
    rng = np.random.default_rng(3)
    xyz = np.concatenate([rng.normal(0, 0.04, (600, 3)), rng.normal(1, 0.04, (400, 3)),
                          rng.uniform(-1, 2, (150, 3))])
    a = dbscan(xyz, 0.05, 4)
    b = dbscan(xyz, 0.05, 4, backend="sklearn")
    assert (a == b).all()
    assert set(np.unique(a)) >= {-1, 0, 1}
    assert (a[:600] == 0).mean() > 0.95 and (a[600:1000] == 1).mean() > 0.95


def test_segment_metric_matches_within_five_centimetres_over_half_the_length():
    g = np.array([[[0, 0, 0], [2, 0, 0]]], float)
    near = np.array([[[0, 0.04, 0], [2, 0.04, 0]]], float)
    far = np.array([[[0, 0.06, 0], [2, 0.06, 0]]], float)
    short = np.array([[[0, 0, 0], [0.8, 0, 0]]], float)  # covers 40 % of the truth
    assert segment_scores(near, g).f1 == 1.0
    assert segment_scores(far, g).f1 == 0.0
    assert segment_scores(short, g).recall == 0.0
    # one-to-one: a duplicate costs precision
    s = segment_scores(np.concatenate([near, near]), g)
    assert (s.tp, s.fp, s.fn) == (1, 1, 0) and s.precision == 0.5


def test_a_single_box_has_exactly_its_twelve_edges():
    e = box_union_edges(np.array([[[0, 0, 0], [1, 2, 3]]], float))
    assert len(e) == 12
    lengths = np.sort(np.linalg.norm(e[:, 1] - e[:, 0], axis=1))
    assert np.allclose(lengths, [1] * 4 + [2] * 4 + [3] * 4)


def test_two_touching_boxes_merge_their_shared_face_away():
    # an L-shaped union: the shared face leaves no edge, the re-entrant corner does
    e, faces, concave = box_union_edges(np.array([[[0, 0, 0], [2, 1, 1]], [[0, 1, 0], [1, 2, 1]]]),
                                        return_faces=True)
    assert concave.sum() == 1
    c = e[concave][0]
    assert np.allclose(sorted(c[:, 2]), [0, 1]) and np.allclose(c[0, :2], [1, 1])
    assert len(e) == 18  # an L-prism: 6 vertical + 2 x 6 outline edges


def test_line_fitting_finds_the_two_sides_of_a_corner_and_snaps_them():
    rng = np.random.default_rng(0)
    a = np.column_stack([rng.uniform(0, 1.5, 300), rng.normal(0, 0.005, 300), rng.normal(0, 0.005, 300)])
    b = np.column_stack([rng.normal(0, 0.005, 200), rng.uniform(0, 1.0, 200), rng.normal(0, 0.005, 200)])
    xyz = np.concatenate([a, b])
    segs = fit_segments(xyz, np.zeros(len(xyz), int), axes=np.eye(3), tol=0.03, min_length=0.3)
    segs = merge_collinear(segs, tol=0.03)
    assert len(segs) == 2
    lengths = sorted(s.length for s in segs)
    assert abs(lengths[0] - 1.0) < 0.06 and abs(lengths[1] - 1.5) < 0.06
    assert all(s.snapped for s in segs)


def test_dominant_directions_follow_a_rotated_manhattan_scan():
    th = np.radians(27.0)
    n = np.array([[np.cos(th), np.sin(th), 0], [-np.sin(th), np.cos(th), 0], [0, 0, 1.0]])
    normals = np.repeat(n, 200, axis=0)
    axes = dominant_directions(normals, np.ones(len(normals)))
    assert axes is not None
    assert np.allclose(np.abs(axes @ n.T).max(axis=1), 1.0, atol=1e-6)


def test_pipeline_rejects_bad_parameters_and_clouds():
    with pytest.raises(InvalidParameter):
        extract_edges(np.zeros((100, 3)), EdgeParams(voxel=-1.0))
    with pytest.raises(InvalidParameter):
        extract_edges(np.zeros((100, 3)), EdgeParams(mode="median"))
    with pytest.raises(InvalidPointCloud):
        extract_edges(np.zeros((10, 3)))
    bad = np.zeros((100, 3))
    bad[3, 1] = np.nan
    with pytest.raises(InvalidPointCloud):
        extract_edges(bad)


@pytest.fixture(scope="module")
def small_scan(tmp_path_factory):
    from pcrecon.io import write

    sc = case_a()
    cloud = scan(sc, 50_000, seed=1)
    path = tmp_path_factory.mktemp("edges") / "case_a.laz"
    write(path, cloud)
    return sc, cloud, path


def test_edges_command_writes_dxf_json_ply_png_with_the_same_segments(small_scan, tmp_path):
    import ezdxf

    from pcrecon.cli import main
    from pcrecon.io import read

    sc, cloud, path = small_scan
    out = tmp_path / "out"
    args = ["edges", str(path), "-o", str(out)]
    for s in sc.scanners:
        args.append("--scanner=" + ",".join(f"{v:.3f}" for v in s))
    args.append("--crop=" + ",".join(f"{v:.3f}" for v in sc.crop.ravel()))
    assert main(args) == 0
    payload = json.loads((out / "segments.json").read_text())
    segs = payload["segments"]
    assert len(segs) >= 10
    lines = list(ezdxf.readfile(out / "edges.dxf").modelspace().query("LINE"))
    assert len(lines) == len(segs)
    layers = {ln.dxf.layer for ln in lines}
    assert layers <= {f"EDGES_{t}_{k}" for t in ("CREASE", "BOUNDARY")
                      for k in ("VERTICAL", "HORIZONTAL", "OBLIQUE")}
    assert "EDGES_CREASE_VERTICAL" in layers and "EDGES_BOUNDARY_HORIZONTAL" in layers
    # the layer agrees with the JSON record of the same line
    by_end = {tuple(np.round(s["p0"], 6)): s for s in segs}
    for ln in lines:
        rec = by_end[tuple(np.round(ln.dxf.start, 6))]
        assert ln.dxf.layer == f"EDGES_{rec['edge_type'].upper()}_{rec['kind'].upper()}"
    p0 = np.array([lines[0].dxf.start, lines[0].dxf.end])
    assert any(np.allclose(p0, [s["p0"], s["p1"]], atol=1e-6) for s in segs)
    pts = read(out / "edge_points.ply")
    assert len(pts) == payload["n_edge_points"]
    assert {"curvature", "anisotropy", "cluster", "boundary_point"} <= set(pts.attributes)
    assert (out / "edges.png").stat().st_size > 10_000
    # the wall-ceiling edge along the featured wall (5 m, y = 4, z = 2.7) is one line
    top = [s for s in segs if s["kind"] == "horizontal" and s["length"] > 4.0
           and abs(s["p0"][1] - 4.0) < 0.05 and abs(s["p0"][2] - 2.7) < 0.05]
    assert len(top) == 1


def test_edges_dxf_is_byte_identical_when_the_command_runs_again(small_scan, tmp_path):
    # ezdxf writes the clock and random GUIDs in the header and its CLASS entries in set
    # order (hash seeds 0 and 4 differ): two runs, each in its own interpreter, same bytes
    import os
    import subprocess
    import sys
    from pathlib import Path

    sc, _, path = small_scan
    root = str(Path(__file__).resolve().parents[1])
    out = []
    for seed in ("0", "4"):
        d = tmp_path / f"h{seed}"
        args = [sys.executable, "-m", "pcrecon.cli", "edges", str(path), "-o", str(d), "--no-png"]
        args += ["--scanner=" + ",".join(f"{v:.3f}" for v in s) for s in sc.scanners]
        subprocess.run(args, check=True, capture_output=True, cwd=root,
                       env={**os.environ, "PYTHONHASHSEED": seed, "PYTHONPATH": root})
        out.append((d / "edges.dxf").read_bytes())
    assert b"LINE" in out[0] and out[0] == out[1]


def test_edges_command_fails_cleanly_on_bad_input(small_scan, tmp_path, capsys):
    from pcrecon.cli import main

    _, _, path = small_scan
    assert main(["edges", str(tmp_path / "missing.laz")]) == 2
    assert main(["edges", str(path), "--voxel", "0"]) == 2
    assert main(["edges", str(path), "--scanner", "1,2"]) == 2
    assert main(["edges", str(path), "--crop=0,0,0,-1,1,1"]) == 2
    bad = tmp_path / "bad.ply"
    bad.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2\n")
    assert main(["edges", str(bad), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("pcrecon-ifc: error:") == 5
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("method", ["fast", "alpha"])
def test_alpha_refinement_keeps_an_edge_band_and_drops_stray_points(method):
    from pcrecon.edges.refine import refine_clusters

    rng = np.random.default_rng(2)
    band = np.column_stack([rng.uniform(0, 1, 300), rng.uniform(0, 0.04, 300), rng.uniform(0, 0.04, 300)])
    stray = np.array([[0.5, 0.6, 0.5], [2.0, 2.0, 2.0]])
    xyz = np.concatenate([band, stray])
    labels = np.zeros(len(xyz), np.int64)
    out = refine_clusters(xyz, labels, alpha=0.08, method=method)
    assert (out[-2:] == -1).all()
    assert (out[:300] == 0).mean() > 0.6  # the band survives (alpha: its hull points)


def test_a_floor_with_walls_in_every_direction_is_not_manhattan():
    rng = np.random.default_rng(5)
    floor = np.tile([0.0, 0.0, 1.0], (2000, 1))
    az = rng.uniform(0, 2 * np.pi, 600)
    walls = np.column_stack([np.cos(az), np.sin(az), np.zeros_like(az)])
    assert dominant_directions(np.concatenate([floor, walls]), np.ones(2600)) is None


def test_e57_scan_poses_give_the_scanner_positions(shared_data):
    from pcrecon.workflows.edges import e57_stations

    st = e57_stations(shared_data / "scans" / "pumpAVisualReferenceImage.e57")
    assert st is not None and st.shape == (1, 3) and np.isfinite(st).all()
    # a PCD's VIEWPOINT is its station (PCL's real room scans: the scanner at the origin,
    # tests/test_stations_scan.py); a text file stores none
    np.testing.assert_array_equal(e57_stations(shared_data / "scans" / "room_scan1.pcd"), [[0.0, 0.0, 0.0]])
    assert e57_stations(shared_data / "scans" / "scan000_m_zup.xyz") is None
