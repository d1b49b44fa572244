"""Rooms under sloped ceilings (issue 19): detection, build's refusal, and the clipped solid.

Run:  PYTHONPATH=. .venv/bin/python bench/bench_slopes.py attic 0 1 2 ...     (generated attics)
      PYTHONPATH=. .venv/bin/python bench/bench_slopes.py fzk                 (AC20-FZK-Haus Galerie)
One JSON line per room: the sloped ceilings found against the true planes (pitch error, plane
offset error), what ``reconstruct`` says (it must refuse, naming them), and the solid of
:func:`pcrecon.manhattan.slopes.sloped_room` against the truth: volume IoU, completeness and
correctness of its surface at 5 cm.
Attic seeds 0-9 were looked at while tuning; 100-119 are held out.
FZK: the Galerie (IfcSpace "7", under the two 30-degree slopes of the pitched roof), one station at
(6, 5, 4.2), 0.5 deg, doors and windows not scanned, a ground plane; truth = the IfcSpace's solid.
"""
import json
import sys

import numpy as np

from pcrecon.manhattan.evaluate import sample_mesh, surface_scores
from pcrecon.model import Mesh

FZK = "../shared/data/ifc/AC20-FZK-Haus.ifc"


def _iou(a: Mesh, b: Mesh) -> float:
    import manifold3d as m3d

    def man(m):
        return m3d.Manifold(m3d.Mesh64(vert_properties=np.array(m.vertices, dtype=np.float64, order="C"),
                                       tri_verts=np.array(m.faces, dtype=np.uint64, order="C")))

    A, B = man(a), man(b)
    i = (A ^ B).volume()
    return float(i / (A.volume() + B.volume() - i))


def _match(found, truth) -> list:
    # each true plane: the found one with the nearest normal; pitch error (deg), normal angle (deg)
    out = []
    for t in truth:
        if not found:
            out.append(None)
            continue
        ang = [np.degrees(np.arccos(np.clip(f.normal @ t.normal, -1, 1))) for f in found]
        j = int(np.argmin(ang))
        f = found[j]
        out.append(dict(pitch=round(f.pitch_deg, 3), true=round(t.pitch_deg, 3),
                        pitch_err=round(abs(f.pitch_deg - t.pitch_deg), 3), normal_err=round(ang[j], 3),
                        fall_err=round(abs((f.falls_towards_deg - t.falls_towards_deg + 180) % 360 - 180), 3),
                        offset_err=round(abs(f.offset - t.offset), 4)))
    return out


def _score(cloud, stations, truth_solid, truth_planes, seed=0) -> dict:
    from pcrecon.manhattan.reconstruct import reconstruct
    from pcrecon.manhattan.slopes import SlopedCeilingError, sloped_ceilings, sloped_room

    out = {}
    found = sloped_ceilings(cloud.xyz, stations, seed)
    out["found"] = len(found)
    out["planes"] = _match(found, truth_planes)
    try:
        reconstruct(cloud, stations=stations)
        out["build"] = "MODEL (silent box)"
    except SlopedCeilingError as e:
        out["build"] = f"refused, names {len(e.ceilings)} sloped ceiling(s)"
    except Exception as e:  # noqa: BLE001 - the refusal is the result
        out["build"] = f"other error: {str(e)[:120]}"
    try:
        r = sloped_room(cloud, stations, seed)
    except Exception as e:  # noqa: BLE001
        out["FAIL"] = str(e)[:160]
        return out
    s = surface_scores(r.solid, sample_mesh(truth_solid, 0.02), tol=0.05)
    out.update(iou=round(_iou(r.solid, truth_solid), 4), comp=round(s["completeness"], 4),
               corr=round(s["correctness"], 4), vol=round(r.solid.volume, 3), true_vol=round(truth_solid.volume, 3),
               flat_top=None if r.flat_top is None else round(r.flat_top, 3))
    return out


def attic(seed: int) -> dict:
    from pcrecon.synth.attic import scan_attic

    cloud, truth, st = scan_attic(seed)
    out = dict(seed=seed, n=len(cloud.xyz), **{k: truth.spec[k] for k in ("slopes", "pitches", "collar", "knee")})
    out.update(_score(cloud, st, truth.solid, truth.slopes, seed))
    return out


def fzk() -> dict:
    from pcrecon.manhattan.slopes import SlopedCeiling
    from pcrecon.synth.ifcscan import scan_ifc, tessellate_ifc
    from pcrecon.synth.ifcscan_read import _ifc_spaces, _open

    sp = [s for s in _ifc_spaces(_open(FZK)) if s.long_name == "Galerie"][0]
    t = tessellate_ifc(FZK)
    classes = sorted({c for c in t.classes if not c.startswith(("IfcDoor", "IfcWindow"))})
    st = np.array([[6.0, 5.0, 4.2]])
    cloud, info = scan_ifc(FZK, st, step_deg=0.5, classes=classes, ground=True)
    off = cloud.offset
    truth_solid = Mesh(sp.vertices - off, sp.triangles)
    # the true planes: the space's faces tilted 15-60 degrees
    v, f = truth_solid.vertices, truth_solid.faces
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    planes = {}
    for i in np.flatnonzero((np.abs(n[:, 2]) > 0.5) & (np.abs(n[:, 2]) < 0.97)):
        ni = n[i] * np.sign(n[i, 2])
        planes.setdefault(tuple(ni.round(6)), (ni, float(ni @ v[f[i, 0]])))
    truth = [SlopedCeiling(ni, d, float(np.degrees(np.arccos(ni[2]))), float(np.degrees(np.arctan2(ni[1], ni[0])) % 360),
                           0.0, np.zeros(2), 0, 0.0) for ni, d in planes.values()]
    out = dict(ifc="AC20-FZK-Haus", space="Galerie", n=len(cloud.xyz))
    out.update(_score(cloud, info.stations, truth_solid, truth))
    return out


if __name__ == "__main__":
    mode, items = sys.argv[1], sys.argv[2:]
    if mode == "fzk":
        print(json.dumps(fzk()), flush=True)
    for a in items:
        print(json.dumps(attic(int(a))), flush=True)
