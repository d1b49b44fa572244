"""The one Wavefront OBJ writer: named objects of vertices and polygon faces.

Used by the building (``model.obj``), scaffold (``scaffold.obj``) and facade
(``lod1.obj``) exports; each decides what its objects are, this module how they
are written (ASCII, ``\\n`` line ends, 1-based indices, written atomically).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from pcrecon.io.atomic import atomic_path


def obj_lines(objects: Iterable[tuple], *, comments: Sequence[str] = (), decimals: int = 6,
              tags: Sequence[str] = ("o",)) -> list[str]:
    """The lines (each ending in ``\\n``) of an OBJ file.

    Parameters
    ----------
    objects : iterable of (name, vertices (v, 3) float, faces)
        ``faces``: (f, k) int array or a sequence of index sequences (polygons of any
        size), 0-based into this object's ``vertices``.  A ``name`` of None continues
        the previous object (its vertices and faces follow without a new tag line).
    comments : lines written first, each as ``# <line>``
    decimals : digits after the point of the vertex coordinates (metres: 6 = micrometres)
    tags : the statements that open an object, each followed by its name (``o``, ``g``)
    """
    fmt = "v {0:.%df} {1:.%df} {2:.%df}\n" % (decimals, decimals, decimals)
    lines = [f"# {c}\n" for c in comments]
    base = 1
    for name, v, f in objects:
        if name is not None:
            lines += [f"{t} {name}\n" for t in tags]
        v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
        lines += [fmt.format(*p) for p in v]
        lines += ["f " + " ".join(str(int(i) + base) for i in face) + "\n" for face in f]
        base += len(v)
    return lines


def write_obj(path: str | os.PathLike, objects: Iterable[tuple], *, comments: Sequence[str] = (),
              decimals: int = 6, tags: Sequence[str] = ("o",)) -> Path:
    """Write :func:`obj_lines` to ``path`` atomically; returns the path."""
    path = Path(path)
    lines = obj_lines(objects, comments=comments, decimals=decimals, tags=tags)
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.writelines(lines)
    return path
