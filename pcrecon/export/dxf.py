"""DXF wireframe (the paper's deliverable, seed 001 section 3.6).

* DXF R2010 (AC1024), ``$INSUNITS`` = 6 (metres), ``$MEASUREMENT`` = 1 (metric);
* one 3D ``LINE`` per wireframe edge of :attr:`BuildingModel.wireframe`, on one
  layer per class: ``ROOM_EDGES`` (the interior solid's edges), ``DOORS``,
  ``WINDOWS`` (the openings' rectangles);
* ``$EXTMIN``/``$EXTMAX`` (and the model space layout's extents) are the
  wireframe's bounding box, so a CAD program opens zoomed to it;
* coordinates are GLOBAL: ``local + model.offset``.  Surveyors and CAD users
  overlay the wireframe on their site plan and on the scan in its original
  coordinates, and DXF stores doubles (written with the shortest repr that
  reads back to the same double), so UTM-scale values keep sub-millimetre
  precision.  (The OBJ, meant for float32 mesh viewers, stays local; see
  :mod:`pcrecon.export.obj`.)

Two writers give the same bytes:

* :func:`write_dxf` (what ``build`` uses) fills a document that ezdxf wrote,
  the package data ``export/data/dxf_r2010_wireframe.dxf`` (with its handles in
  ``dxf_r2010_wireframe.json``), with the layers and lines.  Importing
  ezdxf costs about 0.3 s of CPU (it loads fontTools, pyparsing and its whole
  entity library), which on a two-core machine is a tenth of a 3.6 M point
  build; the lines themselves take a millisecond to write.
* :func:`write_dxf_ezdxf` builds the same document with ezdxf's object model.
  It is the reference: :func:`make_template` makes the template with it, and
  the tests check that both writers give the same bytes and that ezdxf's
  auditor and GDAL read the result.
"""

from __future__ import annotations

import os
from contextlib import contextmanager

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.io.atomic import atomic_path
from pcrecon.model import BuildingModel

#: wireframe kind -> (layer name, ACI colour)
LAYERS: dict = {
    "room": ("ROOM_EDGES", 7),
    "door": ("DOORS", 3),
    "window": ("WINDOWS", 5),
}
#: ACI colour of a layer for any other kind (red)
OTHER_COLOUR = 1
#: characters a DXF layer name must not contain (ezdxf's set, and '|', which AutoCAD keeps for xrefs)
_BAD_NAME = frozenset('<>/\\":;?*|=`')


def layer_of(kind: str) -> str:
    """DXF layer name of a wireframe edge kind."""
    return LAYERS[kind][0] if kind in LAYERS else str(kind).upper()


def _edges(model: BuildingModel) -> tuple[np.ndarray, list, list]:
    """Global edge coordinates (e, 2, 3), the layer of each edge, and the extra
    layers (name, colour) beyond :data:`LAYERS`, in the order they are added."""
    wf = np.asarray(model.wireframe, dtype=np.float64).reshape(-1, 2, 3)
    kinds = [str(k) for k in np.asarray(model.wireframe_kinds).reshape(-1)]
    if len(kinds) != len(wf):
        raise InvalidParameter(
            f"model.wireframe has {len(wf)} edges but wireframe_kinds has {len(kinds)} entries; "
            "they must match one to one"
        )
    if not np.isfinite(wf).all():
        raise InvalidParameter("model.wireframe contains NaN/inf coordinates; cannot write a DXF")
    off = np.asarray(model.offset, dtype=np.float64).reshape(3)
    standard = {name for name, _ in LAYERS.values()}
    extra = []
    for k in sorted(set(kinds) - set(LAYERS)):
        name = layer_of(k)
        if not name or _BAD_NAME.intersection(name) or any(ord(ch) < 32 for ch in name):
            raise InvalidParameter(
                f"wireframe kind {k!r} would be the DXF layer {name!r}, which DXF does not allow (a layer "
                "name is not empty and has no control characters and none of < > / \\ \" : ; ? * | = `); "
                "use kinds such as 'room', 'door', 'window' or plain words")
        if name not in standard and name not in (n for n, _ in extra):
            extra.append((name, OTHER_COLOUR))
    return wf + off, [layer_of(k) for k in kinds], extra


def write_dxf(path: str | os.PathLike, model: BuildingModel) -> None:
    """Write the wireframe as 3D LINE entities, one layer per class, global coordinates.

    Parameters
    ----------
    path : path-like
        Output ``.dxf`` file (written atomically).
    model : BuildingModel or Building
        ``wireframe`` (e, 2, 3) local metres and ``wireframe_kinds`` (e,) are read; a
        :class:`~pcrecon.building.model.Building` gets the layers of :mod:`pcrecon.export.dxf_building`.
    """
    from pcrecon.building.model import Building

    if isinstance(model, Building):  # a whole building: a layer per room and per storey's elements
        from pcrecon.export.dxf_building import building_edges

        g, layers, extra = building_edges(model)
    else:
        g, layers, extra = _edges(model)
    text = render(g, layers, extra)
    with atomic_path(path) as tmp:
        # R2007 and later are UTF-8; "\n" line ends, as ezdxf writes them
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)


