"""Tube sizes of a scaffold with 42.4 mm top guard rails and 48.3 mm tubes elsewhere,
laser-scanned at 1.5 cm range noise (issue 21).

The scaffold (``tests/scaffold_models.py`` seed 6: two lifts, so the 42.4 mm rails are
a quarter of its ledgers) is scanned by the ray-casting scanner.  Before the fix the
scaffold's pooled most likely size (42.4 mm) was the default every tube needed
evidence to leave, and 43 of its 59 matched tubes got 42.4 mm; now the default is the
standard 48.3 mm tube and each tube leaves it on its own evidence only.
"""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.scaffold import radius as rd


@pytest.fixture(scope="module")
def rail_case():
    from scaffold_models import independent_scaffold

    from pcrecon.scaffold.evaluate import evaluate_tubes, seen
    from pcrecon.scaffold.pipeline import detect_scaffold

    sc = independent_scaffold(6, 0.015)
    st, _ = seen(sc.tubes, sc.toeboards, sc.cloud.xyz, sc.element)
    truth = [t for t, k in zip(sc.tubes, st) if k]
    res = detect_scaffold(sc.cloud)
    pairs = []  # (true radius, found tube) of every matched tube
    for t in res.tubes:
        rows = [r for r in evaluate_tubes([t], truth).details if r["grade"] != "missed"]
        if rows:
            pairs.append((truth[rows[0]["index"]].radius, t))
    return truth, res, pairs


def test_rails_and_tubes_each_get_their_size_at_1_5_cm(rail_case):
    truth, res, pairs = rail_case
    r42, r48 = 0.0424 / 2, 0.0483 / 2
    assert sum(np.isclose(t.radius, r42) for t in truth) >= 8  # the scene has its rails
    big = [t.radius for g, t in pairs if np.isclose(g, r48)]
    rails = [t.radius for g, t in pairs if np.isclose(g, r42)]
    assert len(big) >= 40 and len(rails) >= 8
    # before: 5 of 49 48.3 mm tubes got their size
    assert np.mean(np.isclose(big, r48)) >= 0.8
    assert np.mean(np.isclose(rails, r42)) >= 0.7


def test_a_size_the_data_do_not_resolve_is_the_default_and_says_so(rail_case):
    _, res, _ = rail_case
    ev = [t for t in res.tubes if "delta_loglik" in t.radius_evidence]
    assert ev
    for t in ev:
        e = t.radius_evidence
        ll = np.array(e["delta_loglik"])
        default = t.radius == pytest.approx(rd.CATALOGUE[rd.DEFAULT])
        if not e["radius_resolved"]:
            assert default
        elif default:  # kept on its own evidence: ahead of every other size
            assert np.sort(ll)[-2] <= -rd.PARAMS["switch_evidence"] + 0.01 and ll[rd.DEFAULT] == 0
        elif t.radius_source == "catalogue":  # left the default on its own evidence
            k = rd.CATALOGUE.index(min(rd.CATALOGUE, key=lambda r: abs(r - t.radius)))
            assert ll[k] - ll[rd.DEFAULT] >= rd.PARAMS["switch_evidence"] - 0.01
    # at 1.5 cm many tubes cannot tell 42.4 from 48.3 mm on their own: flagged, not hidden
    assert any(not t.radius_evidence["radius_resolved"] for t in ev)
    assert any(t.radius_evidence["radius_resolved"] for t in ev)
