"""The side check's margin (``member_sides._margin``): on a member of a few dozen points a
reading must win by more than 5 % of its tested points *and* by ``SIDE_MARGIN_SIGMAS`` binomial
standard deviations, else the two readings tie and the tie is declared (``side_ambiguity``).

The counts are the real ones of the issue-21 protocol (IFC example.ifc, simulated; helper
dev26's replays): pose 104's channel column 84 and pose 101's channel column 73.
"""

from __future__ import annotations

import numpy as np


def _decided(seen0: int, seen1: int, tested: int) -> bool:
    """Whether side_check takes the other reading (its rule: gain > margin)."""
    from pcrecon.deviation.member_sides import _margin

    return (seen1 - seen0) / tested > _margin(seen0 + seen1, 2 * tested)


def _tied(seen0: int, seen1: int, tested: int) -> bool:
    from pcrecon.deviation.member_sides import _margin

    return abs(seen1 - seen0) / tested <= _margin(seen0 + seen1, 2 * tested)


def test_a_two_point_win_on_38_points_is_a_tie():
    # example 104, channel column 84: the correct reading 34 of 38 seen, the one a web
    # thickness off 36.  2/38 = 5.3 % clears the old 5 % margin (decided for the wrong one,
    # silently); it is 1.2 binomial standard deviations, a tie
    assert (36 - 34) / 38 > 0.05
    assert _tied(34, 36, 38) and not _decided(34, 36, 38)


def test_a_clear_win_on_88_points_is_still_decided():
    # example 101, channel column 73: the correct reading 83 of 88 against 78 (1.9 sigma)
    assert _decided(78, 83, 88)


def test_on_many_points_the_five_percent_margin_rules():
    from pcrecon.deviation.member_sides import SIDE_MARGIN, _margin

    # 1000 points, 90 % seen: 1.5 sigma is 1.4 %, below 5 %
    assert _margin(1800, 2000) == SIDE_MARGIN
    assert _decided(850, 910, 1000) and _tied(880, 910, 1000)
    # and the margin shrinks with the points as 1/sqrt(n)
    m = [_margin(int(0.9 * 2 * n), 2 * n) for n in (20, 80)]
    assert np.isclose(m[0] / m[1], 2.0, rtol=0.05)
