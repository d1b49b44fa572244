"""Terrestrial laser scanner simulator (vectorised ray casting with Open3D).

Each station casts one ray per cell of a regular azimuth/elevation grid (full
360 degrees of azimuth, elevation from -60 to +90 degrees by default, like a
phase-based TLS on a tripod: the cone below the scanner is its own shadow).  A
ray returns the first triangle it hits within ``[min_range, max_range]``; rays
into the sky return nothing.  The measured range gets Gaussian noise with
``sigma = noise_a + noise_b * range``; at depth discontinuities a fraction of
the pulses become *mixed pixels* (a point somewhere between the foreground and
the background hit, along the ray), and an optional tiny fraction are spurious
returns anywhere along the ray.  Intensity follows the incidence angle and the
object's reflectance; colour is the object's colour, shaded.

The simulator works on any :class:`~pcrecon.synth.scene.Scene`; it knows
nothing about rooms.  Other generators (steel, scaffolds, façades) build a
scene from their meshes and call :func:`simulate`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import InvalidParameter
from pcrecon.progress import Progress, report
from pcrecon.synth.scene import Scene

#: values of the per-point ``outlier`` attribute
CLEAN, MIXED_PIXEL, SPURIOUS = 0, 1, 2


@dataclass(frozen=True)
class ScannerSettings:
    """Parameters of the simulated scanner.

    Parameters
    ----------
    step_deg : float, degrees
        Angular step of the azimuth and elevation grid (0.3 deg = 5.2 mm at 1 m).
        ``None`` in :func:`simulate` means the scene's ``default_step_deg``.
    elevation_min_deg, elevation_max_deg : float, degrees
        Elevation range of the grid (0 = horizontal, +90 = zenith).
    min_range, max_range : float, metres
        Returns outside this interval are dropped.
    noise_a, noise_b : float
        Range noise standard deviation ``sigma = noise_a + noise_b * range`` (metres, metres/metre).
    mixed_pixel_prob : float in [0, 1]
        Probability that a pair of neighbouring pulses straddling a depth jump of more than
        ``mixed_pixel_jump`` produces a mixed pixel (the far pulse is replaced by a point
        between the two surfaces).  Gives well under 1 % outliers in rooms.
    mixed_pixel_jump : float, metres
        Minimum range difference between neighbours that counts as a discontinuity.
    spurious_fraction : float
        Fraction of returns replaced by a random range along the ray (dust, multipath).
    intensity_noise : float
        Relative noise of the intensity.
    rgb_noise : float
        Standard deviation of the colour noise (colour units in [0, 1]).
    registration_sigma : float, metres
        Registration error of multi-station scans: every station after the first is
        shifted by a Gaussian translation with this standard deviation per axis ...
    registration_angle_sigma : float, radians
        ... and turned about the vertical through the station by a Gaussian angle
        (a levelled scanner has no tilt error to speak of).  Both 0 by default.
    """

    step_deg: float | None = None
    elevation_min_deg: float = -60.0
    elevation_max_deg: float = 90.0
    min_range: float = 0.4
    max_range: float = 80.0
    noise_a: float = 0.002
    noise_b: float = 0.0001
    mixed_pixel_prob: float = 0.4
    mixed_pixel_jump: float = 0.15
    spurious_fraction: float = 0.0
    intensity_noise: float = 0.03
    rgb_noise: float = 0.015
    registration_sigma: float = 0.0
    registration_angle_sigma: float = 0.0

    def validate(self) -> None:
        if self.step_deg is not None and not (0.005 <= self.step_deg <= 10):
            raise InvalidParameter(f"step_deg must be in [0.005, 10] degrees, got {self.step_deg}")
        if not (-90 <= self.elevation_min_deg < self.elevation_max_deg <= 90):
            raise InvalidParameter(
                "elevation range must satisfy -90 <= min < max <= 90 degrees, got "
                f"{self.elevation_min_deg}..{self.elevation_max_deg}"
            )
        if not (0 <= self.min_range < self.max_range):
            raise InvalidParameter(f"need 0 <= min_range < max_range, got {self.min_range}, {self.max_range}")
        if self.noise_a < 0 or self.noise_b < 0:
            raise InvalidParameter(f"noise_a and noise_b must be >= 0, got {self.noise_a}, {self.noise_b}")
        if self.registration_sigma < 0 or self.registration_angle_sigma < 0:
            raise InvalidParameter("registration_sigma and registration_angle_sigma must be >= 0")
        for name in ("mixed_pixel_prob", "spurious_fraction"):
            v = getattr(self, name)
            if not 0 <= v <= 1:
                raise InvalidParameter(f"{name} must be in [0, 1], got {v}")

    def to_dict(self) -> dict:
        return asdict(self)


def ray_grid(step_deg: float, elevation_min_deg: float = -60.0, elevation_max_deg: float = 90.0,
             azimuth_phase: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Unit ray directions of one station, as an elevation x azimuth image.

    Parameters
    ----------
    step_deg : float, degrees
    elevation_min_deg, elevation_max_deg : float, degrees
    azimuth_phase : float, radians
        Start azimuth (stations of a real scanner start at arbitrary headings).

    Returns
    -------
    dirs : (n_el, n_az, 3) float64
        Row 0 is the lowest elevation; elevations sit at cell centres, so the zenith
        itself (where every azimuth gives the same ray) is never sampled twice.
    el : (n_el,) float64, radians
    """
    step = np.radians(step_deg)
    n_az = max(int(round(2 * np.pi / step)), 4)
    n_el = max(int(round(np.radians(elevation_max_deg - elevation_min_deg) / step)), 1)
    az = azimuth_phase + np.arange(n_az) * (2 * np.pi / n_az)
    el = np.radians(elevation_min_deg) + (np.arange(n_el) + 0.5) * step
    el = el[el < np.pi / 2]
    ce = np.cos(el)[:, None]
    dirs = np.stack(
        [ce * np.cos(az)[None, :], ce * np.sin(az)[None, :], np.broadcast_to(np.sin(el)[:, None], (len(el), n_az))],
        axis=-1,
    )
    return dirs, el


