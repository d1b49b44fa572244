"""DXF wireframe (the paper's deliverable, seed 001 section 3.6) with ezdxf.

* DXF R2010 (AC1024), ``$INSUNITS`` = 6 (metres), ``$MEASUREMENT`` = 1 (metric);
* one 3D ``LINE`` per wireframe edge of :attr:`BuildingModel.wireframe`, on one
  layer per class: ``ROOM_EDGES`` (the interior solid's edges), ``DOORS``,
  ``WINDOWS`` (the openings' rectangles);
* coordinates are GLOBAL: ``local + model.offset``.  Surveyors and CAD users
  overlay the wireframe on their site plan and on the scan in its original
  coordinates, and DXF stores doubles (ezdxf writes 16 significant digits),
  so UTM-scale values keep sub-millimetre precision.  (The OBJ, meant for
  float32 mesh viewers, stays local; see :mod:`pcrecon.export.obj`.)
"""

from __future__ import annotations

import os

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.export.atomic import atomic_path
from pcrecon.model import BuildingModel

#: wireframe kind -> (layer name, ACI colour)
LAYERS: dict = {
    "room": ("ROOM_EDGES", 7),
    "door": ("DOORS", 3),
    "window": ("WINDOWS", 5),
}


def layer_of(kind: str) -> str:
    """DXF layer name of a wireframe edge kind."""
    return LAYERS[kind][0] if kind in LAYERS else str(kind).upper()


def write_dxf(path: str | os.PathLike, model: BuildingModel) -> None:
    """Write the wireframe as 3D LINE entities, one layer per class, global coordinates.

    Parameters
    ----------
    path : path-like
        Output ``.dxf`` file (written atomically).
    model : BuildingModel
        ``wireframe`` (e, 2, 3) local metres and ``wireframe_kinds`` (e,) are read.
    """
    import ezdxf
    from ezdxf import units

    wf = np.asarray(model.wireframe, dtype=np.float64).reshape(-1, 2, 3)
    kinds = np.asarray(model.wireframe_kinds).reshape(-1)
    if len(kinds) != len(wf):
        raise InvalidParameter(
            f"model.wireframe has {len(wf)} edges but wireframe_kinds has {len(kinds)} entries; "
            "they must match one to one"
        )
    if not np.isfinite(wf).all():
        raise InvalidParameter("model.wireframe contains NaN/inf coordinates; cannot write a DXF")
    off = np.asarray(model.offset, dtype=np.float64).reshape(3)
    g = wf + off  # global coordinates

    # Same model, same bytes: ezdxf's fixed metadata (creation/update dates and
    # document GUIDs) instead of the clock and random GUIDs; the option is
    # global in ezdxf, so it is restored for the caller's own documents.
    fixed = ezdxf.options.write_fixed_meta_data_for_testing
    ezdxf.options.write_fixed_meta_data_for_testing = True
    try:
        _write(ezdxf, units, path, g, kinds)
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = fixed


def _write(ezdxf, units, path, g: np.ndarray, kinds: np.ndarray) -> None:
    doc = ezdxf.new("R2010", setup=False)
    doc.units = units.M
    doc.header["$INSUNITS"] = 6
    doc.header["$MEASUREMENT"] = 1
    used = [k for k in LAYERS] + sorted({str(k) for k in kinds} - set(LAYERS))
    for k in used:
        name = layer_of(k)
        if name not in doc.layers:
            doc.layers.add(name, color=LAYERS.get(k, (None, 1))[1])
    msp = doc.modelspace()
    for (a, b), k in zip(g, kinds):
        msp.add_line(tuple(map(float, a)), tuple(map(float, b)), dxfattribs={"layer": layer_of(str(k))})
    if len(g):
        flat = g.reshape(-1, 3)
        doc.header["$EXTMIN"] = tuple(map(float, flat.min(axis=0)))
        doc.header["$EXTMAX"] = tuple(map(float, flat.max(axis=0)))
    # ezdxf adds the required CLASS entries from a set, so their order (and the file's bytes)
    # would follow the interpreter's hash seed: add them now, in a fixed order
    from collections import OrderedDict

    doc.classes.add_required_classes(doc.dxfversion)
    doc.classes.classes = OrderedDict(sorted(doc.classes.classes.items()))
    with atomic_path(path) as tmp:
        doc.saveas(tmp)