# -- the template writer -------------------------------------------------------

#: group codes whose values are handles (hex): the DXF reference's 5 (handle),
#: 105 (DIMSTYLE handle), 320-369 (pointers and owners), 390-399, 480-481, 1005
_HANDLE_CODES = frozenset([5, 105, *range(320, 370), *range(390, 400), 480, 481, 1005])


#: the template document and its handles, package data made by :func:`write_template`
TEMPLATE_NAME = "dxf_r2010_wireframe"


def template_meta() -> dict:
    """``ezdxf_version``, ``base_handle`` (handle of the first object added to the
    document) and ``model_space`` (handle of the *Model_Space block record, owner of
    the lines) of the stored template."""
    import json
    from importlib.resources import files

    return json.loads(files("pcrecon.export").joinpath("data", TEMPLATE_NAME + ".json").read_text())


def _template() -> tuple:
    # (code, value) pairs of the template document and its handles; read once per process
    global _TEMPLATE
    if _TEMPLATE is None:
        from importlib.resources import files

        text = files("pcrecon.export").joinpath("data", TEMPLATE_NAME + ".dxf").read_text(encoding="utf-8")
        lines = text.split("\n")
        if lines[-1] == "":
            lines.pop()
        _TEMPLATE = ([(int(lines[i]), lines[i + 1]) for i in range(0, len(lines), 2)], template_meta())
    return _TEMPLATE


_TEMPLATE = None


def _tag(code: int, value) -> str:
    # ezdxf's tag format: the code right-aligned in three columns; floats as str()
    return f"{code:3d}\n{value}\n"


