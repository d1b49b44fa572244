"""Writers of the scaffold outputs: scaffold.json, scaffold.ifc, scaffold.obj, scaffold.png.

They read a :class:`~pcrecon.scaffold.pipeline.ScaffoldResult` and compute no
geometry beyond turning cylinders and boxes into meshes / IFC solids.  All writes
are atomic.  Coordinates are the cloud's local metres; the global offset is
stored alongside (JSON ``offset``, IFC ``IfcMapConversion``).
"""

from __future__ import annotations

import json
import uuid
from pathlib import Path

import numpy as np

from pcrecon.errors import IfcError
from pcrecon.export.atomic import atomic_path

_NAMESPACE = uuid.UUID("1b0b7c52-5d7e-5a57-8a3c-736361666f6c")  # fixed: scaffold GUIDs
_MEMBER_TYPE = {"standard": "POST", "ledger": "MEMBER", "transom": "STRUT", "brace": "BRACE"}


def _r(a, nd=4):
    return [round(float(x), nd) for x in np.asarray(a).ravel()]


def result_dict(result, source: str | None = None) -> dict:
    """The JSON-ready description of a result."""
    from pcrecon.scaffold.pipeline import CODE_NAMES

    return {
        "format": "pcrecon-scaffold/1",
        "source": source,
        "coordinates": "local metres; global = local + offset",
        "offset": _r(result.offset, 3),
        "crs": result.crs,
        "noise_m": round(result.noise, 4),
        "facades": [dict(origin=_r(f.origin), u=_r(f.u, 6), normal=_r(f.normal, 6),
                         inner_row_m=None if f.inner is None else round(f.inner, 3),
                         outer_row_m=None if f.outer is None else round(f.outer, 3))
                    for f in result.facades],
        "tubes": [dict(id=i, role=t.role, start=_r(t.start), end=_r(t.end),
                       radius=round(t.radius, 4), length=round(t.length, 3),
                       n_points=t.n_points) for i, t in enumerate(result.tubes)],
        "toeboards": [dict(id=len(result.tubes) + i, centre=_r(b.centre), axes=[_r(a, 6) for a in b.axes],
                           size=_r(b.size), n_points=b.n_points)
                      for i, b in enumerate(result.toeboards)],
        "classes": {str(k): v for k, v in CODE_NAMES.items()},
        "stats": result.stats,
    }


def write_json(path, result, source: str | None = None) -> Path:
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(result_dict(result, source), indent=1))
    return path


# ----------------------------------------------------------------- meshes


