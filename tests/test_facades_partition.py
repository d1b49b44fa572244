"""Footprints and Regions of Influence (seed 004, section 4.1)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, Polygon, box

from pcrecon.errors import CorruptFile, InputFileNotFound, MissingDependency, UnsupportedFormat
from pcrecon.facades.footprints import make_footprints, read_footprints, write_geojson
from pcrecon.facades.partition import assign_points, compute_regions
from pcrecon.geometry.polygons import points_in_polygon


def _scene():
    return make_footprints([box(0, 0, 10, 10), box(20, 0, 30, 10), box(0, 20, 10, 30),
                            box(10, 20, 18, 28), Point(25, 25).buffer(4)])


def test_regions_of_influence_tile_the_domain_without_gaps_or_overlaps():
    fs = _scene()
    R = compute_regions(fs, xy=np.array([[-10.0, -10], [40, 40]]))
    total = sum(p.area for p in R.polygons)
    assert total == pytest.approx(R.domain.area, rel=1e-6)
    for i in range(len(R)):
        for j in range(i + 1, len(R)):
            assert R.polygons[i].intersection(R.polygons[j]).area < 1e-6
    # every footprint lies inside the RoI that names it
    for k, b in enumerate(R.buildings):
        for fi in b:
            assert R.polygons[k].buffer(1e-6).contains(fs.footprints[fi].polygon)


def test_touching_footprints_share_one_region_and_separate_ones_do_not():
    R = compute_regions(_scene(), xy=np.array([[-10.0, -10], [40, 40]]))
    assert sorted(R.buildings) == [(0,), (1,), (2, 3), (4,)]


def test_points_between_two_buildings_go_to_the_nearer_one():
    fs = make_footprints([box(0, 0, 10, 10), box(20, 0, 30, 10)])
    R = compute_regions(fs, xy=np.array([[-5.0, -5], [35, 15]]))
    a = R.buildings.index((0,))
    b = R.buildings.index((1,))
    pts = np.array([[11.0, 5], [13, 2], [14.2, 8], [15.8, 5], [17, 3], [19, 9]])
    roi = assign_points(pts, R)
    assert roi.tolist() == [a, a, a, b, b, b]
    # points inside a footprint belong to its region
    assert assign_points(np.array([[5.0, 5], [25, 5]]), R).tolist() == [a, b]


def test_point_in_polygon_with_holes_matches_shapely(rng):
    outer = Point(0, 0).buffer(10, quad_segs=32)
    poly = Polygon(outer.exterior.coords, [box(-5, -5, -1, 5).exterior.coords,
                                           Point(4, 2).buffer(2).exterior.coords])
    xy = rng.uniform(-11, 11, (50000, 2))
    ours = points_in_polygon(xy, poly)
    ref = shapely.contains_xy(poly, xy[:, 0], xy[:, 1])
    on_edge = shapely.distance(shapely.points(xy), poly.boundary) < 1e-9
    assert np.array_equal(ours[~on_edge], ref[~on_edge])
    assert ours.sum() > 10000  # the test exercises both outcomes
    assert not ours[(np.abs(xy[:, 0] + 3) < 1.5) & (np.abs(xy[:, 1]) < 4)].any()  # in the hole


def test_no_footprints_give_one_region_covering_every_point(rng):
    xy = rng.uniform(0, 50, (1000, 2))
    R = compute_regions(None, xy=xy)
    assert len(R) == 1
    assert (assign_points(xy, R) == 0).all()


# (shapely warns about the NaN rings this test feeds it on purpose)
@pytest.mark.filterwarnings("ignore:invalid value encountered in linearrings:RuntimeWarning")
def test_invalid_footprints_are_repaired_or_reported_never_crash():
    bowtie = Polygon([(0, 0), (10, 10), (10, 0), (0, 10)])
    sliver = box(0, 0, 10, 0.01)
    nan = np.array([[0, 0], [np.nan, 1], [1, 1]])
    two = np.array([[0.0, 0], [1, 1]])
    fs = make_footprints([bowtie, sliver, nan, two, Point(0, 0), box(50, 50, 60, 60)])
    assert len(fs) >= 2  # the bowtie becomes two triangles, the box survives
    text = " | ".join(fs.problems)
    for word in ("invalid", "sliver", "non-finite", ">= 3 vertices", "not a polygon"):
        assert word in text
    assert all(f.polygon.is_valid for f in fs.footprints)
    # and the partition copes with the repaired set
    R = compute_regions(fs, xy=np.array([[-5.0, -5], [70, 70]]))
    assert sum(p.area for p in R.polygons) == pytest.approx(R.domain.area, rel=1e-6)


def test_overlapping_footprints_are_reported_and_merged():
    fs = make_footprints([box(0, 0, 10, 10), box(9, 0, 19, 10), box(40, 0, 50, 10)])
    assert any("overlap" in p for p in fs.problems)
    R = compute_regions(fs, xy=np.array([[-5.0, -5], [60, 20]]))
    assert sorted(R.buildings) == [(0, 1), (2,)]


def test_footprint_files_geojson_csv_and_wkt_read_the_same_polygons(tmp_path):
    polys = [box(0, 0, 10, 8), Point(30, 5).buffer(4)]
    fs = make_footprints(polys)
    write_geojson(tmp_path / "f.geojson", fs)
    rows = ["id,polygon"] + [f'{i},"{json.dumps(np.asarray(p.exterior.coords).tolist())}"'
                             for i, p in enumerate(polys)]
    (tmp_path / "f.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "f.wkt").write_text("\n".join(p.wkt for p in polys) + "\n")
    for ext in ("geojson", "csv", "wkt"):
        got = read_footprints(tmp_path / f"f.{ext}")
        assert len(got) == 2
        for a, b in zip(got.polygons(), polys):
            assert a.symmetric_difference(b).area < 1e-6


def test_bag_demo_csv_is_read_with_its_overlaps_reported(shared_data):
    fs = read_footprints(shared_data / "facades" / "bag_buildings_demo.csv")
    assert len(fs) == 31
    b = fs.bounds()
    assert 119000 < b[0, 0] < 120000 and 485000 < b[0, 1] < 486000  # RD New metres
    assert sum("overlap" in p for p in fs.problems) >= 3


def test_bad_footprint_files_raise_pcrecon_errors(tmp_path):
    with pytest.raises(InputFileNotFound):
        read_footprints(tmp_path / "missing.geojson")
    (tmp_path / "x.kml").write_text("<kml/>")
    with pytest.raises(UnsupportedFormat):
        read_footprints(tmp_path / "x.kml")
    (tmp_path / "bad.geojson").write_text("{not json")
    with pytest.raises(CorruptFile):
        read_footprints(tmp_path / "bad.geojson")
    (tmp_path / "cols.csv").write_text("a,b\n1,2\n")
    with pytest.raises(CorruptFile, match="polygon"):
        read_footprints(tmp_path / "cols.csv")
    (tmp_path / "empty.csv").write_text('polygon\n"[[0,0],[1,1]]"\n')
    with pytest.raises(CorruptFile, match="no usable polygon"):
        read_footprints(tmp_path / "empty.csv")


def test_shapefile_without_pyshp_says_what_to_install(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "shapefile", None)  # as if pyshp were not installed
    (tmp_path / "a.shp").write_bytes(b"\x00" * 100)
    with pytest.raises(MissingDependency, match="pyshp"):
        read_footprints(tmp_path / "a.shp")


def test_shapefile_footprints_are_read_with_their_holes(tmp_path):
    import shapefile

    path = tmp_path / "bag.shp"
    with shapefile.Writer(str(path), shapeType=shapefile.POLYGON) as w:
        w.field("name", "C")
        # outer ring clockwise, hole counter-clockwise (shapefile convention)
        w.poly([[[0, 0], [0, 10], [10, 10], [10, 0], [0, 0]], [[3, 3], [6, 3], [6, 6], [3, 6], [3, 3]]])
        w.record("a")
        w.poly([[[20, 0], [20, 8], [28, 8], [28, 0], [20, 0]]])
        w.record("b")
    fs = read_footprints(path)
    areas = sorted(round(g.area, 6) for g in fs.polygons())
    assert areas == [64.0, 91.0]


def test_an_area_boundary_leaves_outside_points_unassigned():
    fs = make_footprints([box(0, 0, 10, 10), box(20, 0, 30, 10)])
    R = compute_regions(fs, domain=box(-5, -5, 35, 15))
    roi = assign_points(np.array([[5.0, 5], [25, 5], [50, 50], [-10, 0]]), R)
    assert roi[0] >= 0 and roi[1] >= 0 and roi[0] != roi[1]
    assert roi[2] == -1 and roi[3] == -1
