"""What every pcrecon IFC writer shares: header, owner history, GlobalIds, relationships, psets.

The build (:mod:`pcrecon.export.ifc`), scaffold (:mod:`pcrecon.scaffold.export`) and deviation
(:mod:`pcrecon.deviation.report`) writers create their entities through one :class:`Kernel`, so
that the header policy, the owner history, the GlobalIds and the schema quirks are decided once.

* Header: the buildingSMART validation service's header policy (buildingSMART/validate,
  ``validate_header``): FILE_DESCRIPTION an accepted view definition (IFC4 ReferenceView_V1.2,
  IFC2X3 CoordinationView_V2.0), originating system "Company - Application - Version" with a
  numeric version, an organization that is not a bare word, an ISO 8601 time stamp.
* Time stamp: deterministic, so that the same input gives the same bytes (:func:`epoch`): an
  explicit ``timestamp``, else ``SOURCE_DATE_EPOCH`` when set (reproducible builds), else the
  modification time of the input file, else 2000-01-01 (an in-memory model without a source).
* GlobalIds are uuid5 of the file's *identity* (what it describes, e.g. the building) and the
  entity's *key* (what the entity is: storey, role, direction, and its ordinal among similar
  ones sorted by position, clustered at the survey's tolerance: :func:`rank_labels`; doors and
  windows from the end of their wall they lie near: :func:`end_labels`; see
  :meth:`Kernel.guid`), never of run options or creation order: a re-survey of the same
  building keeps its ids, two different files do not share them.  A key used twice in one
  file is an error of the writer.
* Relationships are what ``ifcopenshell.api`` would create (one IfcRelAggregates per relating
  object, one IfcRelContainedInSpatialStructure per structure, ...), written directly: the API's
  import alone costs more than writing a model, and ``ifcopenshell.api.run`` is deprecated.
* Property values: standard properties take the measure type of their template (``PROPERTY_TYPES``),
  ``Status`` is an IfcPropertyEnumeratedValue of PEnum_ElementStatus (PSE001).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import os
import uuid

from pcrecon.errors import IfcError, InvalidParameter

NAMESPACE = uuid.UUID("6f1c7f4e-2b55-5d0c-9a57-70637265636f")  # fixed: pcrecon's GlobalId namespace
DEFAULT_EPOCH = 946684800  # 2000-01-01T00:00:00Z: only for a model with no input file and no stamp
COMPANY = "pcrecon project"
APPLICATION = "pcrecon Scan to BIM"
ORGANIZATION = "pcrecon contributors"  # the header policy rejects a bare word such as "pcrecon"
VIEWS = {"IFC4": "ReferenceView_V1.2", "IFC2X3": "CoordinationView_V2.0"}
#: PEnum_ElementStatus (Pset_*Common.Status, IFC4): what a survey records is EXISTING
ELEMENT_STATUS = ("NEW", "EXISTING", "DEMOLISH", "TEMPORARY", "OTHER", "NOTKNOWN", "UNSET")
#: value type of each property pcrecon writes (the Pset templates' types); others are given as entities
PROPERTY_TYPES = {"Reference": "IfcIdentifier", "IsExternal": "IfcBoolean", "LoadBearing": "IfcBoolean",
                  "Name": "IfcLabel", "Description": "IfcLabel", "NumberOfRiser": "IfcCountMeasure",
                  "NumberOfTreads": "IfcCountMeasure", "RiserHeight": "IfcPositiveLengthMeasure",
                  "TreadLength": "IfcPositiveLengthMeasure", "Span": "IfcPositiveLengthMeasure",
                  "Category": "IfcLabel", "Note": "IfcText", "Frame": "IfcLabel",
                  "PitchAngle": "IfcPlaneAngleMeasure"}


def version_digits() -> str:
    """pcrecon's version as the header policy wants it: digits and dots only."""
    import re

    import pcrecon

    m = re.match(r"\d+(\.\d+)*", pcrecon.__version__)
    return m.group(0) if m else "0"


def originating_system() -> str:
    return f"{COMPANY} - {APPLICATION} - {version_digits()}"