def tube_mesh(start, end, radius, sides: int = 12):
    """Closed prism approximating a cylinder: (2 sides + 2, 3) vertices, faces."""
    a, b = np.asarray(start, float), np.asarray(end, float)
    d = b - a
    d /= np.linalg.norm(d)
    e1 = np.cross(d, [0, 0, 1.0]) if abs(d[2]) < 0.9 else np.cross(d, [1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    ang = 2 * np.pi * np.arange(sides) / sides
    ring = radius * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
    v = np.vstack([a + ring, b + ring, a, b])
    f = []
    for i in range(sides):
        j = (i + 1) % sides
        f += [(i, j, sides + j), (i, sides + j, sides + i)]
        f += [(2 * sides, j, i), (2 * sides + 1, sides + i, sides + j)]
    return v, np.array(f)


def box_mesh(corners):
    """Closed box from the 8 corners of :meth:`Toeboard.corners` (i, j, k bit order)."""
    c = np.asarray(corners, float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = []
    centre = c.mean(axis=0)
    for q in quads:
        tri = [(q[0], q[1], q[2]), (q[0], q[2], q[3])]
        n = np.cross(c[q[1]] - c[q[0]], c[q[2]] - c[q[0]])
        if n @ (c[list(q)].mean(axis=0) - centre) < 0:
            tri = [t[::-1] for t in tri]
        f += tri
    return c, np.array(f)


def write_obj(path, result) -> Path:
    """Wavefront OBJ: one object per tube (``tube_<id>_<role>``) and toeboard."""
    path = Path(path)
    lines = ["# pcrecon scaffold: tubes and toeboards, local metres"]
    base = 1
    items = [(f"tube_{i}_{t.role}", *tube_mesh(t.start, t.end, t.radius)) for i, t in enumerate(result.tubes)]
    items += [(f"toeboard_{len(result.tubes) + i}", *box_mesh(b.corners())) for i, b in enumerate(result.toeboards)]
    for name, v, f in items:
        lines.append(f"o {name}")
        lines += [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in v]
        lines += [f"f {a + base} {b + base} {c + base}" for a, b, c in f]
        base += len(v)
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return path


# ----------------------------------------------------------------- IFC


def build_ifc(result, name: str = "Scaffold"):
    """An IFC4 file: IfcProject > IfcSite holding one IfcElementAssembly per facade
    (ObjectType SCAFFOLDING) that aggregates IfcMember tubes (extruded circles) and
    IfcPlate toeboards (extruded rectangles)."""
    import ifcopenshell
    import ifcopenshell.api
    import ifcopenshell.guid

    counter = [0]

    def guid():
        counter[0] += 1
        return ifcopenshell.guid.compress(uuid.uuid5(_NAMESPACE, f"{name}/{counter[0]}").hex)

    f = ifcopenshell.file(schema="IFC4")
    project = ifcopenshell.api.run("root.create_entity", f, ifc_class="IfcProject", name="pcrecon scaffold")
    # metres (the API's default would be millimetres)
    units = [ifcopenshell.api.run("unit.add_si_unit", f, unit_type=u)
             for u in ("LENGTHUNIT", "AREAUNIT", "VOLUMEUNIT", "PLANEANGLEUNIT")]
    ifcopenshell.api.run("unit.assign_unit", f, units=units)
    model = ifcopenshell.api.run("context.add_context", f, context_type="Model")
    body = ifcopenshell.api.run("context.add_context", f, context_type="Model", context_identifier="Body",
                                target_view="MODEL_VIEW", parent=model)
    site = ifcopenshell.api.run("root.create_entity", f, ifc_class="IfcSite", name="Site")
    ifcopenshell.api.run("aggregate.assign_object", f, products=[site], relating_object=project)
    if np.any(np.asarray(result.offset) != 0):
        crs = f.createIfcProjectedCRS(Name=result.crs or "unknown (local offset only)")
        f.createIfcMapConversion(SourceCRS=model, TargetCRS=crs, Eastings=float(result.offset[0]),
                                 Northings=float(result.offset[1]),
                                 OrthogonalHeight=float(result.offset[2]))

    def pt(p):
        return f.createIfcCartesianPoint([float(x) for x in p])

    def dirn(d):
        return f.createIfcDirection([float(x) for x in d])

    def placement3(origin, axis, ref):
        return f.createIfcAxis2Placement3D(pt(origin), dirn(axis), dirn(ref))

    world = f.createIfcLocalPlacement(None, placement3([0, 0, 0], [0, 0, 1], [1, 0, 0]))
    site.ObjectPlacement = world

    def shape(solid):
        rep = f.createIfcShapeRepresentation(body, "Body", "SweptSolid", [solid])
        return f.createIfcProductDefinitionShape(None, None, [rep])

    assemblies = []
    fac_of_tube = _facade_index(result)
    for k in range(max(1, len(result.facades))):
        asm = ifcopenshell.api.run("root.create_entity", f, ifc_class="IfcElementAssembly",
                                   name=f"Scaffold {k + 1}", predefined_type="USERDEFINED")
        asm.ObjectType = "SCAFFOLDING"
        asm.AssemblyPlace = "SITE"
        asm.ObjectPlacement = f.createIfcLocalPlacement(world, placement3([0, 0, 0], [0, 0, 1], [1, 0, 0]))
        assemblies.append(asm)
    ifcopenshell.api.run("spatial.assign_container", f, products=assemblies, relating_structure=site)
    parts: dict[int, list] = {k: [] for k in range(len(assemblies))}
    for i, t in enumerate(result.tubes):
        a, b = np.asarray(t.start, float), np.asarray(t.end, float)
        d = (b - a) / np.linalg.norm(b - a)
        ref = np.cross(d, [0, 0, 1.0]) if abs(d[2]) < 0.9 else np.cross(d, [1.0, 0, 0])
        ref /= np.linalg.norm(ref)
        prof = f.createIfcCircleProfileDef("AREA", None, None, float(t.radius))
        solid = f.createIfcExtrudedAreaSolid(prof, placement3(a, d, ref), dirn([0, 0, 1]), float(t.length))
        m = ifcopenshell.api.run("root.create_entity", f, ifc_class="IfcMember", name=f"{t.role} {i}",
                                 predefined_type=_MEMBER_TYPE[t.role])
        m.ObjectType = t.role
        asm_k = fac_of_tube[0][i]
        m.ObjectPlacement = f.createIfcLocalPlacement(assemblies[asm_k].ObjectPlacement,
                                                      placement3([0, 0, 0], [0, 0, 1], [1, 0, 0]))
        m.Representation = shape(solid)
        parts[asm_k].append(m)
    for i, bd in enumerate(result.toeboards):
        L, H, T = (np.asarray(a, float) for a in bd.axes)
        bottom = np.asarray(bd.centre) - H * bd.size[1] / 2
        prof = f.createIfcRectangleProfileDef("AREA", None, None, float(bd.size[0]), float(bd.size[2]))
        solid = f.createIfcExtrudedAreaSolid(prof, placement3(bottom, H, L), dirn([0, 0, 1]), float(bd.size[1]))
        p = ifcopenshell.api.run("root.create_entity", f, ifc_class="IfcPlate", name=f"toeboard {len(result.tubes) + i}",
                                 predefined_type="USERDEFINED")
        p.ObjectType = "TOEBOARD"
        asm_k = fac_of_tube[1][i]
        p.ObjectPlacement = f.createIfcLocalPlacement(assemblies[asm_k].ObjectPlacement,
                                                      placement3([0, 0, 0], [0, 0, 1], [1, 0, 0]))
        p.Representation = shape(solid)
        parts[asm_k].append(p)
    for k, items in parts.items():
        if items:
            ifcopenshell.api.run("aggregate.assign_object", f, products=items, relating_object=assemblies[k])
    # deterministic GlobalIds
    for e in f.by_type("IfcRoot"):
        e.GlobalId = guid()
    for e in f.by_type("IfcOwnerHistory"):
        e.CreationDate = 946684800
    return f


def _facade_index(result):
    """Facade (assembly) index of every tube and toeboard: the nearest facade plane."""
    def nearest(p):
        if not result.facades:
            return 0
        d = [abs(float((np.asarray(p) - f.origin) @ f.normal - ((f.outer or f.inner or 0) / 2)))
             for f in result.facades]
        return int(np.argmin(d))
    tubes = [nearest((np.asarray(t.start) + t.end) / 2) for t in result.tubes]
    boards = [nearest(b.centre) for b in result.toeboards]
    return tubes, boards


def validate_ifc(f) -> list[str]:
    """Schema validation with ifcopenshell.validate; returns the error messages."""
    import logging

    import ifcopenshell.validate

    log = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(f, log, express_rules=False)
    msgs = []
    for s in log.statements:
        lvl = str(s.get("level", "")).lower()
        if lvl in ("error", str(logging.ERROR)):
            msgs.append(str(s.get("message")))
    return msgs


def write_ifc(path, result, validate: bool = True) -> Path:
    """Write (and validate) ``scaffold.ifc``; raises IfcError if validation fails."""
    path = Path(path)
    f = build_ifc(result)
    if validate:
        errors = validate_ifc(f)
        if errors:
            raise IfcError(f"the scaffold IFC failed schema validation ({len(errors)} errors), "
                           f"first: {errors[0]}")
    with atomic_path(path) as tmp:
        f.write(str(tmp))
    return path


# ----------------------------------------------------------------- PNG


def write_png(path, result, xyz: np.ndarray, max_points: int = 60000, seed: int = 0) -> Path:
    """Elevation and plan of the first facade: labelled points and the reconstruction."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left alone
    from matplotlib.patches import Rectangle

    from pcrecon.scaffold.pipeline import CODE_NAMES

    path = Path(path)
    colours = {1: "#bbbbbb", 2: "#8c6d46", 6: "#e0c9a6", 64: "#1f77b4", 65: "#ff7f0e",
               66: "#2ca02c", 67: "#9467bd"}
    fig = Figure(figsize=(12, 9))
    axes = fig.subplots(2, 1, gridspec_kw=dict(height_ratios=[2.2, 1]))
    if result.facades:
        fac = result.facades[0]
        usz = fac.local(xyz)
        rng = np.random.default_rng(seed)
        idx = np.arange(len(xyz))
        if len(idx) > max_points:
            idx = np.sort(rng.choice(idx, max_points, replace=False))
        zone = fac.zone(usz[idx], margin=1.0)
        idx = idx[zone]
        lab = result.labels[idx]
        for code, col in colours.items():
            m = lab == code
            if m.any():
                axes[0].scatter(usz[idx[m], 0], usz[idx[m], 2], s=0.3, c=col, label=CODE_NAMES[code])
                axes[1].scatter(usz[idx[m], 0], usz[idx[m], 1], s=0.3, c=col)
        for t in result.tubes:
            a, b = fac.local(np.vstack([t.start, t.end]))
            axes[0].plot([a[0], b[0]], [a[2], b[2]], "-", color="#d62728", lw=1.2)
            axes[1].plot([a[0], b[0]], [a[1], b[1]], "-", color="#d62728", lw=1.2)
        for bd in result.toeboards:
            c = fac.local(bd.corners())
            for ax, j in ((axes[0], 2), (axes[1], 1)):
                lo, hi = c.min(axis=0), c.max(axis=0)
                ax.add_patch(Rectangle((lo[0], lo[j]), hi[0] - lo[0], hi[j] - lo[j], fill=False,
                                           ec="black", lw=1.0))
        axes[0].legend(markerscale=15, loc="upper right", fontsize=8)
    axes[0].set_title(f"scaffold: {len(result.tubes)} tubes (red), {len(result.toeboards)} toeboards (boxes)")
    axes[0].set_xlabel("along facade u [m]")
    axes[0].set_ylabel("z [m]")
    axes[1].set_xlabel("along facade u [m]")
    axes[1].set_ylabel("out of wall s [m]")
    for ax in axes:
        ax.set_aspect("equal")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    return path
