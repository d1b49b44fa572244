"""Writers of the scaffold outputs: scaffold.json, scaffold.ifc, scaffold.obj, scaffold.png.

They read a :class:`~pcrecon.scaffold.pipeline.ScaffoldResult` and compute no
geometry beyond turning cylinders and boxes into meshes / IFC solids.  All writes
are atomic.  Coordinates are the cloud's local metres; the global offset is
stored alongside (JSON ``offset``; IFC ``IfcMapConversion`` when the CRS is known, else
``Pcrecon_LocalFrame`` on the site).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pcrecon.errors import IfcError
from pcrecon.geometry.meshes import hexahedron_mesh, tube_mesh
from pcrecon.io.atomic import atomic_path
from pcrecon.io.obj import write_obj as write_obj_file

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


def write_obj(path, result) -> Path:
    """Wavefront OBJ: one object per tube (``tube_<id>_<role>``) and toeboard."""
    items = [(f"tube_{i}_{t.role}", *tube_mesh(t.start, t.end, t.radius)) for i, t in enumerate(result.tubes)]
    items += [(f"toeboard_{len(result.tubes) + i}", *hexahedron_mesh(b.corners())) for i, b in enumerate(result.toeboards)]
    return write_obj_file(path, items, comments=["pcrecon scaffold: tubes and toeboards, local metres"], decimals=4)


# ----------------------------------------------------------------- IFC


#: EN 39 / EN 12811 scaffold tube: 48.3 mm outside diameter, 3.2 mm wall (type 4: 4.0 mm)
_STANDARD_TUBE = ("EN 39 tube 48.3 x 3.2", 0.02415, 0.0032)
#: a fitted radius within this fraction of the standard's is that standard tube
_STANDARD_TOLERANCE = 0.25
_GRID = 0.05  # metres: positions in GlobalId keys and the content digest are rounded to this


def _tube_profile(radius: float):
    """(name, radius, wall thickness) of the standard profile the fitted radius stands for."""
    name, r, wall = _STANDARD_TUBE
    if abs(radius - r) <= _STANDARD_TOLERANCE * r:
        return name, r, wall
    return f"measured tube D{2000 * radius:.1f}", round(float(radius), 4), min(wall, 0.5 * radius)


def _pt(f, p):
    return f.createIfcCartesianPoint([float(x) + 0.0 for x in p])


def _dirn(f, d):
    return f.createIfcDirection([float(x) + 0.0 for x in d])


def _placement3(f, origin=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), ref=(1.0, 0.0, 0.0)):
    return f.createIfcAxis2Placement3D(_pt(f, origin), _dirn(f, axis), _dirn(f, ref))


def build_ifc(result, name: str = "Scaffold", timestamp=None, source=None):
    """An IFC4 model: IfcProject > IfcSite > IfcBuilding > IfcBuildingStorey containing one
    IfcElementAssembly per facade (ObjectType SCAFFOLDING) that aggregates IfcMember tubes (hollow
    EN 39 profiles swept along their axes, typed by role) and IfcPlate toeboards (extruded
    rectangles), with materials, surface styles, layers and properties.  GlobalIds derive from the
    content (every member's rounded position), so two different scaffolds never share one."""
    from pcrecon.export.ifc_kernel import Kernel, epoch, identity, rounded

    offset = np.asarray(result.offset, float)

    def gkey(p):
        return rounded(np.asarray(p, float) + offset, _GRID)

    keys = [f"{t.role}|{gkey(t.start)}|{gkey(t.end)}" for t in result.tubes]
    keys += [f"toeboard|{gkey(b.centre)}" for b in result.toeboards]
    k = Kernel("IFC4", identity("pcrecon scaffold", result.crs, sorted(keys)), epoch(timestamp, source),
               file_name="scaffold.ifc")
    f = k.f
    body, storey = _spatial_structure(k, result)
    steel = f.create_entity("IfcMaterial", Name="Steel (scaffold tube)", Category="steel")
    timber = f.create_entity("IfcMaterial", Name="Timber (toeboard)", Category="wood")
    styles = (k.style("Scaffold tube", (0.70, 0.72, 0.75)), k.style("Toeboard", (0.80, 0.65, 0.40)))

    def shape(solid, style, layer):
        rep = f.createIfcShapeRepresentation(body, "Body", "SweptSolid", [solid])
        k.styled([solid], style)
        k.layer(layer, rep)
        return f.createIfcProductDefinitionShape(None, None, [rep])

    assemblies = []
    fac_of_tube = _facade_index(result)
    for a in range(max(1, len(result.facades))):
        asm = k.root("IfcElementAssembly", f"assembly|{a}", name=f"{name} {a + 1}")
        asm.PredefinedType = "USERDEFINED"
        asm.ObjectType = "SCAFFOLDING"
        asm.AssemblyPlace = "SITE"
        asm.ObjectPlacement = f.createIfcLocalPlacement(storey.ObjectPlacement, _placement3(f))
        assemblies.append(asm)
    k.contain(assemblies, storey)
    parts: dict[int, list] = {a: [] for a in range(len(assemblies))}
    origin2d = f.createIfcAxis2Placement2D(f.createIfcCartesianPoint((0.0, 0.0)), None)
    types, by_type = _tube_members(k, result, keys, assemblies, fac_of_tube[0], parts, origin2d,
                                   lambda solid: shape(solid, styles[0], "S-SCAF-TUBE"))
    _toeboard_plates(k, result, keys, assemblies, fac_of_tube[1], parts, origin2d,
                     lambda solid: shape(solid, styles[1], "S-SCAF-TOEB"))
    for a, items in parts.items():
        if items:
            k.aggregate(items, assemblies[a])
    for role, ms in sorted(by_type.items()):
        k.assign_type(ms, types[role])
    if result.tubes:
        k.associate_material([e for ms in by_type.values() for e in ms], steel, "tubes")
    plates = [e for items in parts.values() for e in items if e.is_a("IfcPlate")]
    if plates:
        k.associate_material(plates, timber, "toeboards")
    return k.finish()


def _spatial_structure(k, result):
    # project (units, contexts), site, building and storey, georeferenced: (body context, storey)
    f = k.f
    project = k.root("IfcProject", "project", name="pcrecon scaffold survey")
    units = [f.create_entity("IfcSIUnit", UnitType=u, Name=n) for u, n in (
        ("LENGTHUNIT", "METRE"), ("AREAUNIT", "SQUARE_METRE"), ("VOLUMEUNIT", "CUBIC_METRE"),
        ("PLANEANGLEUNIT", "RADIAN"))]
    project.UnitsInContext = f.create_entity("IfcUnitAssignment", Units=units)
    model = f.createIfcGeometricRepresentationContext(None, "Model", 3, 1e-05, _placement3(f))
    project.RepresentationContexts = [model]
    body = f.create_entity("IfcGeometricRepresentationSubContext", ContextIdentifier="Body", ContextType="Model",
                           ParentContext=model, TargetView="MODEL_VIEW")
    site = k.root("IfcSite", "site", name="Site")
    building = k.root("IfcBuilding", "building", name="Scaffolded building")
    storey = k.root("IfcBuildingStorey", "storey|0", name="00 Scaffold")
    storey.Elevation = 0.0
    k.aggregate([site], project)
    k.aggregate([building], site)
    k.aggregate([storey], building)
    world = f.createIfcLocalPlacement(None, _placement3(f))
    site.ObjectPlacement = world
    building.ObjectPlacement = f.createIfcLocalPlacement(world, _placement3(f))
    storey.ObjectPlacement = f.createIfcLocalPlacement(building.ObjectPlacement, _placement3(f))
    _georeference(k, result, project, site, model, units[0])
    return body, storey


def _tube_members(k, result, keys, assemblies, assembly_of, parts, origin2d, shape):
    # one IfcMember per tube (hollow profile extruded along its axis), typed by role
    f = k.f
    profiles, types, by_type = {}, {}, {}
    for i, t in enumerate(result.tubes):
        a, b = np.asarray(t.start, float), np.asarray(t.end, float)
        d = (b - a) / np.linalg.norm(b - a)
        ref = np.cross(d, [0, 0, 1.0]) if abs(d[2]) < 0.9 else np.cross(d, [1.0, 0, 0])
        ref /= np.linalg.norm(ref)
        pname, r, wall = _tube_profile(float(t.radius))
        if pname not in profiles:
            profiles[pname] = f.createIfcCircleHollowProfileDef("AREA", pname, origin2d, float(r), float(wall))
        solid = f.createIfcExtrudedAreaSolid(profiles[pname], _placement3(f, a, d, ref), _dirn(f, [0, 0, 1]),
                                             float(t.length))
        role = _MEMBER_TYPE[t.role]
        if role not in types:
            types[role] = k.root("IfcMemberType", f"membertype|{role}", name=f"Scaffold {t.role} ({pname})",
                                 PredefinedType=role)
        m = k.root("IfcMember", f"member|{keys[i]}", name=f"{t.role} {i}")
        m.ObjectType = t.role
        asm_k = assembly_of[i]
        m.ObjectPlacement = f.createIfcLocalPlacement(assemblies[asm_k].ObjectPlacement, _placement3(f))
        m.Representation = shape(solid)
        k.pset(m, "Pset_MemberCommon", {"Reference": pname, "Status": "EXISTING"})
        k.pset(m, "Pcrecon_ScaffoldMember", {
            "Role": t.role, "FittedRadius": f.createIfcPositiveLengthMeasure(float(t.radius)),
            "Length": f.createIfcPositiveLengthMeasure(float(t.length)), "PointCount": int(t.n_points),
            "FitRMS": f.createIfcLengthMeasure(float(t.rms))})
        parts[asm_k].append(m)
        by_type.setdefault(role, []).append(m)
    return types, by_type


def _toeboard_plates(k, result, keys, assemblies, assembly_of, parts, origin2d, shape):
    # one IfcPlate per toeboard (a rectangle extruded over the board's height)
    f = k.f
    for i, bd in enumerate(result.toeboards):
        L, H, T = (np.asarray(v, float) for v in bd.axes)
        bottom = np.asarray(bd.centre) - H * bd.size[1] / 2
        prof = f.createIfcRectangleProfileDef("AREA", "toeboard", origin2d, float(bd.size[0]), float(bd.size[2]))
        solid = f.createIfcExtrudedAreaSolid(prof, _placement3(f, bottom, H, L), _dirn(f, [0, 0, 1]),
                                             float(bd.size[1]))
        p = k.root("IfcPlate", f"plate|{keys[len(result.tubes) + i]}", name=f"toeboard {len(result.tubes) + i}")
        p.PredefinedType = "USERDEFINED"
        p.ObjectType = "TOEBOARD"
        asm_k = assembly_of[i]
        p.ObjectPlacement = f.createIfcLocalPlacement(assemblies[asm_k].ObjectPlacement, _placement3(f))
        p.Representation = shape(solid)
        k.pset(p, "Pset_PlateCommon", {"Reference": "toeboard", "Status": "EXISTING"})
        k.pset(p, "Pcrecon_ScaffoldMember", {"Role": "toeboard", "PointCount": int(bd.n_points)})
        parts[asm_k].append(p)


def _georeference(k, result, project, site, context, length_unit):
    """IfcMapConversion to the scan's CRS when it has one; else the offset as a local frame."""
    f = k.f
    off = np.round(np.asarray(result.offset, float), 6) + 0.0
    if result.crs:
        from pcrecon.export.ifc import crs_name

        crs_n, desc = crs_name(result.crs)
        crs = f.create_entity("IfcProjectedCRS", Name=crs_n, Description=desc, MapUnit=length_unit)
        f.createIfcMapConversion(SourceCRS=context, TargetCRS=crs, Eastings=float(off[0]), Northings=float(off[1]),
                                 OrthogonalHeight=float(off[2]), XAxisAbscissa=1.0, XAxisOrdinate=0.0, Scale=1.0)
    elif np.any(off != 0):
        k.pset(site, "Pcrecon_LocalFrame", {
            "Frame": "local engineering frame: no coordinate reference system is known",
            "Eastings": f.createIfcLengthMeasure(float(off[0])), "Northings": f.createIfcLengthMeasure(float(off[1])),
            "OrthogonalHeight": f.createIfcLengthMeasure(float(off[2])),
            "Note": "scan coordinates = model coordinates + (Eastings, Northings, OrthogonalHeight)"})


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


def write_ifc(path, result, validate: bool = True, timestamp=None, source=None) -> Path:
    """Write (and validate) ``scaffold.ifc``; raises IfcError if validation fails.  The date is
    ``timestamp``, else SOURCE_DATE_EPOCH, else the ``source`` scan file's modification time."""
    path = Path(path)
    f = build_ifc(result, timestamp=timestamp, source=source)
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
