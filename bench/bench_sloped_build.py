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
``wide`` (helper attic25, declared before its fix was tuned, run once at the end): held-out attic seeds
200-239 with the generator's ranges widened (:data:`WIDE`: room 3-10 x 2.5-7 m, knee 0.4-2.0 m, pitch
15-60 deg) and the scan's drawn per seed (step 0.3-0.8 deg, range noise 1-6 mm); every odd seed has one
slope's points cut to a square patch (half side 0.2-1.2 m, centred on its points: a hatch's view or a
glazed slope), the manipulation of tests/test_sloped_build.py.  ``wide-building``: seeds 200-219 unpatched
through the whole-building path.  ``gone`` (helper slope26): the ``wide`` scans with one slope's points
removed entirely (no patch).  Held out by slope26, declared before its change (run once at the end):
``wide`` 400-419, ``wide-building`` 400-409, ``gone`` 400-419; its tuning: attics 0-19 (``gone`` and as
scanned), wide-building 203, attics 310 / 313 / 317 with openings.  A row is ``wrong`` when written (exit 0) with IoU < 0.999 or as a box
without its slopes.
``building``: the same, through the whole-building path (``reconstruct_building`` + the building IFC
writer): FZK-Haus scanned whole (a station per IfcSpace, as tests/test_building_e2e.py; ``fzk`` at
1.0 deg, ``fzk:0.7`` at 0.7 deg) scored on the Galerie, or an attic seed as a one-room building.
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
    from pcrecon.errors import ReconstructionError
    from pcrecon.manhattan.reconstruct import reconstruct

    try:
        model = reconstruct(cloud, stations=stations)
    except ReconstructionError as e:  # (build's exit 2; a SlopedCeilingError names the slopes)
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


#: the widened ranges of the held-out ``wide`` set (pcrecon.synth.attic.RANGES: 4-8, 3-6, 0.8-1.6, 20-50)
WIDE = {"L": (3.0, 10.0), "W": (2.5, 7.0), "knee": (0.4, 2.0), "pitch": (15.0, 60.0)}


def wide_scan(seed: int, gone: bool = False):
    """The ``wide`` set's scan of ``seed``: ``(cloud, truth, stations, draw)`` (``draw``: the scan's settings).
    ``gone``: one slope's points (drawn as the patched one) removed entirely, on every seed (a glazed, dark
    or unscanned slope)."""
    from pcrecon.cloud import PointCloud
    from pcrecon.synth.attic import scan_attic
    from pcrecon.synth.scanner import ScannerSettings

    rng = np.random.default_rng(10_000 + seed)  # (the scan's draws, apart from the scene's)
    draw = dict(step=round(float(rng.uniform(0.3, 0.8)), 3), noise_mm=round(float(rng.uniform(1.0, 6.0)), 2),
                patch_half=round(float(rng.uniform(0.2, 1.2)), 3) if seed % 2 else None)
    if gone:
        draw["patch_half"] = 0.0
    cloud, truth, st = scan_attic(seed, step_deg=draw["step"], ranges=WIDE,
                                  settings=ScannerSettings(noise_a=draw["noise_mm"] / 1000.0))
    if draw["patch_half"] is not None:
        s = truth.slopes[int(rng.integers(len(truth.slopes)))]
        xyz = cloud.xyz
        on = np.abs(xyz @ s.normal - s.offset) < 0.05
        centre = xyz[on].mean(axis=0)
        patch = on & (np.abs(xyz - centre)[:, :2].max(axis=1) < draw["patch_half"])
        cloud = PointCloud(xyz[~on | patch], offset=cloud.offset, crs=cloud.crs)
    return cloud, truth, st, draw


def wide(seed: int, gone: bool = False) -> dict:
    cloud, truth, st, draw = wide_scan(seed, gone)
    out = dict(seed=seed, **draw, **{k: truth.spec[k] for k in ("L", "W", "knee", "slopes", "pitches", "collar")})
    out.update(_run(cloud, st, truth.solid, [s.pitch_deg for s in truth.slopes]))
    out["wrong"] = out["build"] != "refused (exit 2)" and (out["build"] != "written" or out["iou"] < 0.999)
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


