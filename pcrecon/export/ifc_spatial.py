"""Header objects of the single-room IFC writer: the project (units, representation contexts), site,
building and storeys (named like a schedule, :func:`storey_name`), and georeferencing: IfcMapConversion
to an IfcProjectedCRS (IFC4), ePSet_MapConversion (IFC2X3), or a local engineering frame
(``Pcrecon_LocalFrame``) when no CRS is known (:func:`crs_name`, :func:`check_crs`).

:class:`SpatialMixin` is mixed into :class:`pcrecon.export.ifc._Writer`.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter


_STOREY_WORDS = {-2: "Second basement", -1: "Basement", 0: "Ground floor", 1: "First floor",
                 2: "Second floor", 3: "Third floor"}
_EPSG = __import__("re").compile(r"^EPSG:\d{3,6}$")


def crs_name(crs) -> tuple[str, str | None]:
    """(IfcProjectedCRS.Name, Description) of a CRS string: ``EPSG:<code>`` as it is, a WKT by
    its EPSG code when pyproj can tell it, else by the name in the WKT (the WKT as description)."""
    s = str(crs).strip()
    if _EPSG.match(s.upper()):
        return s.upper(), None
    try:
        import pyproj

        code = pyproj.CRS.from_user_input(s).to_epsg()
        if code:
            return f"EPSG:{code}", s if "[" in s else None
    except Exception:  # noqa: BLE001 - pyproj missing or the string not a CRS: keep its own name
        pass
    name = s.split('"')[1] if s.count('"') >= 2 else s[:64]
    return name[:255], s


def check_crs(crs) -> str | None:
    """``crs`` normalised (``EPSG:25832``), or an InvalidParameter naming the expected form."""
    if crs is None:
        return None
    s = str(crs).strip().upper()
    if not _EPSG.match(s):
        raise InvalidParameter(f"--crs must be an EPSG code such as EPSG:25832, got {crs!r}")
    return s


def storey_name(n: int) -> str:
    """``00 Ground floor``, ``01 First floor``, ``-01 Basement``, ``05 Floor 5``."""
    word = _STOREY_WORDS.get(n, f"Floor {n}" if n > 0 else f"Basement {-n}")
    return f"{'-' if n < 0 else ''}{abs(n):02d} {word}"


class SpatialMixin:
    """Project, site, building, storeys and georeferencing of the file."""

    # ---- steps ------------------------------------------------------------------------------
    def project(self):
        f = self.f
        self.proj = self.root("IfcProject", "project", name=self.o["project_name"])
        self.proj.LongName = "As-built model reconstructed from a laser scan"
        self.proj.Phase = "as-built"
        units = [f.create_entity("IfcSIUnit", UnitType=u, Name=n) for u, n in (
            ("LENGTHUNIT", "METRE"), ("AREAUNIT", "SQUARE_METRE"), ("VOLUMEUNIT", "CUBIC_METRE"),
            ("PLANEANGLEUNIT", "RADIAN"))]
        self.proj.UnitsInContext = f.create_entity("IfcUnitAssignment", Units=units)
        self.length_unit = units[0]
        model_ctx = f.createIfcGeometricRepresentationContext(None, "Model", 3, 1e-05, self.axis3())
        plan_ctx = f.createIfcGeometricRepresentationContext(None, "Plan", 2, 1e-05, self.axis3())
        self.proj.RepresentationContexts = [model_ctx, plan_ctx]

        def sub(identifier, view, parent=model_ctx, kind="Model"):
            return f.create_entity("IfcGeometricRepresentationSubContext", ContextIdentifier=identifier,
                                   ContextType=kind, ParentContext=parent, TargetView=view)

        self.body_ctx = sub("Body", "MODEL_VIEW")
        self.axis_ctx = sub("Axis", "GRAPH_VIEW")
        self.plan_ctx = sub("FootPrint", "PLAN_VIEW", plan_ctx, "Plan")
        self.model_ctx = model_ctx

    def site_and_building(self):
        """IfcSite and IfcBuilding under the project, at the reference height of the file's origin."""
        off = self.offset + self.shift
        self.site = self.root("IfcSite", "site", name=self.o["site_name"])
        self.site.RefElevation = float(off[2])
        self.building = self.root("IfcBuilding", "building", name=self.o["building_name"])
        self.building.ElevationOfRefHeight = float(off[2])
        self.aggregate([self.site], self.proj)
        self.aggregate([self.building], self.site)
        self.place(self.site, None)
        self.place(self.building, self.site.ObjectPlacement)

    def spatial(self):
        self.site_and_building()
        self.storeys = []
        zs = [s.elevation - self.shift[2] for s in self.layout.storeys]
        ground = int(np.argmin(np.abs(np.asarray(zs) - 0.0))) if zs else 0
        self.storey_numbers = [k - ground for k in range(len(zs))]
        for k, (s, z) in enumerate(zip(self.layout.storeys, zs)):
            self.storeys.append(self.new_storey(k, self.storey_numbers[k], z))

    def new_storey(self, k, number, z):
        """Storey ``k`` (schedule number ``number``) at elevation ``z`` on the datum, in the building."""
        st = self.root("IfcBuildingStorey", f"storey|{k}", name=storey_name(number))
        st.Elevation = float(round(z, 9))
        st.LongName = f"floor at {z:+.3f} m"
        self.aggregate([st], self.building)
        self.place(st, self.building.ObjectPlacement, (0.0, 0.0, z))
        return st

    def georeference(self):
        """IfcMapConversion (IFC4) / ePSet_MapConversion (IFC2X3) when the CRS is known; else the
        offset as a local engineering frame, said so in Pcrecon_LocalFrame on the site."""
        f = self.f
        off = np.round(self.offset + self.shift, 6) + 0.0  # micrometres: no float noise in the file
        crs = self.o["crs"]
        if crs is None:
            if np.any(off != 0):
                self.pset(self.site, "Pcrecon_LocalFrame", {
                    "Frame": "local engineering frame: no coordinate reference system is known",
                    "Eastings": f.createIfcLengthMeasure(float(off[0])),
                    "Northings": f.createIfcLengthMeasure(float(off[1])),
                    "OrthogonalHeight": f.createIfcLengthMeasure(float(off[2])),
                    "Note": "scan coordinates = model coordinates + (Eastings, Northings, OrthogonalHeight)"})
            return
        name, desc = crs_name(crs)
        if self.v2x3:
            # the property sets ifcopenshell and Bonsai read for IFC2X3 georeferencing
            props = {"Name": name}
            if desc:
                props["Description"] = desc
            self.pset(self.proj, "ePSet_ProjectedCRS", props)
            self.pset(self.proj, "ePSet_MapConversion", {
                "Eastings": f.createIfcLengthMeasure(float(off[0])),
                "Northings": f.createIfcLengthMeasure(float(off[1])),
                "OrthogonalHeight": f.createIfcLengthMeasure(float(off[2])),
                "XAxisAbscissa": f.createIfcReal(1.0), "XAxisOrdinate": f.createIfcReal(0.0),
                "Scale": f.createIfcReal(1.0)})
            return
        target = f.create_entity("IfcProjectedCRS", Name=name, Description=desc, MapUnit=self.length_unit)
        f.create_entity("IfcMapConversion", SourceCRS=self.model_ctx, TargetCRS=target, Eastings=float(off[0]),
                        Northings=float(off[1]), OrthogonalHeight=float(off[2]), XAxisAbscissa=1.0,
                        XAxisOrdinate=0.0, Scale=1.0)
