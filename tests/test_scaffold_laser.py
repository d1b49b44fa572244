"""Scaffold tubes and toeboards in laser scans at 0.5-1.5 cm range noise (issue 21).

A laser 20-30 m away sees the near half of every tube with its noise along the
rays; a circle fitted to such half-arcs comes out about 40 % small.  These tests
check the catalogue model selection (:mod:`pcrecon.scaffold.radius`) on sections
and the whole pipeline against ground truth at the three noise levels.
"""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.scaffold import radius as rd
from pcrecon.synth.scaffold import make_scaffold_scene
from pcrecon.synth.scaffold_parts import TUBE_RADIUS

LEVELS = (0.005, 0.01, 0.015)


def _half_arc(rng, n, R, sigma_r, spread_deg=25.0, lateral=0.002):
    """Points of a tube of radius R at the origin seen from +y by stations up to
    ``spread_deg`` off it: uniform across the rays, range noise along them."""
    ang = np.radians(90 + rng.uniform(-spread_deg, spread_deg, n))
    v = np.column_stack([np.cos(ang), np.sin(ang)])
    lat = np.column_stack([-v[:, 1], v[:, 0]])
    x = rng.uniform(-R, R, n)
    return (lat * x[:, None] + v * np.sqrt(R * R - x * x)[:, None]
            + v * rng.normal(0, sigma_r, n)[:, None] + lat * rng.normal(0, lateral, n)[:, None])


@pytest.mark.parametrize("sigma", LEVELS)
def test_catalogue_selection_is_unbiased_where_a_circle_fit_is_not(sigma):
    rng = np.random.default_rng(int(sigma * 1e4))
    from pcrecon.scaffold.sections import cross_section

    picks, free, before = [], [], []
    for _ in range(12):
        xy = rd.subset(_half_arc(rng, 120, TUBE_RADIUS, sigma))
        v = rd.best_view(xy, TUBE_RADIUS, sigma, 0.002, np.array([0.2, 1.0]))
        _, lls = rd.profile(xy, v, sigma, 0.002)
        f, se = rd.free_radius(xy, v, sigma, 0.002, lls)
        k, src = rd.select(lls, None, f, se)
        picks.append(rd.CATALOGUE[k] if k >= 0 else f)
        free.append(f)
        # the silhouette estimate used before (isotropic noise assumed): the problem
        before.append(cross_section(xy, sigma, np.array([0, 1.0])).r)
    assert np.mean(before) < 0.85 * TUBE_RADIUS
    assert abs(np.median(free) - TUBE_RADIUS) < 0.0015
    # each pick a catalogue size within 25 % (mostly 48.3 mm itself)
    assert all(abs(p - TUBE_RADIUS) < 0.25 * TUBE_RADIUS for p in picks)
    assert np.mean(np.isclose(picks, TUBE_RADIUS)) >= 0.6


@pytest.mark.parametrize("sigma", (0.01, 0.015))
def test_a_single_ray_column_is_centred_on_the_column(sigma):
    """A vertical tube 25 m away under a 0.075 deg ray grid (3.3 cm step) gets one
    column of rays: its depths alone leave the centre anywhere on a half circle,
    the column's own position puts it within a few millimetres."""
    rng = np.random.default_rng(int(sigma * 1e4) + 1)
    R, step = TUBE_RADIUS, 0.0327
    errs, fitted = [], []
    for _ in range(10):
        x0 = rng.uniform(-(step - R), step - R)  # alone on the tube: neighbours miss
        n = 60
        xy = np.column_stack([x0 + rng.normal(0, 0.001, n),
                              np.sqrt(R * R - x0 * x0) + rng.normal(0, sigma, n)])
        c = rd.column_centre(xy, R, np.array([0, 1.0]))
        assert c is not None
        errs.append(np.hypot(*c))
        fitted.append(np.hypot(*rd.fit_centre(xy, R, np.array([0, 1.0]), sigma, 0.002,
                                              rd.start_for(xy, R, np.array([0, 1.0])), uniform=False)[0]))
    # within the 25 % of a diameter the evaluation allows, on every tube
    assert max(errs) < 0.25 * 2 * R
    assert np.mean(errs) < 0.5 * np.mean(fitted) or np.mean(errs) < 0.006
    # a section spread over the width (a silhouette) is no column
    assert rd.column_centre(_half_arc(rng, 120, R, sigma), R, np.array([0, 1.0])) is None