def _raycasting_scene(scene: Scene):
    import open3d as o3d

    rc = o3d.t.geometry.RaycastingScene()
    gid_to_obj = {}
    for i, obj in enumerate(scene.objects):
        if len(obj.triangles) == 0:
            continue
        gid = rc.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(obj.vertices, dtype=np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(obj.triangles, dtype=np.uint32)),
        )
        gid_to_obj[int(gid)] = i
    lut = np.full(max(gid_to_obj, default=0) + 2, -1, dtype=np.int32)
    for g, i in gid_to_obj.items():
        lut[g] = i
    return rc, lut


def _cast(rc, lut, origin: np.ndarray, dirs: np.ndarray, chunk: int = 1_000_000):
    """Cast rays (m, 3) from one origin (3,) or per-ray origins (m, 3).

    Returns t (m,) float64 (inf = miss), obj (m,) int32 (-1 = miss), normal (m, 3) float32.
    """
    import open3d as o3d

    origin = np.asarray(origin, dtype=np.float64)
    m = len(dirs)
    t = np.empty(m)
    obj = np.empty(m, dtype=np.int32)
    nrm = np.empty((m, 3), dtype=np.float32)
    for s in range(0, m, chunk):
        d = dirs[s:s + chunk]
        rays = np.empty((len(d), 6), dtype=np.float32)
        rays[:, :3] = origin if origin.ndim == 1 else origin[s:s + chunk]
        rays[:, 3:] = d
        ans = rc.cast_rays(o3d.core.Tensor(rays))
        tt = ans["t_hit"].numpy().astype(np.float64)
        g = ans["geometry_ids"].numpy().astype(np.int64)
        hit = np.isfinite(tt)
        g = np.where(hit, np.clip(g, 0, len(lut) - 1), len(lut) - 1)
        t[s:s + chunk] = tt
        obj[s:s + chunk] = lut[g]
        nrm[s:s + chunk] = ans["primitive_normals"].numpy()
    return t, obj, nrm