def epoch(timestamp=None, source=None) -> int:
    """The creation time (epoch seconds) written to the header and owner history.

    An explicit ``timestamp`` (datetime or epoch seconds) wins, then ``SOURCE_DATE_EPOCH`` (the
    reproducible-builds convention), then the modification time of ``source`` (the input file:
    the date of the survey data, the same for every run on it), then 2000-01-01.
    """
    if timestamp is not None:
        if isinstance(timestamp, _dt.datetime):
            if timestamp.tzinfo is None:
                timestamp = timestamp.replace(tzinfo=_dt.timezone.utc)
            return int(timestamp.timestamp())
        try:
            return int(float(timestamp))
        except (TypeError, ValueError):
            raise InvalidParameter(f"timestamp must be a datetime or epoch seconds, got {timestamp!r}") from None
    env = os.environ.get("SOURCE_DATE_EPOCH")
    if env and env.strip().isdigit():
        return int(env)
    if source is not None:
        try:
            return int(os.stat(source).st_mtime)
        except (OSError, TypeError, ValueError):
            pass
    return DEFAULT_EPOCH


def identity(*parts) -> str:
    """Hex digest naming what a file describes (the building, the scaffold, the design)."""
    return hashlib.sha256(repr(parts).encode()).hexdigest()


def rounded(values, step: float) -> str:
    """Coordinates rounded to ``step`` (metres) as a key fragment: ``'12.35,-3.10'``."""
    out = []
    for v in values:
        q = round(float(v) / step) * step
        out.append(f"{q + 0.0:.3f}")
    return ",".join(out)


def cluster_ranks(values, tol: float):
    """Rank of each value's cluster, 0, 1, ... in increasing order ((n,) int array).

    Values closer than ``tol`` to a neighbour (sorted) are one cluster: a chain of
    small gaps.  This is the matching step of the GlobalId keys: a value that moves
    by less than ``tol`` keeps its rank, wherever it lies (rounding to a grid of
    ``tol`` changes the key of a value close to a half-step however small the move).
    """
    import numpy as np

    v = np.asarray(values, float).reshape(-1)
    order = np.argsort(v, kind="stable")
    gaps = np.diff(v[order]) > tol
    ranks = np.empty(len(v), dtype=np.int64)
    ranks[order] = np.concatenate([[0], np.cumsum(gaps)]) if len(v) else []
    return ranks


def rank_labels(coords, tol: float) -> list[str]:
    """Labels such as ``'2.0.1'`` for items at ``coords`` ((n, d), priority order of the axes).

    The first part is the item's :func:`cluster_ranks` along axis 0 among all items,
    the next its rank along axis 1 among the items of that cluster, and so on: the
    ordinal of the item among similar ones sorted by position, clustered at ``tol``, so
    that shifts smaller than ``tol`` keep every label.  Each rank is counted from the
    nearer end of its row (``'a0'`` the first, ``'b0'`` the last, ``'a1'``, ``'b1'``... inwards):
    an element that a re-survey adds or loses renumbers only its side of the row, and the
    outermost ones (a room's enclosing walls) keep their labels.  Items in the same
    cluster on every axis get ``'#2'``, ``'#3'``... in order of their last coordinate.
    """
    import numpy as np

    c = np.asarray(coords, float)
    if not c.size:
        return []
    c = c.reshape(len(c), -1)
    labels = [""] * len(c)

    def split(idx, axis, prefix):
        if axis == c.shape[1]:
            for n, i in enumerate(sorted(idx, key=lambda i: tuple(c[i]))):
                labels[i] = prefix + (f"#{n + 1}" if n else "")
            return
        ranks = cluster_ranks(c[idx, axis], tol)
        last = int(ranks.max())
        for r in np.unique(ranks):
            end = f"a{int(r)}" if r <= last - r else f"b{last - int(r)}"
            split([i for i, ri in zip(idx, ranks) if ri == r], axis + 1, f"{prefix}{'.' if axis else ''}{end}")

    split(list(range(len(c))), 0, "")
    return labels


#: share of a wall's length each side of its middle whose doors and windows are labelled
#: among themselves (:func:`end_labels`): a window centred in its wall, or a few centimetres
#: off centre, is far from a boundary (a band of the tolerance alone put the stairway sample's
#: window, 5 cm off centre, on it); the boundaries at 0.3 and 0.7 of the length lie clear of the
#: regular layouts (centres at 1/4, 1/3 and 1/2 of the length; 2/7 is 1.4 % of it away)
MIDDLE_SHARE = 0.2


