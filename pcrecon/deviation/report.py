"""Exporters of a deviation analysis: files only, no geometry computed here.

``write_all(result, outdir)`` writes, atomically (a temporary directory moved in
on success):

- ``registration.json``: 4x4 scan->design, fitness, RMS, method, time, stages
- ``deviation.laz``: extracted scan points in the design frame with extra
  dimensions ``deviation``, ``uncertainty`` and ``element``
- ``deviation.ply``: the same points coloured by a diverging ramp
- ``members.csv`` and ``members.json``: one row per design element
- ``deviation.ifc``: the design with ``Pcrecon_Deviation`` on every member (pcrecon its owning application)
- ``deviation.bcf``: one BCF topic per member out of tolerance
- ``heatmap.png``, ``histogram.png`` and a self-contained ``report.html``
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import os
from pathlib import Path

import numpy as np

#: colour ramp limits are +-RAMP x tolerance
RAMP = 3.0


def deviation_colors(d: np.ndarray, limit: float) -> np.ndarray:
    """(n, 3) float32 RGB in [0, 1]: blue (-limit) - white (0) - red (+limit); grey for NaN."""
    import matplotlib

    cmap = matplotlib.colormaps["coolwarm"]
    v = np.clip(np.nan_to_num(d, nan=0.0) / limit, -1, 1) * 0.5 + 0.5
    rgb = cmap(v)[:, :3].astype(np.float32)
    rgb[~np.isfinite(d)] = 0.6
    return rgb


def _fig_png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def heatmap_png(xyz: np.ndarray, d: np.ndarray, limit: float, max_points: int = 200000) -> bytes:
    """Plan and elevation views of the points coloured by deviation (PNG bytes)."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left alone

    rng = np.random.default_rng(0)
    idx = np.arange(len(xyz)) if len(xyz) <= max_points else rng.choice(len(xyz), max_points, replace=False)
    p, v = xyz[idx], d[idx]
    order = np.argsort(np.abs(np.nan_to_num(v)))  # big deviations drawn last, on top
    p, v = p[order], v[order]
    fig = Figure(figsize=(13, 5.5))
    ax = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1]})
    for a, (i, j, name) in zip(ax, ((0, 1, "plan (x, y)"), (0, 2, "elevation (x, z)"))):
        sc = a.scatter(p[:, i], p[:, j], c=np.clip(v * 1000, -limit * 1000, limit * 1000), s=0.6,
                       cmap="coolwarm", vmin=-limit * 1000, vmax=limit * 1000, linewidths=0)
        a.set_aspect("equal")
        a.set_title(name)
        a.set_xlabel("m")
    fig.colorbar(sc, ax=ax, label="M3C2 deviation (mm), + = outside the design surface", shrink=0.8)
    return _fig_png(fig)


def histogram_png(d: np.ndarray, tolerance: float) -> bytes:
    from matplotlib.figure import Figure

    v = d[np.isfinite(d)] * 1000
    fig = Figure(figsize=(7, 3.6))
    ax = fig.subplots()
    lim = max(RAMP * tolerance * 1000, float(np.percentile(np.abs(v), 99.5)) if len(v) else 1.0)
    ax.hist(np.clip(v, -lim, lim), bins=120, color="#4472c4")
    for s in (-1, 1):
        ax.axvline(s * tolerance * 1000, color="#c00000", ls="--", lw=1)
    ax.set_xlabel("M3C2 deviation (mm)")
    ax.set_ylabel("points")
    ax.set_title(f"{len(v)} points, mean {v.mean():.1f} mm, std {v.std():.1f} mm" if len(v) else "no points")
    return _fig_png(fig)


MEMBER_FIELDS = ["index", "guid", "ifc_class", "name", "status", "n_points", "coverage", "mean", "std",
                 "p95_abs", "max_abs", "dx", "dy", "dz", "displacement", "rx_deg", "ry_deg", "rz_deg",
                 "max_displacement", "fit_rms", "weak_direction", "weak_directions", "see_through_rays",
                 "vacated", "weak_shift", "flagged_by"]


