"""Wavefront OBJ of the interior solid and its openings.

Coordinates are written in the *local* frame of the scan (``model.offset`` is
not added).  OBJ viewers (MeshLab, Blender, CloudCompare) load vertices as
float32, which keeps only about 7 significant digits: at UTM scale (5 000 000 m)
that is half a metre.  Local coordinates keep millimetres; the offset that
turns them into global coordinates (``global = local + offset``) and the CRS
are written in the header comments and in ``report.json``.  The DXF wireframe,
read by CAD software in double precision, is written in global coordinates.

Objects (``o`` and ``g`` with the same name):

* ``interior``: the closed interior solid, triangles counter-clockwise seen from
  outside (exactly :attr:`BuildingModel.solid`);
* ``door_<i>_wall_<w>`` / ``window_<i>_wall_<w>``: each opening as one quad on
  its wall face, ``i`` its index in :attr:`BuildingModel.openings`.
"""

from __future__ import annotations

import os

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.io.obj import write_obj as write_obj_file
from pcrecon.model import BuildingModel

def opening_name(index: int, opening) -> str:
    """Name of an opening's object in the OBJ (and elsewhere): ``door_0_wall_3``."""
    return f"{opening.kind}_{index}_wall_{opening.wall_id}"


def write_obj(path: str | os.PathLike, model: BuildingModel) -> None:
    """Write the interior solid and the openings as named OBJ objects.

    Parameters
    ----------
    path : path-like
        Output ``.obj`` file (written atomically).
    model : BuildingModel or Building
        Read only; vertices in the local frame are written unchanged.  A
        :class:`~pcrecon.building.model.Building` gets one object per room, per storey's walls,
        openings and slabs (:mod:`pcrecon.export.obj_building`).
    """
    from pcrecon.building.model import Building

    if isinstance(model, Building):
        from pcrecon.export.obj_building import building_objects

        header, objects = building_objects(model)
    else:
        v, f = checked_mesh(model.solid, "model.solid")
        objects = [("interior", v, f)]
        for i, op in enumerate(model.openings):
            # corners are counter-clockwise seen from inside the room: the quad faces the room
            objects.append((opening_name(i, op), np.asarray(op.corners, dtype=np.float64).reshape(4, 3),
                            [(0, 1, 2, 3)]))
        header = [f"openings {len(model.openings)}"]
    off = np.asarray(model.offset, dtype=np.float64).reshape(3)
    comments = [
        "pcrecon interior model (Wavefront OBJ)",
        "units: metres; coordinates in the scan's LOCAL frame",
        f"offset {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}  (global = local + offset)",
        f"crs {model.crs or 'none'}",
        *header,
    ]
    write_obj_file(path, objects, comments=comments, decimals=6, tags=("o", "g"))


def checked_mesh(mesh, what: str) -> tuple[np.ndarray, np.ndarray]:
    """(v, 3) float64 vertices and (f, 3) int64 faces of a :class:`~pcrecon.model.Mesh`, checked."""
    try:
        v = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    except (TypeError, ValueError) as exc:
        raise InvalidParameter(
            f"{what} must hold (v, 3) float vertices and (f, 3) integer faces; got {exc}"
        ) from exc
    if not np.isfinite(v).all():
        raise InvalidParameter(f"{what} has NaN/inf vertices; cannot write an OBJ")
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise InvalidParameter(
            f"{what} faces index vertices 0..{len(v) - 1} but range over {f.min()}..{f.max()}"
        )
    return v, f