def end_labels(coords, length: float, tol: float) -> list[str]:
    """Labels such as ``'b0.a0'`` for items along a segment ``[0, length]`` (doors and windows
    along their wall): ``coords`` (n, d), axis 0 the position along it, the others as in
    :func:`rank_labels` (the sill height).

    An item in the segment's outer parts is labelled by the end it lies nearer to, by its own
    position (``'a'`` the start, ``'b'`` the end), and its ordinal counted from that end
    (:func:`cluster_ranks`, clustered at ``tol``), then the :func:`rank_labels` of the other axes
    within its cluster; the items within ``MIDDLE_SHARE`` of the length of the middle are
    ``'m'`` and their :func:`rank_labels` among themselves.  :func:`rank_labels` alone decides
    the nearer end by the item's rank, so with one item lost the others changed ends: of two
    windows ``a0`` and ``b0``, the one a re-survey kept became ``a0``, the id of the one it lost
    (room_scan2 thinned by half).  Here an item added or lost renumbers only the items between
    it and its own end (or the middle ones).  (A segment of no length: :func:`rank_labels`.)
    """
    import numpy as np

    c = np.asarray(coords, float)
    if not c.size:
        return []
    c = c.reshape(len(c), -1)
    L = float(length)
    if not (np.isfinite(L) and L > 0):
        return rank_labels(c, tol)
    u = c[:, 0]
    band = max(tol, MIDDLE_SHARE * L)
    side = np.where(u < 0.5 * L - band, "a", np.where(u > 0.5 * L + band, "b", "m"))
    labels = [""] * len(c)
    mid = np.flatnonzero(side == "m")
    for i, lab in zip(mid, rank_labels(c[mid], tol)):
        labels[i] = f"m.{lab}"
    for s in ("a", "b"):
        idx = np.flatnonzero(side == s)
        if not len(idx):
            continue
        ranks = cluster_ranks(L - u[idx] if s == "b" else u[idx], tol)
        for r in np.unique(ranks):
            members = idx[ranks == r]
            rest = c[members, 1:] if c.shape[1] > 1 else np.zeros((len(members), 1))
            for i, sub in zip(members, rank_labels(rest, tol)):
                labels[i] = f"{s}{int(r)}.{sub}"
    return labels


def frame_angle(normals) -> float:
    """The building's plan orientation in radians, in [-pi/4, pi/4): the mean of the wall
    normals' directions modulo a right angle (the circular mean of 4 x angle)."""
    import numpy as np

    n = np.asarray(normals, float).reshape(-1, 3)
    if not len(n):
        return 0.0
    a = np.arctan2(n[:, 1], n[:, 0])
    w = np.hypot(n[:, 0], n[:, 1])
    return float(np.arctan2((w * np.sin(4 * a)).sum(), (w * np.cos(4 * a)).sum()) / 4.0)


def direction_label(normal, theta0: float, sector_deg: float) -> str:
    """``'d0'``..``'d3'``: the right angle of the building frame (``theta0``) a wall faces,
    when within 20 degrees of one (boundaries 45 degrees from the walls of a rectangular
    plan, never reached by noise); else ``'o<k>'``, its sector of ``sector_deg`` in that frame."""
    import math

    deg = math.degrees(math.atan2(normal[1], normal[0]) - theta0) % 360.0
    q = round(deg / 90.0)
    if abs(deg - 90.0 * q) <= 20.0:
        return f"d{q % 4}"
    return f"o{int(round(deg / sector_deg)) % int(round(360.0 / sector_deg))}"


