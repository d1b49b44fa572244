"""Stage 2 of :func:`pcrecon.synth.scaffold.make_scaffold_scene`: the surface samples acquired.

A photogrammetric cloud (:func:`_photogrammetry`: view-dependent thinning, a density field,
coverage holes, isotropic noise) or a terrestrial laser scan from stations
(:func:`_laser_scan`: incidence and range thinning, occlusion by the solid elements, noise
along the ray, mixed pixels), then a few gross outliers (:func:`_add_outliers`).
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.synth.scaffold_parts import PART_ID


def _smooth_field(rng: np.random.Generator, k: int = 4):
    """A smooth random function of (u, z) in [0, 1] (sum of a few sinusoids)."""
    freq = rng.uniform(0.15, 0.6, (k, 2))
    phase = rng.uniform(0, 2 * np.pi, k)

    def f(u, z):
        s = sum(np.sin(freq[i, 0] * u + freq[i, 1] * z + phase[i]) for i in range(k))
        return 0.5 + 0.5 * s / k

    return f


def _ground_relief(p: np.ndarray, part: np.ndarray) -> None:
    """Gently uneven ground, applied after sampling (so elements stand on z = 0), in place."""
    g = part == PART_ID["ground"]
    p[g, 2] += 0.03 * np.sin(1.3 * p[g, 0]) * np.cos(0.9 * p[g, 1])


def _photogrammetry(rng, p, n, part, elem, rgb, length, wall_h, bays, occlusion, noise):
    """Photogrammetric acquisition: view-dependent thinning, density field, holes,
    isotropic noise varying smoothly over the scene."""
    # two groups of cameras in front of the facade: on the ground looking slightly up
    # and on a crane looking down; a surface is seen as well as its best view allows
    views = np.array([[0.0, 1.0, -0.25], [0.0, 1.0, 0.8]])
    views /= np.linalg.norm(views, axis=1, keepdims=True)
    facing = np.clip((n @ views.T).max(axis=1), 0, 1)
    keep_p = 0.12 + 0.88 * np.sqrt(facing)
    dens = _smooth_field(rng)
    keep_p *= 0.3 + 0.7 * dens(p[:, 0], p[:, 2])
    if occlusion:
        # patches of missing coverage on the facade, everything behind them thinned
        for _ in range(int(rng.integers(2, 2 + bays))):
            c = np.array([rng.uniform(0, length), rng.uniform(0.5, wall_h - 0.5)])
            rad = rng.uniform(0.25, 0.6)
            inside = (p[:, 0] - c[0]) ** 2 + (p[:, 2] - c[1]) ** 2 < rad ** 2
            keep_p[inside] *= 0.25
    keep = rng.random(len(p)) < keep_p
    p, part, elem, rgb = p[keep], part[keep], elem[keep], rgb[keep]
    _ground_relief(p, part)
    sig_field = _smooth_field(rng)
    sigma = noise[0] + (noise[1] - noise[0]) * sig_field(p[:, 0] + 3.1, p[:, 2] - 1.7)
    p = p + rng.normal(size=p.shape) * sigma[:, None]
    return p, part, elem, rgb


#: laser scan densities are given at this range (points per m2 at normal incidence)
REFERENCE_RANGE = 25.0
#: a surface sample is kept with probability cos(incidence) (R_ref / range)^2 / this;
#: it bounds (R_ref / range)^2 for stations at least 18.5 m from the scaffold
_OVERSAMPLE = 1.9


def _stations(rng, stations, n, distance, length) -> np.ndarray:
    """Scanner stations in the facade frame (u along, v out of the wall, z up)."""
    if stations is not None:
        st = np.asarray(stations, float).reshape(-1, 3)
        if len(st) == 0 or np.any(st[:, 1] < 3.0):
            raise InvalidParameter(f"stations must stand at least 3 m in front of the wall, got {st.tolist()}")
        return st
    n = int(n if n is not None else rng.integers(1, 4))
    # spread along the facade (a street in front of it), tripod heights
    u = length * (np.arange(n) + rng.uniform(0.2, 0.8, n)) / n + rng.uniform(-0.15, 0.15) * length
    return np.column_stack([u, rng.uniform(*distance, n), rng.uniform(1.2, 2.0, n)])


def _laser_scan(rng, p, n, part, elem, rgb, meshes, st, thin, noise, angular_noise, mixed_pixels):
    """Terrestrial laser scan of surface samples from stations ``st``.

    Each sample is taken by one station (drawn uniformly); it is seen only when its
    surface faces that station (a tube shows its near half), with probability
    ``thin`` k cos(incidence) (R_ref / range)^2 (a scanner's fixed angular step; k
    stations share the samples, ``thin`` = wanted / sampled density), and when no
    solid element (``meshes``) lies on the ray before it.  The range gets Gaussian
    noise along the ray (std varying smoothly between ``noise``), the angles a small
    ``angular_noise`` (metres, across the ray); at grazing incidence on tubes and
    toeboards a fraction ``mixed_pixels`` of the pulses straddle the edge and return a
    point behind it (labelled clutter).
    """
    import open3d as o3d

    from pcrecon.geometry.meshes import merge_meshes

    k = rng.integers(0, len(st), len(p))
    ray = p - st[k]
    dist = np.linalg.norm(ray, axis=1)
    d = ray / dist[:, None]
    cosi = -np.einsum("ij,ij->i", n, d)
    prob = np.clip(cosi, 0, 1) * (REFERENCE_RANGE / dist) ** 2 * thin * len(st)
    keep = rng.random(len(p)) < prob
    V, F = merge_meshes(meshes)
    rc = o3d.t.geometry.RaycastingScene()
    rc.add_triangles(o3d.core.Tensor(V.astype(np.float32)), o3d.core.Tensor(F.astype(np.uint32)))
    idx = np.flatnonzero(keep)
    rays = np.hstack([st[k[idx]], d[idx]]).astype(np.float32)
    t_hit = rc.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    keep[idx[t_hit < dist[idx] - 0.005]] = False  # something solid in front of it
    p, d, dist, cosi = p[keep], d[keep], dist[keep], cosi[keep]
    part, elem, rgb = part[keep].copy(), elem[keep].copy(), rgb[keep]
    _ground_relief(p, part)
    field_ = _smooth_field(rng)
    sigma = noise[0] + (noise[1] - noise[0]) * field_(p[:, 0] + 3.1, p[:, 2] - 1.7)
    rng_err = rng.normal(size=len(p)) * sigma
    mixed = (np.isin(part, [PART_ID[x] for x in ("standard", "ledger", "transom", "brace", "toeboard")])
             & (cosi < 0.25) & (rng.random(len(p)) < mixed_pixels))
    rng_err[mixed] += rng.uniform(0.03, 0.5, int(mixed.sum()))
    part[mixed], elem[mixed] = PART_ID["clutter"], -1
    lat = rng.normal(size=p.shape) * angular_noise
    lat -= np.einsum("ij,ij->i", lat, d)[:, None] * d
    return p + rng_err[:, None] * d + lat, part, elem, rgb


def _add_outliers(rng, p, part, elem, rgb, length: float, wall_h: float):
    """A few gross outliers (mismatched pixels, dust), one per 500 points."""
    m_out = max(1, len(p) // 500)
    out = np.column_stack([rng.uniform(-0.5, length + 0.5, m_out), rng.uniform(-1, 4.5, m_out),
                           rng.uniform(0, wall_h, m_out)])
    p = np.vstack([p, out])
    part = np.concatenate([part, np.full(m_out, PART_ID["clutter"], np.uint8)])
    elem = np.concatenate([elem, np.full(m_out, -1, np.int32)])
    rgb = np.vstack([rgb, rng.random((m_out, 3)).astype(np.float32)])
    return p, part, elem, rgb