def write_members_csv(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=MEMBER_FIELDS)
        w.writeheader()
        for r in rows:
            rr = dict(r)
            rr["weak_direction"] = " ".join(str(v) for v in r["weak_direction"])
            rr["weak_directions"] = "; ".join(" ".join(str(v) for v in w) for w in r["weak_directions"])
            rr["flagged_by"] = " ".join(r["flagged_by"])
            w.writerow({k: ("" if rr[k] is None else rr[k]) for k in MEMBER_FIELDS})


#: length results of Pcrecon_Deviation: (MemberDeviation.as_dict key, property name)
_DEVIATION_LENGTHS = (("mean", "MeanDeviation"), ("p95_abs", "P95AbsDeviation"), ("max_abs", "MaxAbsDeviation"),
                      ("dx", "DisplacementX"), ("dy", "DisplacementY"), ("dz", "DisplacementZ"),
                      ("max_displacement", "MaxDisplacement"))


def write_deviation_ifc(design_path: str, path: Path, members, timestamp=None, source=None) -> None:
    """Copy of the design with ``Pcrecon_Deviation`` (a vendor-prefixed set: ``Pset_`` is
    buildingSMART's) on every analysed member.

    The file is pcrecon's: a new header (pcrecon the originating system, dated by ``timestamp``,
    else SOURCE_DATE_EPOCH, else the ``source`` scan's modification time) and one new
    IfcOwnerHistory with pcrecon as owning application for every entity added; the design's
    entities keep their own.  Lengths are IfcLengthMeasure in the design's length unit.  New
    GlobalIds derive from the design's content digest and the member's GlobalId.
    """
    import hashlib

    import ifcopenshell
    import ifcopenshell.util.unit

    from pcrecon.export.ifc_kernel import Kernel, epoch, identity

    f = ifcopenshell.open(design_path)
    scale = float(ifcopenshell.util.unit.calculate_unit_scale(f)) or 1.0  # metres per project unit
    digest = hashlib.sha256(Path(design_path).read_bytes()).hexdigest()
    k = Kernel(f.schema, identity("pcrecon deviation", digest), epoch(timestamp, source),
               file_name=Path(path).name, f=f)
    for m in members:
        try:
            el = f.by_guid(m.guid)
        except RuntimeError:
            continue
        d = m.as_dict()
        props = {"Status": f.createIfcLabel(m.status), "PointCount": int(m.n_points),
                 "Coverage": f.createIfcRatioMeasure(float(round(m.coverage, 4)))}
        for key, name in _DEVIATION_LENGTHS:
            if d[key] is not None:
                props[name] = f.createIfcLengthMeasure(float(d[key]) / scale)
        if m.see_through:
            # scanner rays seen through the member's design faces (visibility.py)
            props["SeeThroughRays"] = int(m.see_through)
            props["VacatedDepth"] = f.createIfcLengthMeasure(float(round(m.vacated, 6)) / scale)
        if m.flagged_by:
            props["FlaggedBy"] = f.createIfcLabel(" ".join(m.flagged_by))
        if m.weak_shift:
            props["WeakDirectionShift"] = f.createIfcLengthMeasure(float(round(m.weak_shift, 6)) / scale)
        k.pset(el, "Pcrecon_Deviation", props, key=f"pset|Pcrecon_Deviation|{el.GlobalId}")
    f.write(str(path))


def write_bcf(path: Path, members, tolerance: float, project: str) -> int:
    """One BCF 3.0 topic per member out of tolerance; returns the number of topics."""
    from bcf.v3.bcfxml import BcfXml

    from pcrecon.deviation.members import STATUS_OUT

    bcf = BcfXml.create_new(project)
    n = 0
    for m in members:
        if m.status != STATUS_OUT:
            continue
        d = m.as_dict()
        desc = (f"{m.ifc_class} '{m.name}' ({m.guid}) deviates from the design: p95 |d| = "
                f"{(d['p95_abs'] or 0) * 1000:.1f} mm, fitted displacement dx/dy/dz = "
                f"{(d['dx'] or 0) * 1000:.1f}/{(d['dy'] or 0) * 1000:.1f}/{(d['dz'] or 0) * 1000:.1f} mm "
                f"(tolerance {tolerance * 1000:.0f} mm).")
        if m.weak_shift:
            desc += (f" It shifted {m.weak_shift * 1000:.0f} mm along a direction the scan constrains too weakly "
                     "to measure to 2 mm (not in dx/dy/dz), beyond the tolerance by more than three standard errors.")
        if m.see_through:
            desc += (f" The scanner saw through {m.see_through} points of its design faces, up to "
                     f"{m.vacated * 1000:.0f} mm inside their outline: it left at least that much of "
                     "its design position.")
        topic = bcf.add_topic(f"Out of tolerance: {m.ifc_class} {m.name or m.guid}", desc, "pcrecon",
                              topic_type="Issue", topic_status="Open")
        try:
            topic.add_viewpoint_from_point_and_guids(np.zeros(3), m.guid)
        except Exception:  # noqa: BLE001 - a viewpoint is a nicety; the topic itself carries the member
            pass
        n += 1
    bcf.save(path)
    return n


