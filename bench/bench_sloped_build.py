"""Rooms under sloped ceilings as ``build`` writes them (issue 19): the IFC against the truth.

Run:  PYTHONPATH=. .venv/bin/python bench/bench_sloped_build.py attic 0 1 2 ...   (generated attics)
      PYTHONPATH=. .venv/bin/python bench/bench_sloped_build.py fzk             (AC20-FZK-Haus Galerie)
One JSON line per room: what ``reconstruct`` + ``build_ifc`` (build's IFC, in memory) gave, read
back through ifcopenshell's geometry: the IfcSpace solid against the truth solid (volume IoU,
completeness / correctness of its surface at 5 cm, volume error), the pitch error of each roof slab's
slope, and each wall's top against the truth: its height (body mesh) against the truth room's height
on the wall's interior face, worst over the walls (gable walls reach the ridge, knee walls end at the
slope; the body's vertices on the interior face, within 1 cm).  A refusal is a result (``build`` then exits 2).
Attic seeds 0-9 were looked at while tuning; 100-119 are held out (run once).
FZK: the Galerie (IfcSpace "7") from bench_slopes' station (6, 5, 4.2) at 0.5 deg, and from its own
station (bench_openings_independent.space_scan) at 0.5 deg; truth = the IfcSpace's solid.
"""
import json
import sys

import numpy as np

from pcrecon.manhattan.evaluate import sample_mesh, surface_scores
from pcrecon.model import Mesh

from bench_slopes import FZK, _iou


def _geom(e):
    import ifcopenshell.geom

    s = ifcopenshell.geom.settings()
    s.set("use-world-coords", True)
    g = ifcopenshell.geom.create_shape(s, e).geometry
    return np.array(g.verts, float).reshape(-1, 3), np.array(g.faces, np.int64).reshape(-1, 3)


def _trim(v, t, along, lo, hi) -> np.ndarray:
    # the vertices of a closed mesh cut to lo <= along . p <= hi
    import manifold3d as m3d

    m = m3d.Manifold(m3d.Mesh64(vert_properties=np.array(v, dtype=np.float64, order="C"),
                                tri_verts=np.array(t, dtype=np.uint64, order="C")))
    a = tuple(float(x) for x in along)
    m = m.trim_by_plane(a, float(lo)).trim_by_plane(tuple(-x for x in a), -float(hi))
    return np.asarray(m.to_mesh64().vert_properties, float)[:, :3]


def score_ifc(model, truth_solid: Mesh, truth_pitches=()) -> dict:
    """The IFC of ``model`` read back, against the truth solid (model's local frame)."""
    from pcrecon.export.ifc import build_ifc

    f = build_ifc(model)
    (sp,) = f.by_type("IfcSpace")
    v, t = _geom(sp)
    # the file's frame is the model's less a shift (near the origin, lowest floor at the datum)
    shift = np.asarray(model.solid.vertices).min(axis=0) - v.min(axis=0)
    truth = Mesh(np.asarray(truth_solid.vertices) - shift, truth_solid.faces)
    space = Mesh(v, t)
    s = surface_scores(space, sample_mesh(truth, 0.02), tol=0.05)
    out = dict(iou=round(_iou(space, truth), 4), comp=round(s["completeness"], 4), corr=round(s["correctness"], 4),
               vol=round(space.volume, 3), true_vol=round(truth.volume, 3),
               vol_err=round(space.volume / truth.volume - 1, 4))
    roofs = [e for e in f.by_type("IfcSlab") if e.PredefinedType == "ROOF"]
    pitches = []
    for r in roofs:
        pitch = [p.NominalValue.wrappedValue for d in r.IsDefinedBy if d.is_a("IfcRelDefinesByProperties")
                 and d.RelatingPropertyDefinition.is_a("IfcPropertySet")
                 for p in d.RelatingPropertyDefinition.HasProperties if p.Name == "PitchAngle"]
        pitches.append(float(np.degrees(pitch[0])))
    out["roofs"] = len(roofs)
    if truth_pitches:
        out["pitch_err"] = round(max(min(abs(p - q) for p in pitches) for q in truth_pitches), 4) if pitches else None
    tv = np.asarray(truth.vertices)
    floor = tv[:, 2].min()
    worst = 0.0
    for w in f.by_type("IfcWall") + f.by_type("IfcWallStandardCase"):
        wv, wt = _geom(w)
        # the wall's interior face: the truth's vertices on its plane (within 5 cm), their highest
        face = [fc for fc in model.wall_faces if f"Wall {fc.id}" == w.Name][0]
        n = np.asarray(face.normal, float)
        c = np.asarray(face.corners, float)[0] - shift
        near = tv[np.abs((tv - c) @ n) < 0.05]
        if not len(near):
            continue
        # the body's top on the interior face, within the face's length (a wall extended past a corner by the
        # joins meets the roof higher or lower there, outside the room)
        along = np.cross([0.0, 0.0, 1.0], n)
        u = (np.asarray(face.corners, float) - shift) @ along
        cut = _trim(wv, wt, along, u.min(), u.max())
        top = cut[np.abs((cut - c) @ n) < 0.01, 2]
        if len(top):
            worst = max(worst, abs(top.max() - near[:, 2].max()))
    out["walls"] = len(f.by_type("IfcWall") + f.by_type("IfcWallStandardCase"))
    out["wall_top_err"] = round(worst, 4)
    return out