def score_building_ifc(b, room, truth_solid: Mesh, truth_pitches=()) -> dict:
    """The building IFC of ``b`` read back: ``room``'s IfcSpace against ``truth_solid`` (local frame),
    its roof slabs' pitches and its walls' tops on the room's face (clipped under the slopes)."""
    from pcrecon.export.ifc import build_ifc

    f = build_ifc(b)
    (sp,) = [e for e in f.by_type("IfcSpace") if e.Name == room.name]
    v, t = _geom(sp)
    shift = np.asarray(room.model.solid.vertices).min(axis=0) - v.min(axis=0)
    truth = Mesh(np.asarray(truth_solid.vertices) - shift, truth_solid.faces)
    space = Mesh(v, t)
    s = surface_scores(space, sample_mesh(truth, 0.02), tol=0.05)
    out = dict(iou=round(_iou(space, truth), 4), comp=round(s["completeness"], 4), corr=round(s["correctness"], 4),
               vol_err=round(space.volume / truth.volume - 1, 4))
    pitches = [float(np.degrees(p.NominalValue.wrappedValue)) for r in f.by_type("IfcSlab") if r.PredefinedType == "ROOF"
               for d in r.IsDefinedBy if d.RelatingPropertyDefinition.is_a("IfcPropertySet")
               for p in d.RelatingPropertyDefinition.HasProperties if p.Name == "PitchAngle"]
    out["roofs"] = len(pitches)
    if truth_pitches and pitches:
        out["pitch_err"] = round(max(min(abs(p - q) for p in pitches) for q in truth_pitches), 4)
    tv = np.asarray(truth.vertices)
    worst, clipped, mine = 0.0, 0, [w for w in b.walls if room.id in w.rooms]
    for w in mine:
        e = next(x for x in f.by_type("IfcWall") if x.Name == f"Wall {w.id}")
        clipped += any(r.RepresentationType == "Clipping" for r in e.Representation.Representations)
        a, z = np.asarray(w.axis, float)
        d = np.r_[(z - a) / np.linalg.norm(z - a), 0.0]
        n = np.r_[-d[1], d[0], 0.0] * (1.0 if w.rooms[0] == room.id else -1.0)
        c = np.r_[a, 0.0] + 0.5 * w.thickness * n - shift
        near = tv[np.abs((tv - c) @ n) < 0.05]
        if not len(near):
            continue
        wv, wt = _geom(e)
        cut = _trim(wv, wt, d, (near @ d).min(), (near @ d).max())
        top = cut[np.abs((cut - c) @ n) < 0.01, 2]
        if len(top):
            worst = max(worst, abs(top.max() - near[:, 2].max()))
    out.update(walls=len(mine), clipped=clipped, wall_top_err=round(worst, 4))
    return out


def building(what: str) -> dict:
    from pcrecon.building.reconstruct import reconstruct_building
    from pcrecon.errors import ReconstructionError

    if what.startswith("fzk"):
        from pcrecon.synth.ifcscan import scan_ifc_building
        from pcrecon.synth.ifcscan_read import _ifc_spaces, _open

        step = float(what.split(":")[1]) if ":" in what else 1.0
        cloud, _, truth = scan_ifc_building(FZK, step_deg=step)
        st = np.asarray(truth.stations)
        sp = [s for s in _ifc_spaces(_open(FZK)) if s.long_name == "Galerie"][0]
        solid, pitches, out = Mesh(sp.vertices - cloud.offset, sp.triangles), [30.0, 30.0], dict(ifc="FZK", step=step)
    elif what.startswith("wide"):
        from pcrecon.synth.attic import scan_attic

        cloud, truth, st = scan_attic(int(what[4:]), ranges=WIDE)
        solid, pitches = truth.solid, [s.pitch_deg for s in truth.slopes]
        out = dict(seed=int(what[4:]), wide=True, **{k: truth.spec[k] for k in ("L", "W", "knee", "slopes", "pitches",
                                                                                "collar")})
    else:
        from pcrecon.synth.attic import scan_attic

        cloud, truth, st = scan_attic(int(what))
        solid, pitches = truth.solid, [s.pitch_deg for s in truth.slopes]
        out = dict(seed=int(what), **{k: truth.spec[k] for k in ("slopes", "pitches", "collar")})
    try:
        b = reconstruct_building(cloud, stations=st)
    except ReconstructionError as e:
        return {**out, "build": "refused", "why": str(e)[:200]}
    top = max(s.index for s in b.storeys)
    rooms = [r for r in b.rooms if r.storey == top]
    out.update(storeys=len(b.storeys), top_rooms=len(rooms))
    sloped = [r for r in rooms if r.model is not None and r.model.stats.get("slopes")]
    if not sloped:
        return {**out, "build": "no sloped room", "notes": [n[:120] for n in b.notes if "storey" in n][:3]}
    out["build"] = "written"
    out.update(score_building_ifc(b, sloped[0], solid, pitches))
    return out


if __name__ == "__main__":
    mode, items = sys.argv[1], sys.argv[2:]
    if mode == "fzk":
        for row in fzk():
            print(json.dumps(row), flush=True)
    if mode == "wide":
        items = items or [str(k) for k in range(200, 240)]
    if mode == "gone":  # (the wide set with one slope unseen: refused or marked, never a box with exit 0)
        items = items or [str(k) for k in range(400, 420)]
    if mode == "wide-building":
        mode, items = "building", [f"wide{k}" for k in (items or range(200, 220))]
    for a in items:
        row = (building(a) if mode == "building" else wide(int(a), mode == "gone") if mode in ("wide", "gone")
               else attic(int(a)))
        print(json.dumps(row), flush=True)