def _mixed_pixels(r: np.ndarray, jump: float, prob: float, rng: np.random.Generator):
    """Pick mixed-pixel pulses on a range image (n_el, n_az), inf = no return.

    Returns the flat indices of the far pulses to replace and their near ranges.
    """
    n_el, n_az = r.shape
    far_idx, near_r = [], []
    flat = np.arange(r.size).reshape(r.shape)
    pairs = [
        (r, np.roll(r, -1, axis=1), flat, np.roll(flat, -1, axis=1)),  # azimuth neighbours (wraps)
        (r[:-1], r[1:], flat[:-1], flat[1:]),  # elevation neighbours
    ]
    for a, b, ia, ib in pairs:
        ok = np.isfinite(a) & np.isfinite(b)
        aa, bb = np.where(ok, a, 0.0), np.where(ok, b, 0.0)
        edge = ok & (np.abs(aa - bb) > np.maximum(jump, 0.02 * np.minimum(aa, bb)))
        edge &= rng.random(edge.shape) < prob
        a_far = a > b
        far_idx.append(np.where(a_far, ia, ib)[edge])
        near_r.append(np.where(a_far, b, a)[edge])
    far_idx = np.concatenate(far_idx)
    near_r = np.concatenate(near_r)
    # one replacement per pulse, the first pair found (deterministic order)
    far_idx, first = np.unique(far_idx, return_index=True)
    return far_idx, near_r[first]


def simulate(scene: Scene, stations: np.ndarray | None = None, settings: ScannerSettings | None = None,
             seed: int = 0, progress: Progress | None = None, *, step_deg: float | None = None,
             with_normals: bool = False) -> PointCloud:
    """Scan a scene from one or more stations; returns the merged cloud.

    Parameters
    ----------
    scene : Scene
    stations : (k, 3) float64, metres, scene frame, optional
        Defaults to ``scene.stations``.
    settings : ScannerSettings, optional
    seed : int
        Seeds every random choice (azimuth phase, noise, mixed pixels); same seed, same points.
    progress : callable(stage, fraction), optional
    step_deg : float, optional
        Shortcut overriding ``settings.step_deg``.
    with_normals : bool
        Also return the true surface normal of each hit as ``"normals"``.

    Returns
    -------
    PointCloud
        Local frame of the scene (``scene.to_local``), ``offset = scene.offset``. Attributes:
        ``intensity`` (n,) float32 in [0, 65535]; ``rgb`` (n, 3) float32 in [0, 1];
        ``scan_index`` (n,) int32 station number; ``object_id`` (n,) int32 index into
        ``scene.objects`` (for a mixed pixel, the object behind); ``outlier`` (n,) uint8
        (0 clean, 1 mixed pixel, 2 spurious); ``range`` (n,) float32 measured range in metres;
        optionally ``normals``.
    """
    settings = settings or ScannerSettings()
    if step_deg is not None:
        settings = replace(settings, step_deg=step_deg)
    if settings.step_deg is None:
        settings = replace(settings, step_deg=scene.default_step_deg)
    settings.validate()
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidParameter(f"seed must be a non-negative integer, got {seed!r}")
    stations = scene.stations if stations is None else np.asarray(stations, float).reshape(-1, 3)
    if len(stations) == 0:
        raise InvalidParameter(f"scene {scene.name!r}: no scanner stations given")
    rng = np.random.default_rng(seed)
    rc, lut = _raycasting_scene(scene)
    rgb_lut = np.array([o.rgb for o in scene.objects] + [(0, 0, 0)], dtype=np.float64)
    refl_lut = np.array([o.reflectance for o in scene.objects] + [0.0], dtype=np.float64)
    trans_lut = np.array([o.transmittance for o in scene.objects] + [0.0], dtype=np.float64)

    out = {k: [] for k in ("p", "intensity", "rgb", "scan", "obj", "outlier", "range", "normal")}
    for k, origin in enumerate(stations):
        report(progress, f"scanning station {k + 1}/{len(stations)}", k / len(stations))
        dirs, _ = ray_grid(settings.step_deg, settings.elevation_min_deg, settings.elevation_max_deg,
                           azimuth_phase=rng.uniform(0, 2 * np.pi))
        shape = dirs.shape[:2]
        d = dirs.reshape(-1, 3)
        t, obj, nrm = _cast(rc, lut, origin, d)
        if trans_lut.max() > 0:
            _pass_glass(rng, rc, lut, trans_lut, origin, d, t, obj, nrm)
        t[(t < settings.min_range) | (t > settings.max_range) | (obj < 0)] = np.inf
        idx, meas, outlier = _measure_ranges(rng, settings, t, shape)
        dd = d[idx]
        p = origin + dd * meas[:, None]
        if k > 0 and (settings.registration_sigma > 0 or settings.registration_angle_sigma > 0):
            p = _registration_error(p, origin, settings, seed, k)
        o = obj[idx]
        n = nrm[idx].astype(np.float64)
        cosi = np.abs(np.einsum("ij,ij->i", n, dd))
        inten = refl_lut[o] * (0.15 + 0.85 * cosi) * np.exp(-meas / 150.0)
        inten *= 1.0 + settings.intensity_noise * rng.standard_normal(len(idx))
        col = rgb_lut[o] * (0.6 + 0.4 * cosi)[:, None]
        col += settings.rgb_noise * rng.standard_normal(col.shape)
        out["p"].append(p)
        out["intensity"].append(np.clip(inten * 65535.0, 0, 65535).astype(np.float32))
        out["rgb"].append(np.clip(col, 0, 1).astype(np.float32))
        out["scan"].append(np.full(len(idx), k, dtype=np.int32))
        out["obj"].append(o.astype(np.int32))
        out["outlier"].append(outlier)
        out["range"].append(meas.astype(np.float32))
        out["normal"].append(n.astype(np.float32))
    report(progress, "scanning", 1.0)
    return _merged_cloud(scene, out, with_normals)