def test_a_different_tube_size_is_recognised_and_a_grid_sampled_one_keeps_the_scaffold_size():
    rng = np.random.default_rng(5)
    r42 = 0.0424 / 2
    xy = rd.subset(_half_arc(rng, 300, r42, 0.005, spread_deg=5.0))  # one station
    v = rd.best_view(xy, TUBE_RADIUS, 0.005, 0.002, np.array([0.0, 1.0]))
    assert rd.lateral_coverage(xy, v, TUBE_RADIUS) >= rd.PARAMS["min_coverage"]
    _, lls = rd.profile(xy, v, 0.005, 0.002)
    f, se = rd.free_radius(xy, v, 0.005, 0.002, lls)
    k, src = rd.select(lls, rd.CATALOGUE.index(TUBE_RADIUS), f, se)
    assert src == "catalogue" and rd.CATALOGUE[k] == pytest.approx(r42)
    # a scan column hits the tube at two lateral positions only: no silhouette, no switch
    x = np.repeat([-0.011, 0.02], 80)
    y = np.sqrt(r42 ** 2 - x ** 2) + rng.normal(0, 0.008, len(x))
    grid = np.column_stack([x, y])
    assert rd.lateral_coverage(grid, np.array([0, 1.0]), TUBE_RADIUS) < rd.PARAMS["min_coverage"]
    _, lls = rd.profile(grid, np.array([0, 1.0]), 0.008, 0.002, uniform=False)
    f, se = rd.free_radius(grid, np.array([0, 1.0]), 0.008, 0.002, lls, uniform=False)
    k, src = rd.select(lls, 2, f, se, resolved=False)
    assert (k, src) == (2, "catalogue")


@pytest.fixture(scope="module", params=LEVELS, ids=lambda s: f"{100 * s:.1f}cm")
def laser_case(request):
    from pcrecon.scaffold.evaluate import seen
    from pcrecon.scaffold.pipeline import detect_scaffold

    # seed 5001: not among the tuning (3000+) or held-out (9000+) seeds
    sc = make_scaffold_scene(5001, bays=2, lifts=2, bay_length=2.57, density=1200.0,
                             noise=(request.param,) * 2, acquisition="laser", n_stations=2,
                             mixed_pixels=0.05, origin=(412000.0, 5650000.0, 80.0))
    res = detect_scaffold(sc.cloud)
    st, sb = seen(sc.tubes, sc.toeboards, sc.cloud.xyz, sc.cloud.attributes["gt_element"])
    return sc, res, st, sb


def test_laser_scan_meets_the_issue_targets_at_every_noise_level(laser_case):
    from pcrecon.scaffold.evaluate import evaluate_toeboards, evaluate_tubes

    sc, res, st, sb = laser_case
    assert st.mean() > 0.8 and sb.sum() >= 4  # the scan shows most of the scaffold
    et = evaluate_tubes(res.tubes, [t for t, k in zip(sc.tubes, st) if k])
    eb = evaluate_toeboards(res.toeboards, [b for b, k in zip(sc.toeboards, sb) if k])
    assert et.reconstructed_rate >= 0.95 and et.well_rate >= 0.85, et
    assert eb.reconstructed_rate >= 0.95 and eb.well_rate >= 0.85, eb
    assert et.precision >= 0.9 and eb.precision >= 0.9


def test_laser_radii_come_from_the_catalogue_with_their_evidence(laser_case):
    sc, res, _, _ = laser_case
    radii = np.array([t.radius for t in res.tubes])
    assert np.mean(np.isclose(radii, TUBE_RADIUS)) >= 0.9
    for t in res.tubes:
        assert t.radius_source in ("catalogue", "fitted")
        assert t.radius_evidence["noise_model"] == "range"
    ev = next(t.radius_evidence for t in res.tubes if "delta_loglik" in t.radius_evidence)
    assert max(ev["delta_loglik"]) == 0.0 and len(ev["catalogue_mm"]) == len(rd.CATALOGUE)
    # toeboard heights: 0.15 m from the face, the deck edge below it not counted
    for b in res.toeboards:
        assert abs(b.size[1] - 0.15) < 0.25 * 0.15
        assert b.height_source in ("measured", "catalogue")


def test_photogrammetric_noise_keeps_the_isotropic_model():
    from pcrecon.scaffold.pipeline import detect_scaffold

    sc = make_scaffold_scene(1003, bays=1, lifts=1, density=1200.0)
    res = detect_scaffold(sc.cloud)
    assert res.tubes and all(t.radius_evidence["noise_model"] == "isotropic" for t in res.tubes)