def render(g: np.ndarray, layers: list, extra: list) -> str:
    """The DXF text of a wireframe.

    Parameters
    ----------
    g : (e, 2, 3) float64, metres (global)
        Start and end of each line.
    layers : list of str, length e
        Layer of each line.
    extra : list of (str, int)
        Layers beyond :data:`LAYERS` (name, ACI colour), in order.

    Returns
    -------
    str
        What :func:`write_dxf_ezdxf` writes for the same lines, byte for byte.

    Notes
    -----
    The template is ezdxf's document with the three standard layers and no
    lines.  ezdxf numbers handles in the order objects are made: the extra
    layers, then the lines, take the handles from ``BASE_HANDLE`` on, and
    everything ezdxf makes while saving (two APPIDs, its metadata) moves up by
    as many.  So: every handle of the template from ``BASE_HANDLE`` on is
    shifted, the extra layers (copies of the last standard layer's record)
    and the lines are inserted, and the counts and extents updated.
    """
    pairs, meta = _template()
    g = np.asarray(g, dtype=np.float64).reshape(-1, 2, 3)
    base = int(meta["base_handle"], 16)
    shift = len(extra) + len(g)
    out: list = []
    section = table = None
    layer_record: list = []  # the last LAYER record read: the model of the extra ones
    in_layer_record = count_pending = layout_model = False
    extents = None
    if len(g):
        flat = g.reshape(-1, 3)
        extents = (flat.min(axis=0), flat.max(axis=0))
    pending_ext = None  # header variable whose 10/20/30 follow
    prev = None
    for code, value in pairs:
        if code in _HANDLE_CODES and int(value, 16) >= base:
            value = format(int(value, 16) + shift, "X")
        if code == 0:
            if value == "ENDSEC":
                if section == "ENTITIES":
                    out.append(_lines(g, layers, base + len(extra), meta["model_space"]))
                section = None
            elif value == "ENDTAB":
                if table == "LAYER":
                    out.append(_layers(layer_record, extra, base))
                table = None
            in_layer_record = table == "LAYER" and value == "LAYER"
            if in_layer_record:
                layer_record = []
            layout_model = False
        elif code == 2 and prev == (0, "SECTION"):
            section = value
        elif code == 2 and prev == (0, "TABLE"):
            table = value
            count_pending = value == "LAYER"  # the table head's record count (70) follows
        elif code == 70 and count_pending:
            value = int(value) + len(extra)
            count_pending = False
        elif section == "HEADER" and code == 9:
            pending_ext = value if value in ("$EXTMIN", "$EXTMAX") else None
        elif section == "HEADER" and pending_ext and extents is not None and code in (10, 20, 30):
            value = repr(float(extents[pending_ext == "$EXTMAX"][code // 10 - 1]))
        elif section == "OBJECTS" and code == 1 and value == "Model" and prev == (100, "AcDbLayout"):
            layout_model = True  # the model space's LAYOUT object
        elif layout_model and extents is not None and code in (14, 24, 34, 15, 25, 35):
            value = repr(float(extents[code % 10 == 5][code // 10 - 1]))
        if in_layer_record:
            layer_record.append((code, value))
        out.append(_tag(code, value))
        prev = (code, value)
    return "".join(out)


def _layers(record: list, extra: list, base: int) -> str:
    # extra LAYER records: the last standard layer's record with a new handle, name and colour
    out = []
    for n, (name, colour) in enumerate(extra):
        for code, value in record:
            if code == 5:
                value = format(base + n, "X")
            elif code == 2:
                value = name
            elif code == 62:
                value = colour
            out.append(_tag(code, value))
    return "".join(out)


def _lines(g: np.ndarray, layers: list, first: int, owner: str) -> str:
    out = []
    for k, ((a, b), layer) in enumerate(zip(g.tolist(), layers)):
        out.append(f"  0\nLINE\n  5\n{first + k:X}\n330\n{owner}\n100\nAcDbEntity\n  8\n{layer}\n100\nAcDbLine\n"
                   f" 10\n{a[0]!r}\n 20\n{a[1]!r}\n 30\n{a[2]!r}\n 11\n{b[0]!r}\n 21\n{b[1]!r}\n 31\n{b[2]!r}\n")
    return "".join(out)


# -- the reference writer (ezdxf) -------------------------------------------------

def write_dxf_ezdxf(path: str | os.PathLike, model: BuildingModel) -> None:
    """:func:`write_dxf` with ezdxf's document model (the reference; same bytes)."""
    g, layers, extra = _edges(model)
    with fixed_metadata():
        doc = _ezdxf_document(g, layers, extra)
        with atomic_path(path) as tmp:
            doc.saveas(tmp)


@contextmanager
def fixed_metadata():
    """Same document, same bytes, for every DXF pcrecon writes with ezdxf.

    Inside the block ezdxf saves its fixed metadata (creation/update dates and
    document GUIDs) instead of the clock and random GUIDs.  The option is global
    in ezdxf, so it is restored on leaving, for the caller's own documents.
    """
    import ezdxf

    fixed = ezdxf.options.write_fixed_meta_data_for_testing
    ezdxf.options.write_fixed_meta_data_for_testing = True
    try:
        yield
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = fixed


def fixed_classes(doc) -> None:
    """Add the CLASS entries ezdxf requires now, in a fixed order.

    ezdxf adds them from a set when saving, so their order (and the file's bytes)
    would follow the interpreter's hash seed.
    """
    from collections import OrderedDict

    doc.classes.add_required_classes(doc.dxfversion)
    doc.classes.classes = OrderedDict(sorted(doc.classes.classes.items()))


def _ezdxf_document(g: np.ndarray, layers: list, extra: list):
    import ezdxf
    from ezdxf import units

    doc = ezdxf.new("R2010", setup=False)
    doc.units = units.M
    doc.header["$INSUNITS"] = 6
    doc.header["$MEASUREMENT"] = 1
    for name, colour in [*LAYERS.values(), *extra]:
        doc.layers.add(name, color=colour)
    msp = doc.modelspace()
    for (a, b), layer in zip(g.tolist(), layers):
        msp.add_line(tuple(a), tuple(b), dxfattribs={"layer": layer})
    if len(g):
        flat = g.reshape(-1, 3)
        lo, hi = tuple(map(float, flat.min(axis=0))), tuple(map(float, flat.max(axis=0)))
        # ezdxf copies the model space's extents into the header when saving
        # (except a zero-vector minimum, which it takes for "unset"): both are set
        msp.dxf.extmin, msp.dxf.extmax = lo, hi
        doc.header["$EXTMIN"], doc.header["$EXTMAX"] = lo, hi
    fixed_classes(doc)
    return doc


def make_template() -> tuple:
    """The template document (text) and its handles (dict), made with the installed ezdxf.

    Run ``python -m pcrecon.export.dxf`` after upgrading ezdxf: it rewrites the
    package data (a test says when the stored template and ezdxf disagree).
    """
    import io

    import ezdxf

    with fixed_metadata():
        empty = np.zeros((0, 2, 3))
        stream = io.StringIO()
        _ezdxf_document(empty, [], []).write(stream)
        # the handle a first added object takes, and the model space's block record
        probe = _ezdxf_document(empty, [], [])
        line = probe.modelspace().add_line((0, 0, 0), (1, 0, 0))
        base, owner = line.dxf.handle, line.dxf.owner
    return stream.getvalue(), {"base_handle": base, "ezdxf_version": ezdxf.__version__, "model_space": owner}


def write_template(folder) -> None:
    """Store :func:`make_template`'s document and handles in ``folder`` (the package data)."""
    import json
    from pathlib import Path

    text, meta = make_template()
    folder = Path(folder)
    (folder / (TEMPLATE_NAME + ".dxf")).write_text(text, encoding="utf-8", newline="")
    (folder / (TEMPLATE_NAME + ".json")).write_text(json.dumps(meta, indent=1, sort_keys=True))


if __name__ == "__main__":  # pragma: no cover - a maintainer's tool
    from pathlib import Path

    write_template(Path(__file__).parent / "data")