def _pass_glass(rng, rc, lut, trans_lut, origin, d, t, obj, nrm) -> None:
    """Transparent objects (glass): a pulse passes with probability = transmittance and is cast
    on from just behind the hit (up to 4 panes); ``t``, ``obj``, ``nrm`` updated in place."""
    fresh = np.arange(len(t))  # rays whose current hit has not been tried yet
    for _ in range(4):
        tr = trans_lut[obj[fresh]]
        cand = np.isfinite(t[fresh]) & (tr > 0)
        passing = fresh[cand][rng.random(int(cand.sum())) < tr[cand]]
        if not len(passing):
            break
        fresh = passing
        t0 = t[passing] + 1e-4
        t2, o2, n2 = _cast(rc, lut, origin + d[passing] * t0[:, None], d[passing])
        t[passing] = t0 + t2
        obj[passing] = o2
        nrm[passing] = n2


def _measure_ranges(rng, settings: ScannerSettings, t: np.ndarray, shape: tuple):
    """Measured ranges of the returns (true ranges ``t``, inf = none, on the (n_el, n_az) grid
    ``shape``): mixed pixels, spurious returns, range noise.  Returns the flat indices of the
    returns, their measured ranges and outlier codes."""
    r_img = t.reshape(shape)
    outlier = np.zeros(t.size, dtype=np.uint8)
    meas = t.copy()
    if settings.mixed_pixel_prob > 0:
        far, near = _mixed_pixels(r_img, settings.mixed_pixel_jump, settings.mixed_pixel_prob, rng)
        w = rng.uniform(0.05, 0.95, len(far))
        meas[far] = near + w * (t[far] - near)
        outlier[far] = MIXED_PIXEL
    hit = np.isfinite(meas)
    idx = np.flatnonzero(hit)
    meas = meas[idx]
    outlier = outlier[idx]
    if settings.spurious_fraction > 0:
        sp = rng.random(len(idx)) < settings.spurious_fraction
        meas[sp] = rng.uniform(settings.min_range, np.maximum(meas[sp], settings.min_range))
        outlier[sp] = SPURIOUS
    sigma = settings.noise_a + settings.noise_b * meas
    meas = meas + rng.standard_normal(len(idx)) * sigma
    return idx, meas, outlier