class Kernel:
    """One IFC file being written: its header, owner history and deterministic GlobalIds.

    Parameters
    ----------
    schema : "IFC4" or "IFC2X3"
    ident : str
        :func:`identity` of what the file describes; mixed into every GlobalId.
    stamp : int
        Epoch seconds (:func:`epoch`).
    file_name, author, organization : header fields
    f : ifcopenshell.file, optional
        An existing file to add to (deviation.ifc: a copy of the design); default a new one.
    """

    def __init__(self, schema: str, ident: str, stamp: int, file_name: str = "model.ifc",
                 author: str = "pcrecon", organization: str = ORGANIZATION, f=None):
        import ifcopenshell

        self.f = f if f is not None else ifcopenshell.file(schema=schema)
        self.schema = self.f.schema
        self.v2x3 = self.schema == "IFC2X3"
        self.ident = ident
        self.stamp = int(stamp)
        self._keys: set = set()
        self._aggregates: dict = {}
        self._containers: dict = {}
        self._key_of: dict = {}  # entity id -> key (relationships and psets derive theirs from it)
        self.header(file_name, author, organization)
        self.history = self.owner_history(author, organization)

    # ---- header and owner history -----------------------------------------------------------
    def header(self, file_name, author, organization):
        import ifcopenshell

        f = self.f
        stamp = _dt.datetime.fromtimestamp(self.stamp, tz=_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S")
        f.header.file_description.description = (f"ViewDefinition [{VIEWS.get(self.schema, VIEWS['IFC4'])}]",)
        f.header.file_name.name = str(file_name)
        f.header.file_name.time_stamp = stamp
        f.header.file_name.author = (str(author),)
        f.header.file_name.organization = (str(organization),)
        f.header.file_name.preprocessor_version = f"IfcOpenShell {ifcopenshell.version}"
        f.header.file_name.originating_system = originating_system()
        f.header.file_name.authorization = str(author)

    def owner_history(self, author, organization):
        """One IfcOwnerHistory (pcrecon the owning application) shared by every entity written."""
        import pcrecon

        f = self.f
        ident = "Id" if self.v2x3 else "Identification"
        person = f.create_entity("IfcPerson", FamilyName=str(author), **{ident: str(author)})
        org = f.create_entity("IfcOrganization", Name=str(organization), **{ident: str(organization)})
        user = f.create_entity("IfcPersonAndOrganization", person, org)
        dev = f.create_entity("IfcOrganization", Name=COMPANY, **{ident: "pcrecon"})
        app = f.create_entity("IfcApplication", ApplicationDeveloper=dev, Version=pcrecon.__version__,
                              ApplicationFullName=APPLICATION, ApplicationIdentifier="pcrecon")
        return f.create_entity("IfcOwnerHistory", OwningUser=user, OwningApplication=app, State="READWRITE",
                               ChangeAction="ADDED", LastModifiedDate=self.stamp, LastModifyingUser=user,
                               LastModifyingApplication=app, CreationDate=self.stamp)

    # ---- ids and entities -------------------------------------------------------------------
    def guid(self, key: str) -> str:
        """GlobalId of the entity ``key`` (unique in the file) of this file's identity."""
        import ifcopenshell.guid

        if key in self._keys:
            raise IfcError(f"two IFC entities have the same identity key {key!r}; the writer must tell them apart")
        self._keys.add(key)
        return ifcopenshell.guid.compress(uuid.uuid5(NAMESPACE, f"{self.ident}|{key}").hex)

    def unique(self, key: str) -> str:
        """``key``, or ``key#2``, ``key#3``... when already used (two elements the rounding merged;
        callers visit them in a stable order, so the numbering is reproducible)."""
        k, n = key, 1
        while k in self._keys:
            n += 1
            k = f"{key}#{n}"
        return k

    def root(self, ifc_class: str, key: str, name=None, **attrs):
        """A new IfcRoot entity with the shared owner history and the GlobalId of ``key``."""
        e = self.f.create_entity(ifc_class, GlobalId=self.guid(key), OwnerHistory=self.history, **attrs)
        self._key_of[e.id()] = key
        if name:
            e.Name = name
        if self.v2x3 and e.is_a("IfcSpatialStructureElement"):
            e.CompositionType = "ELEMENT"
        if e.is_a("IfcElementType") and hasattr(e, "PredefinedType") and not e.PredefinedType:
            e.PredefinedType = "NOTDEFINED"
        return e

    def key(self, entity) -> str:
        return self._key_of.get(entity.id()) or entity.GlobalId

    def aggregate(self, products, relating):
        rel = self._aggregates.get(relating.id())
        if rel is None:
            self._aggregates[relating.id()] = self.root(
                "IfcRelAggregates", f"aggregates|{self.key(relating)}", RelatingObject=relating,
                RelatedObjects=list(products))
        else:
            rel.RelatedObjects = list(rel.RelatedObjects) + list(products)

    def contain(self, products, structure):
        rel = self._containers.get(structure.id())
        if rel is None:
            self._containers[structure.id()] = self.root(
                "IfcRelContainedInSpatialStructure", f"contains|{self.key(structure)}",
                RelatedElements=list(products), RelatingStructure=structure)
        else:
            rel.RelatedElements = list(rel.RelatedElements) + list(products)

    def assign_type(self, objects, relating_type):
        """IfcRelDefinesByType; the type then dictates PredefinedType / ObjectType / operation
        types (BLT001, BLT002), so the occurrences' own are left unset."""
        self.root("IfcRelDefinesByType", f"types|{self.key(relating_type)}", RelatedObjects=list(objects),
                  RelatingType=relating_type)
        predefined = getattr(relating_type, "PredefinedType", None)
        for o in objects:
            if predefined is not None and predefined != "NOTDEFINED":
                o.ObjectType = None
                if hasattr(o, "PredefinedType"):
                    o.PredefinedType = None
            for attr in ("OperationType", "PartitioningType"):
                if hasattr(o, attr) and hasattr(relating_type, attr):
                    setattr(o, attr, None)

    def associate_material(self, products, material, key: str):
        # (unique: two thicknesses the millimetre rounding merged are two relations)
        return self.root("IfcRelAssociatesMaterial", self.unique(f"material|{key}"), RelatedObjects=list(products),
                         RelatingMaterial=material)

    def define(self, products, definition):
        products = list(products)
        return self.root("IfcRelDefinesByProperties", f"defines|{self.key(definition)}", RelatedObjects=products,
                         RelatingPropertyDefinition=definition)

    def value(self, name, v):
        """A property value entity: measure entities as given, else the template's type."""
        if hasattr(v, "is_a"):
            return v
        t = PROPERTY_TYPES.get(name)
        if t is None:
            t = ("IfcBoolean" if isinstance(v, bool) else "IfcInteger" if isinstance(v, int)
                 else "IfcReal" if isinstance(v, float) else "IfcLabel")
        if t == "IfcCountMeasure":
            v = int(v)
        return self.f.create_entity(t, v)

    def pset(self, product, name, props, key=None):
        """Property set ``name`` on ``product``; ``Status`` (IFC4) as PEnum_ElementStatus."""
        f = self.f
        p = self.root("IfcPropertySet", key or f"pset|{name}|{self.key(product)}", name=name)
        self.define([product], p)
        values = []
        for k, v in props.items():
            if k == "Status" and name.startswith("Pset_"):
                if self.v2x3:
                    continue  # IFC2X3's Pset_*Common have no Status
                values.append(self.status(v))
                continue
            values.append(f.create_entity("IfcPropertySingleValue", k, None, self.value(k, v), None))
        p.HasProperties = values
        return p

    def status(self, value: str):
        if value not in ELEMENT_STATUS:
            raise IfcError(f"Status {value!r} is not one of PEnum_ElementStatus {ELEMENT_STATUS}")
        f = self.f
        if not hasattr(self, "_status_enum"):
            self._status_enum = f.create_entity("IfcPropertyEnumeration", "PEnum_ElementStatus",
                                                [f.createIfcLabel(s) for s in ELEMENT_STATUS], None)
        return f.create_entity("IfcPropertyEnumeratedValue", "Status", None, [f.createIfcLabel(value)],
                               self._status_enum)

    def qto(self, product, name4, quantities, method="BaseQuantities"):
        """Element quantities (IFC2X3: the set is named BaseQuantities); kind from the name's ending."""
        f = self.f
        name = "BaseQuantities" if self.v2x3 else name4
        q = self.root("IfcElementQuantity", f"qto|{name}|{self.key(product)}", name=name,
                      MethodOfMeasurement=method)
        self.define([product], q)
        out = []
        for k, v in quantities.items():
            kind = "Area" if k.endswith("Area") else "Volume" if k.endswith("Volume") else "Length"
            args = [k, None, None, float(v)] + ([] if self.v2x3 else [None])
            out.append(f.create_entity(f"IfcQuantity{kind}", *args))
        q.Quantities = out
        return q

    # ---- presentation: surface styles per class, presentation layers -----------------------
    def style(self, name: str, rgb, transparency: float = 0.0):
        """A named IfcSurfaceStyle (cached): what viewers colour the class's bodies with."""
        cache = self.__dict__.setdefault("_styles", {})
        if name not in cache:
            f = self.f
            colour = f.create_entity("IfcColourRgb", None, *(float(c) for c in rgb))
            rendering = f.create_entity("IfcSurfaceStyleRendering", SurfaceColour=colour,
                                        Transparency=float(transparency), ReflectanceMethod="NOTDEFINED")
            cache[name] = f.create_entity("IfcSurfaceStyle", Name=name, Side="BOTH", Styles=[rendering])
        return cache[name]

    def styled(self, items, style):
        """Attach ``style`` to representation items (IFC2X3 through a style assignment)."""
        f = self.f
        styles = [f.create_entity("IfcPresentationStyleAssignment", [style])] if self.v2x3 else [style]
        for it in items:
            f.create_entity("IfcStyledItem", Item=it, Styles=styles)

    def layer(self, name: str, representation):
        """Put a shape representation on the presentation layer ``name`` (written by :meth:`finish`)."""
        self.__dict__.setdefault("_layers", {}).setdefault(name, []).append(representation)

    def finish(self):
        for name, reps in sorted(self.__dict__.get("_layers", {}).items()):
            self.f.create_entity("IfcPresentationLayerAssignment", Name=name, AssignedItems=reps)
        return self.f
