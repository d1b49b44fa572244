"""Named limits: options checked against the input before anything big is allocated, and
what a file's header may claim (:mod:`pcrecon.io.validate`).

A spacing of a micrometre, a neighbourhood of 100 000 points or a resampling
step of 1e-5 m are typos, not requests for 60 TiB.  Each limit below is named
with its reason; the refusal (:class:`~pcrecon.errors.ResourceLimit`, exit 2)
quotes the option, what it would make and the limit.
"""

from __future__ import annotations

from pcrecon.errors import ResourceLimit

#: name -> (value, reason)
LIMITS = {
    "max_generated_points": (50_000_000, "points a run may generate from an option (samples of a "
                                         "design, resampled facades): ~50 bytes each is 2.5 GB, the "
                                         "memory of a small machine"),
    "max_neighbours": (200, "PCA neighbourhoods beyond 200 points blur every edge and cost "
                            "n x k x 24 bytes (200: 10 GB on 2 M points)"),
    "min_resample_step_m": (0.005, "no facade scan here is finer than 5 mm; a finer grid only multiplies "
                                   "points (1e-5 m would make 1e10 per square metre)"),
    "max_spacing_queries": (20_000, "points whose nearest neighbour `info` measures (seeded sample)"),
    # what a file's header may claim (pcrecon.io.validate)
    "max_coordinate_m": (1e8, "no survey coordinate (UTM, national grids, geocentric ECEF ~6.4e6 m) "
                              "comes near 1e8 m; beyond it the header or the data are garbage"),
    "min_las_scale": (1e-12, "finer than any instrument by 6 orders of magnitude; 0 divides by zero"),
    "max_las_scale": (1e3, "a coordinate step of a kilometre is not a point cloud"),
    "max_laz_points_per_byte": (64, "LAZ needs well over 1/64 byte per point even for identical points; "
                                    "a larger count is a lying header, not compression"),
    "max_lzf_ratio": (200, "an LZF token of 2-3 bytes expands to at most 264 bytes; a larger announced "
                           "size is a lying header"),
    "las_bounds_outside_fraction": (0.01, "share of sampled LAS records allowed outside the header's "
                                          "bounds (rounding; damaged records land outside, valid files "
                                          "have none)"),
    "las_bounds_sample": (1024, "records sampled, evenly spaced, for the bounds check (a few ms)"),
}


def limit(name: str) -> float:
    return LIMITS[name][0]


def check_generated(n: float, option: str, what: str) -> None:
    """Refuse an ``option`` that would make ``n`` points (``what`` says from what)."""
    most = limit("max_generated_points")
    if not n <= most:  # (NaN too)
        raise ResourceLimit(f"{option} would make about {n:,.0f} points {what}, more than the limit of "
                            f"{most:,} ({LIMITS['max_generated_points'][1]}); use a coarser value")


def check_neighbours(k: int, n_points: int | None, option: str = "-k/--neighbours") -> None:
    """Refuse a neighbourhood size above the named limit or not smaller than the cloud."""
    most = int(limit("max_neighbours"))
    if k > most:
        raise ResourceLimit(f"{option} {k} is above the limit of {most} ({LIMITS['max_neighbours'][1]})")
    if n_points is not None and k >= n_points:
        raise ResourceLimit(f"{option} {k} needs a cloud of more than {k} points, this one has {n_points}")