def _registration_error(p: np.ndarray, origin: np.ndarray, settings: ScannerSettings, seed: int,
                        k: int) -> np.ndarray:
    """Station k's points moved by a registration error (a turn about z at the station, a shift)."""
    # drawn from a separate stream so that switching it on leaves the noise unchanged
    rr = np.random.default_rng([seed, 99, k])
    ang = rr.normal(0.0, settings.registration_angle_sigma)
    dt = rr.normal(0.0, settings.registration_sigma, 3)
    c, s_ = np.cos(ang), np.sin(ang)
    q = p - origin
    return origin + dt + np.column_stack([c * q[:, 0] - s_ * q[:, 1], s_ * q[:, 0] + c * q[:, 1], q[:, 2]])


def _merged_cloud(scene: Scene, out: dict, with_normals: bool) -> PointCloud:
    """The stations' returns as one cloud in the scene's local frame."""
    cat = {k: np.concatenate(v) for k, v in out.items()}
    attrs = {
        "intensity": cat["intensity"],
        "rgb": cat["rgb"],
        "scan_index": cat["scan"],
        "object_id": cat["obj"],
        "outlier": cat["outlier"],
        "range": cat["range"],
    }
    if with_normals:
        c, s = np.cos(scene.rotation), np.sin(scene.rotation)
        nn = cat["normal"].astype(np.float64)
        attrs["normals"] = np.stack([c * nn[:, 0] - s * nn[:, 1], s * nn[:, 0] + c * nn[:, 1], nn[:, 2]],
                                    axis=1).astype(np.float32)
    return PointCloud(scene.to_local(cat["p"]), scene.offset, attrs, source=f"synth:{scene.name}")

def write_e57(path, cloud: PointCloud, stations: np.ndarray, *, seed: int = 0) -> None:
    """Write a multi-station scan as an E57 file, one scan per station, each with its pose.

    Every station's points are stored in that scanner's own frame (origin at the optical
    centre, a random heading about Z, as a real scanner delivers them) and the pose
    (rotation quaternion + translation, global coordinates) maps them back, so a reader
    that applies the poses recovers ``cloud.global_xyz()``.

    Parameters
    ----------
    path : str or PathLike, ``.e57``
    cloud : PointCloud
        With ``scan_index``; ``intensity`` and ``rgb`` are written when present.
    stations : (k, 3) float64, metres
        Station positions in the cloud's local frame (``GroundTruth.stations``).
    seed : int
        Seeds the headings.
    """
    import pye57

    from pcrecon.io.atomic import atomic_path

    stations = np.asarray(stations, dtype=np.float64).reshape(-1, 3)
    if "scan_index" not in cloud.attributes:
        raise InvalidParameter("write_e57 needs the 'scan_index' attribute to split the cloud into scans")
    sidx = np.asarray(cloud.attributes["scan_index"])
    if len(sidx) and sidx.max() >= len(stations):
        raise InvalidParameter(f"cloud has scan_index up to {sidx.max()} but only {len(stations)} stations were given")
    with atomic_path(path) as tmp:
        e57 = pye57.E57(str(tmp), mode="w")
        try:
            for k, st in enumerate(stations):
                sel = sidx == k
                heading = np.random.default_rng([seed, 77, k]).uniform(-np.pi, np.pi)
                c, s = np.cos(heading), np.sin(heading)
                q = cloud.xyz[sel] - st
                # scanner frame = local frame turned by -heading about the station
                xs, ys = c * q[:, 0] + s * q[:, 1], -s * q[:, 0] + c * q[:, 1]
                # cartesian only: pye57's writer cannot store spherical-only scans
                data = {"cartesianX": xs, "cartesianY": ys, "cartesianZ": q[:, 2].copy()}
                if "intensity" in cloud.attributes:
                    data["intensity"] = np.asarray(cloud.attributes["intensity"], np.float32)[sel]
                if "rgb" in cloud.attributes:
                    rgb = np.clip(np.round(np.asarray(cloud.attributes["rgb"])[sel] * 255), 0, 255).astype(np.uint8)
                    data["colorRed"], data["colorGreen"], data["colorBlue"] = rgb[:, 0], rgb[:, 1], rgb[:, 2]
                quat = np.array([np.cos(heading / 2), 0.0, 0.0, np.sin(heading / 2)])
                e57.write_scan_raw(data, name=f"station {k}", rotation=quat, translation=st + cloud.offset)
        finally:
            e57.close()