def _run(cloud, stations, truth_solid, pitches) -> dict:
    from pcrecon.manhattan.reconstruct import reconstruct
    from pcrecon.manhattan.slopes import SlopedCeilingError

    try:
        model = reconstruct(cloud, stations=stations)
    except SlopedCeilingError as e:
        return {"build": "refused (exit 2)", "why": str(e)[:200]}
    out = {"build": "written", "slopes": len(model.stats.get("slopes") or ())}
    if not out["slopes"]:
        out["build"] = "BOX (no slope)"
    out.update(score_ifc(model, truth_solid, pitches))
    return out


def attic(seed: int) -> dict:
    from pcrecon.synth.attic import scan_attic

    cloud, truth, st = scan_attic(seed)
    out = dict(seed=seed, **{k: truth.spec[k] for k in ("slopes", "pitches", "collar")})
    out.update(_run(cloud, st, truth.solid, [s.pitch_deg for s in truth.slopes]))
    return out


def fzk() -> list:
    from bench_openings_independent import space_scan
    from pcrecon.synth.ifcscan import scan_ifc, tessellate_ifc
    from pcrecon.synth.ifcscan_read import _ifc_spaces, _open

    sp = [s for s in _ifc_spaces(_open(FZK)) if s.long_name == "Galerie"][0]
    rows = []
    t = tessellate_ifc(FZK)
    classes = sorted({c for c in t.classes if not c.startswith(("IfcDoor", "IfcWindow"))})
    st = np.array([[6.0, 5.0, 4.2]])
    cloud, info = scan_ifc(FZK, st, step_deg=0.5, classes=classes, ground=True)
    out = dict(ifc="AC20-FZK-Haus", space="Galerie", station="(6, 5, 4.2)")
    out.update(_run(cloud, info.stations, Mesh(sp.vertices - cloud.offset, sp.triangles), [30.0, 30.0]))
    rows.append(out)
    out, cloud, truth, _ = space_scan("fzk", sp.name, 0.5)
    if cloud is not None:
        out["station"] = "its own (space_scan), estimated by build"
        out.update(_run(cloud, None, Mesh(sp.vertices - cloud.offset, sp.triangles), [30.0, 30.0]))
    rows.append(out)
    return rows


if __name__ == "__main__":
    mode, items = sys.argv[1], sys.argv[2:]
    if mode == "fzk":
        for row in fzk():
            print(json.dumps(row), flush=True)
    for a in items:
        print(json.dumps(attic(int(a))), flush=True)
