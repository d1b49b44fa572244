"""Results of the opening stage: the openings, and every examined candidate with its verdict."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Candidate:
    """One empty region of a wall image and why it was kept or rejected (for reports)."""

    wall_id: int
    s: tuple  # (s0, s1) metres along the wall
    t: tuple  # (t0, t1) metres above the face origin
    kind: str | None
    accepted: bool
    reason: str
    support: float  # fraction of the perimeter with reveal points (see min_behind_support)


@dataclass(frozen=True)
class OpeningResult:
    """Openings plus what was used to find them.

    Attributes
    ----------
    openings : tuple of Opening
    parameters : dict
        The parameters used (automatic ones with their chosen values; per-wall
        values as ``{wall_id: value}``).
    candidates : tuple of Candidate
        Every examined empty region with its verdict.
    supports : tuple of float
        Seen-into-the-wall support of each opening: the fraction of its
        perimeter where points just behind the wall surface (reveals) were
        measured; ``min_behind_support`` is the threshold.
    """

    openings: tuple
    parameters: dict = field(default_factory=dict)
    candidates: tuple = ()
    supports: tuple = ()


@dataclass(frozen=True)
class WallResult:
    """What one wall plane (a group of coplanar faces) gave.

    ``found``: ``(Opening, support)`` pairs; ``candidates``: :class:`Candidate` per
    examined region; ``info``: the automatic values used, ``{name: {face_id: value}}``.
    """

    found: tuple = ()
    candidates: tuple = ()
    info: dict = field(default_factory=lambda: empty_info())


def empty_info() -> dict:
    """The per-wall parameter tables of a result, empty (``{name: {wall_id: value}}``)."""
    return {"grid": {}, "surface_tol": {}, "surface_offset": {}, "noise_sigma": {}, "door_floor_tol": {},
            # walls too sparse to tell the smallest opening from sampling gaps: the
            # shortest side they resolve (m; see image.resolvable_side)
            "too_sparse": {}}