def html_report(result, heat: bytes, hist: bytes, rows: list[dict]) -> str:
    from pcrecon.deviation.members import STATUS_MISSING, STATUS_OUT

    reg = result.registration
    b64 = lambda b: base64.b64encode(b).decode("ascii")  # noqa: E731
    counts = {s: sum(r["status"] == s for r in rows) for s in ("within tolerance", STATUS_OUT, STATUS_MISSING)}
    mm = lambda v: "" if v is None else f"{v * 1000:.1f}"  # noqa: E731

    def row(r):
        cls = {"out of tolerance": "out", "not scanned": "miss"}.get(r["status"], "ok")
        cells = [r["index"], html.escape(r["guid"]), html.escape(r["ifc_class"]), html.escape(r["name"]),
                 r["status"], r["n_points"], f"{r['coverage'] * 100:.0f}", mm(r["mean"]), mm(r["p95_abs"]),
                 mm(r["max_abs"]), mm(r["dx"]), mm(r["dy"]), mm(r["dz"]), mm(r["max_displacement"]),
                 f'{r["see_through_rays"]} ({mm(r["vacated"])})' if r["see_through_rays"] else "",
                 html.escape(", ".join(r["flagged_by"]).replace("_", " ")) +
                 (f' ({mm(r["weak_shift"])} mm)' if r["weak_shift"] else "")]
        return f'<tr class="{cls}">' + "".join(f"<td>{c}</td>" for c in cells) + "</tr>"

    head = ["#", "GlobalId", "class", "name", "status", "points", "coverage %", "mean mm", "p95 |d| mm",
            "max |d| mm", "dx mm", "dy mm", "dz mm", "max disp. mm", "seen through: rays (mm)", "flagged by"]
    d = result.distance[np.isfinite(result.distance)]
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>pcrecon deviation report</title>
<style>
body{{font-family:sans-serif;margin:2em;color:#222}} table{{border-collapse:collapse;font-size:13px}}
td,th{{border:1px solid #ccc;padding:3px 6px;text-align:right}} th{{background:#eee}}
tr.out td{{background:#fbe3e3}} tr.miss td{{color:#888}} img{{max-width:100%}}
.kv td{{text-align:left}}
</style></head><body>
<h1>As-built vs design deviation</h1>
<table class="kv">
<tr><td>design</td><td>{html.escape(str(result.design.source))} ({html.escape(result.design.schema)}, {len(result.design.elements)} elements)</td></tr>
<tr><td>registration</td><td>{html.escape(reg.method)}: fitness {reg.fitness:.3f}, RMS {reg.rms * 1000:.1f} mm, {reg.time:.1f} s{_reg_evidence(reg)}</td></tr>
<tr><td>points analysed</td><td>{len(result.xyz)} of {result.n_scan}</td></tr>
<tr><td>deviation</td><td>mean {d.mean() * 1000 if len(d) else float('nan'):.1f} mm, p95 |d| {np.percentile(np.abs(d), 95) * 1000 if len(d) else float('nan'):.1f} mm</td></tr>
<tr><td>tolerance</td><td>{result.tolerance * 1000:.0f} mm: {counts['within tolerance']} within, {counts[STATUS_OUT]} out, {counts[STATUS_MISSING]} not scanned</td></tr>
</table>
<h2>Heat map</h2><img alt="deviation heat map" src="data:image/png;base64,{b64(heat)}">
<h2>Histogram</h2><img alt="deviation histogram" src="data:image/png;base64,{b64(hist)}">
<h2>Members</h2>
<p>Displacements are those of the member centroid in the design frame (as-built minus design);
a direction the visible faces do not constrain (along a beam whose ends are hidden) is reported as zero.
"Seen through" counts the scanner rays that passed through a member's design faces where a member
within tolerance would have stopped them (scanner positions known), with the deepest crossing inside
the face: the member left at least that much of its design position.</p>
<table><thead><tr>{''.join(f'<th>{h}</th>' for h in head)}</tr></thead><tbody>
{''.join(row(r) for r in rows)}
</tbody></table>
</body></html>
"""


def _reg_evidence(reg) -> str:
    """The registration's per-axis 1-sigma and member agreement, for the HTML summary ("" if unknown)."""
    out = ""
    sig = getattr(reg, "sigma", {}) or {}
    if "translation_m" in sig:
        t, r = np.asarray(sig["translation_m"]) * 1000, np.degrees(np.asarray(sig["rotation_rad"])) * 3600
        out += (f"; 1-sigma x/y/z {t[0]:.2f}/{t[1]:.2f}/{t[2]:.2f} mm, rotation {r[0]:.1f}/{r[1]:.1f}/{r[2]:.1f}"
                " arcsec")
    m = (getattr(reg, "evidence", {}) or {}).get("members") or {}
    if m.get("members_seen"):
        out += f"; {m['members_agreeing']} of {m['members_seen']} scanned members agree with the pose"
    return html.escape(out)


def write_all(result, outdir: str | os.PathLike, design_path: str | None = None,
              scan_path: str | None = None) -> dict:
    """Write every output of ``result`` into ``outdir`` atomically; returns {name: path}.
    ``scan_path`` dates deviation.ifc (its modification time; see :func:`write_deviation_ifc`)."""
    from pcrecon.cloud import PointCloud
    from pcrecon import io as pio
    from pcrecon.io.atomic import atomic_dir

    outdir = Path(outdir)
    rows = [m.as_dict() for m in result.members]
    limit = RAMP * result.tolerance
    written = {}
    with atomic_dir(outdir) as tmp:
        reg = result.registration.as_dict()
        reg["n_scan_points"] = result.n_scan
        reg["n_points_analysed"] = int(len(result.xyz))
        st = getattr(result, "stations", None)
        sidx = getattr(result, "station_index", None)
        reg["stations"] = None if st is None else {
            "n": int(len(st)), "design_frame": np.round(st, 6).tolist(),
            # whether each point's own station was known (E57 scans, scan_index), or only the set
            "per_point": bool(sidx is not None and (sidx >= 0).any()),
            # none given: estimated from the scan (where a scanner could have seen its points)
            "estimated": bool(getattr(result, "stations_estimated", False))}
        reg["timings"] = result.timings
        (tmp / "registration.json").write_text(json.dumps(reg, indent=1))
        (tmp / "members.json").write_text(json.dumps({"tolerance": result.tolerance, "members": rows}, indent=1))
        write_members_csv(tmp / "members.csv", rows)
        d = result.distance.astype(np.float32)
        attrs = {"deviation": d, "uncertainty": result.lod.astype(np.float32),
                 "element": result.element.astype(np.int32)}
        cloud = PointCloud.from_global(result.xyz, attrs)
        pio.write(tmp / "deviation.laz", cloud)
        pio.write(tmp / "deviation.ply", cloud.with_attributes(rgb=deviation_colors(result.distance, limit)))
        heat = heatmap_png(result.xyz, result.distance, limit)
        hist = histogram_png(result.distance, result.tolerance)
        (tmp / "heatmap.png").write_bytes(heat)
        (tmp / "histogram.png").write_bytes(hist)
        (tmp / "report.html").write_text(html_report(result, heat, hist, rows), encoding="utf-8")
        src = design_path or result.design.source
        if src and Path(src).is_file():
            scan = scan_path if scan_path and Path(scan_path).is_file() else None
            write_deviation_ifc(str(src), tmp / "deviation.ifc", result.members, source=scan)
        write_bcf(tmp / "deviation.bcf", result.members, result.tolerance, Path(str(src)).stem if src else "pcrecon")
        written = {p.name: str(outdir / p.name) for p in tmp.iterdir()}
    return written
