"""Generated scaffolded facades with exact ground truth (seed 002 test scenes).

A building wall with windows is wrapped in a two-row system scaffold as in
seed 002 (inner row 0.3-0.6 m, outer row 1.1-1.4 m from the wall): standards,
ledgers (deck level and guard rails), transoms, diagonal braces, planks,
toeboards and a ladder, standing on uneven ground with some clutter.  Surfaces
are sampled like a photogrammetric cloud: 1-2 cm noise varying over the scene,
density varying by a factor of about four, surfaces facing away from the
cameras thinned out, and patches of missing coverage.

Every point carries its ground truth: ``gt_class`` (the four classes of seed
002: 0 scatter, 1 plane, 2 toeboard, 3 tube), ``gt_part`` (finer:
:data:`~pcrecon.synth.scaffold_parts.PARTS`) and ``gt_element`` (index into ``tubes`` or, offset by
``len(tubes)``, into ``toeboards``; -1 for points of no target element).

The ground-truth types are :mod:`pcrecon.synth.scaffold_parts`; the stages of
:func:`make_scaffold_scene`: surfaces sampled (:mod:`pcrecon.synth.scaffold_sampling`), the
samples acquired as a photogrammetric cloud or a laser scan (:mod:`pcrecon.synth.scaffold_acquisition`),
the scene placed in the world (here).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import InvalidParameter
from pcrecon.synth.scaffold_acquisition import _OVERSAMPLE, _add_outliers, _laser_scan, _photogrammetry, _stations
from pcrecon.synth.scaffold_parts import PARTS, ScaffoldScene, ToeboardGT, TubeGT
from pcrecon.synth.scaffold_sampling import (_Sampler, _sample_clutter, _sample_decks, _sample_ladder, _sample_tubes,
                                             _sample_wall)


def _place_scene(rng, p, part, elem, rgb, tubes, boards, st_local, yaw: float, origin, *,
                 seed, rows, noise, params) -> ScaffoldScene:
    """Shuffle the points (files are not ordered by element) and place the facade frame in the world."""
    cu, su = np.cos(yaw), np.sin(yaw)
    R = np.array([[cu, -su, 0], [su, cu, 0], [0, 0, 1.0]])  # columns: u, v, z in world
    o = np.asarray(origin, float)

    def world(q):
        return np.asarray(q) @ R.T + o

    order = rng.permutation(len(p))  # files are not ordered by element
    p, part, elem, rgb = p[order], part[order], elem[order], rgb[order]
    cls = np.array([PARTS[k][1] for k in range(len(PARTS))], np.uint8)[part]
    cloud = PointCloud.from_global(
        world(p),
        {"rgb": rgb, "gt_class": cls, "gt_part": part, "gt_element": elem},
        source=f"synthetic scaffold seed={seed}",
    )
    off = cloud.offset

    def loc(q):
        return world(q) - off

    tubes_w = tuple(TubeGT(loc(t.start), loc(t.end), t.radius, t.role, t.row) for t in tubes)
    boards_w = tuple(ToeboardGT(loc(t.centre), t.axes @ R.T, t.size, t.row) for t in boards)
    return ScaffoldScene(
        cloud=cloud,
        tubes=tubes_w,
        toeboards=boards_w,
        wall_origin=loc([0, 0, 0]),
        wall_u=R[:, 0].copy(),
        wall_normal=R[:, 1].copy(),
        rows=rows,
        noise=tuple(noise),
        params=params,
        stations=loc(st_local) if len(st_local) else np.zeros((0, 3)),
    )


def _check_scene_args(bays, lifts, density, noise, transoms, bay_lengths, acquisition) -> None:
    """Refuse settings no scaffold can have (:class:`InvalidParameter`)."""
    if bays < 1 or lifts < 1:
        raise InvalidParameter(f"need at least one bay and one lift, got bays={bays}, lifts={lifts}")
    if density <= 0 or noise[0] < 0 or noise[1] < noise[0]:
        raise InvalidParameter(f"density must be > 0 and noise a (low, high) range, got {density}, {noise}")
    if transoms not in ("hung", "on_ledgers"):
        raise InvalidParameter(f"transoms must be 'hung' or 'on_ledgers', got {transoms!r}")
    if bay_lengths is not None and (len(bay_lengths) != bays or min(bay_lengths) < 0.5):
        raise InvalidParameter(f"bay_lengths must be {bays} lengths of at least 0.5 m, got {bay_lengths}")
    if acquisition not in ("photogrammetry", "laser"):
        raise InvalidParameter(f"acquisition must be 'photogrammetry' or 'laser', got {acquisition!r}")


@dataclass(frozen=True, eq=False)
class _Layout:
    """The scaffold's dimensions in the facade frame (u along the wall, v out of it, z up), metres.

    ``b`` the standard spacing drawn or given, ``d_in`` / ``d_out`` the rows' distances from the
    wall, ``yaw`` the facade direction (radians), ``h`` the lift height, ``widths`` the bays,
    ``length`` the wall (the bays plus a margin at both ends), ``top`` the standards' top (the
    top deck's guard rail), ``wall_h`` the wall's height, ``us`` the standards' u, ``decks`` the
    deck heights.
    """

    b: float
    d_in: float
    d_out: float
    yaw: float
    h: float
    widths: np.ndarray
    length: float
    top: float
    wall_h: float
    us: np.ndarray
    decks: np.ndarray


def _layout(rng, lifts, bay_length, lift_height, inner, outer, yaw, bays, bay_lengths) -> _Layout:
    """The dimensions not given drawn from ``rng`` (bay length, rows, yaw, in this order)."""
    b = float(bay_length or rng.choice([2.07, 2.57, 3.07]))
    d_in = float(inner if inner is not None else rng.uniform(0.3, 0.6))
    d_out = float(outer if outer is not None else rng.uniform(1.1, 1.4))
    if not 0.1 < d_in < d_out - 0.3:
        raise InvalidParameter(f"rows must satisfy 0.1 < inner < outer - 0.3, got {d_in}, {d_out}")
    yaw = float(rng.uniform(0, 2 * np.pi) if yaw is None else yaw)
    h = float(lift_height)
    margin = 0.8
    u0 = margin
    widths = np.full(bays, b) if bay_lengths is None else np.asarray(bay_lengths, float)
    length = 2 * margin + float(widths.sum())
    top = lifts * h + 1.0  # guard rail at the top deck
    wall_h = top + 1.5
    us = u0 + np.concatenate([[0.0], np.cumsum(widths)])
    decks = h * np.arange(1, lifts + 1)
    return _Layout(b, d_in, d_out, yaw, h, widths, length, top, wall_h, us, decks)


def _sampled(rng, lay: _Layout, density, acquisition, n_st, transoms, transom_overhang, ladder, clutter):
    """Stage 1: the wall, tubes, decks, ladder and clutter sampled; (sampler, tubes, toeboards)."""
    # a laser scene samples surfaces densely, then thins by range and incidence per station
    S = _Sampler(rng, density if acquisition == "photogrammetry" else density * _OVERSAMPLE * max(n_st, 3))
    _sample_wall(S, lay.length, lay.wall_h)
    tubes = _sample_tubes(S, lay.us, lay.decks, lay.d_in, lay.d_out, lay.top, transoms, tuple(transom_overhang))
    boards = _sample_decks(S, lay.us, lay.decks, lay.d_in, lay.d_out, len(tubes), transoms)
    if ladder:
        _sample_ladder(S, lay.us, lay.decks, lay.d_in, lay.d_out)
    if clutter:
        _sample_clutter(S, rng, lay.length, density)
    return S, tubes, boards


def make_scaffold_scene(
    seed: int = 0,
    bays: int = 3,
    lifts: int = 2,
    bay_length: float | None = None,
    lift_height: float = 2.0,
    density: float = 2500.0,
    noise: tuple = (0.01, 0.02),
    inner: float | None = None,
    outer: float | None = None,
    occlusion: bool = True,
    clutter: bool = True,
    ladder: bool = True,
    yaw: float | None = None,
    origin: tuple = (0.0, 0.0, 0.0),
    acquisition: str = "photogrammetry",
    stations=None,
    n_stations: int | None = None,
    station_distance: tuple = (20.0, 30.0),
    angular_noise: float = 0.002,
    mixed_pixels: float = 0.0,
    bay_lengths=None,
    transoms: str = "hung",
    transom_overhang: tuple = (0.0, 0.0),
) -> ScaffoldScene:
    """Generate a scaffolded facade.

    Parameters
    ----------
    seed : int
        Seed of every random choice; the same arguments give the same scene.
    bays, lifts : int
        Scaffold bays along the facade and storeys (decks) of the scaffold.
    bay_length : float or None
        Standard spacing, metres (default: one of 2.07, 2.57, 3.07 drawn).
    lift_height : float
        Height between decks, metres.
    density : float
        Points per square metre of surface facing the cameras at the densest.
    noise : (float, float)
        Range of the photogrammetric noise standard deviation, metres (varies
        smoothly over the scene).
    inner, outer : float or None
        Distance of the inner / outer scaffold row from the wall (default drawn in
        [0.3, 0.6] and [1.1, 1.4]).
    occlusion, clutter, ladder : bool
        Add missing-coverage patches, ground clutter, a ladder.
    yaw : float or None
        Facade direction in the xy plane, radians (default drawn).
    origin : (3,) float
        Global position of the facade's ground-level start (large values make a
        georeferenced cloud with an offset).
    acquisition : "photogrammetry" or "laser"
        Photogrammetric cloud (isotropic noise, thinned back faces, coverage holes) or
        a terrestrial laser scan (:func:`~pcrecon.synth.scaffold_acquisition._laser_scan`):
        surfaces seen only from the stations' side, occlusion by the scaffold's own elements,
        ``noise`` along the ray, ``density`` points per m2 at normal incidence at 25 m per station.
    stations : (k, 3) float or None
        Laser stations in the facade frame (u along the facade from its start, v out
        of the wall, z up), metres; default ``n_stations`` (1-3 drawn) stations
        ``station_distance`` metres in front of the wall, spread along it.
    angular_noise : float
        Laser noise across the ray, metres (beam width, angular accuracy).
    mixed_pixels : float in [0, 1]
        Fraction of grazing laser pulses on tubes and toeboards that return a point behind.
    bay_lengths : sequence of ``bays`` floats or None
        Unequal bays (real scaffolds mix system lengths and shorten end bays), metres;
        default every bay ``bay_length``.
    transoms : "hung" or "on_ledgers"
        A system scaffold's transoms under the deck between the rows, or tube-and-coupler
        transoms resting on the ledgers (two radii higher, the deck on them) and running
        ``transom_overhang`` = (inside, outside) metres past the rows.
    """
    _check_scene_args(bays, lifts, density, noise, transoms, bay_lengths, acquisition)
    rng = np.random.default_rng(seed)
    lay = _layout(rng, lifts, bay_length, lift_height, inner, outer, yaw, bays, bay_lengths)
    n_st = 1 if acquisition == "photogrammetry" else (
        len(np.asarray(stations).reshape(-1, 3)) if stations is not None else n_stations or 0)
    S, tubes, boards = _sampled(rng, lay, density, acquisition, n_st, transoms, transom_overhang, ladder, clutter)

    p, n, part, elem, rgb = S.arrays()
    if acquisition == "photogrammetry":
        p, part, elem, rgb = _photogrammetry(rng, p, n, part, elem, rgb, lay.length, lay.wall_h, bays,
                                             occlusion, noise)
        st_local = np.zeros((0, 3))
    else:
        st_local = _stations(rng, stations, n_st or None, station_distance, lay.length)
        p, part, elem, rgb = _laser_scan(rng, p, n, part, elem, rgb, S.meshes, st_local,
                                         density / S.density, noise, angular_noise, mixed_pixels)
    p, part, elem, rgb = _add_outliers(rng, p, part, elem, rgb, lay.length, lay.wall_h)
    return _place_scene(rng, p, part, elem, rgb, tubes, boards, st_local, lay.yaw, origin, seed=seed,
                        rows=(lay.d_in, lay.d_out), noise=noise,
                        params=dict(seed=seed, bays=bays, lifts=lifts, bay_length=lay.b, lift_height=lay.h,
                                    density=density, yaw=lay.yaw, acquisition=acquisition,
                                    bay_lengths=[float(w) for w in lay.widths], transoms=transoms))


#: seeds of the laser scenes the scaffold methods were tuned on (9000-9011 were held out
#: until session 11, whose tables showed them); the held-out ones (:data:`HELD_OUT_SEEDS`,
#: new in session 12) are only run for the final report
TUNING_SEEDS = tuple(range(3000, 3012)) + tuple(range(9000, 9012))
HELD_OUT_SEEDS = tuple(range(9031, 9036))


def random_laser_settings(seed: int, noise: float | None = None) -> dict:
    """Keyword arguments of :func:`make_scaffold_scene` for a laser-scanned scaffold
    with every setting drawn from a wide range (seeded): 2-5 bays of 1.6-3.1 m,
    1-4 lifts of 1.8-2.2 m, 1-3 stations 20-30 m away, 400-2500 points/m2 at 25 m
    (sparse: 2-5 cm spacing), range noise ``noise`` (default drawn in 0.5-1.5 cm),
    angular noise 1-3 mm, 0-15 % mixed pixels at grazing edges, random yaw and a
    georeferenced offset; half of the scaffolds with unequal bays (each 0.7-1.3 times the
    drawn length), half with tube-and-coupler transoms resting on the ledgers and running
    0-15 cm past the rows (drawn from a stream of their own: the other settings are
    those of earlier sessions)."""
    rng = np.random.default_rng([seed, 21])
    # the draws in the order of earlier sessions (same settings for the same seed)
    nb, lifts = int(rng.integers(2, 6)), int(rng.integers(1, 5))
    b, lift_h, density = float(rng.uniform(1.6, 3.1)), float(rng.uniform(1.8, 2.2)), float(rng.uniform(400, 2500))
    noise_r = (float(noise),) * 2 if noise is not None else tuple(sorted(rng.uniform(0.005, 0.015, 2)))
    n_st, ang, mixed = int(rng.integers(1, 4)), float(rng.uniform(0.001, 0.003)), float(rng.uniform(0, 0.15))
    origin = tuple(float(x) for x in rng.uniform([-5e5, -5e5, 0], [5e5, 5e5, 300]))
    extra = np.random.default_rng([seed, 22])
    transoms, over = "hung", (0.0, 0.0)
    if extra.random() < 0.5:
        transoms, over = "on_ledgers", tuple(float(x) for x in extra.uniform(0.0, 0.15, 2))
    uneven = extra.random() < 0.5
    scale = extra.uniform(0.7, 1.3, nb)
    return dict(seed=int(seed), bays=nb, lifts=lifts, bay_length=b, lift_height=lift_h, density=density,
                noise=noise_r, acquisition="laser", n_stations=n_st, angular_noise=ang, mixed_pixels=mixed,
                origin=origin, bay_lengths=[float(b * k) for k in scale] if uneven else None,
                transoms=transoms, transom_overhang=over)
