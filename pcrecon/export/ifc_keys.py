"""GlobalId keys of the single-room IFC writer: what an element is, and its ordinal among similar ones.

:class:`KeysMixin` is mixed into :class:`pcrecon.export.ifc._Writer`: keys from the storey, the
role, the direction and the ordinal by position, clustered at :data:`GUID_TOLERANCE` (a re-survey
keeps them), made unique by the kernel (:mod:`pcrecon.export.ifc_kernel`).
"""

from __future__ import annotations

import math

import numpy as np

from pcrecon.export.ifc_kernel import direction_label, frame_angle, rank_labels, rounded


#: metres: positions in GlobalId keys are rounded to this, the survey's tolerance (LOD 200 /
#: USIBD LOA20 is +-15..50 mm): a re-survey moves a wall by millimetres, never by this much
GUID_TOLERANCE = 0.05
#: metres: the plan centre of the building in its identity is rounded this coarsely, so that a
#: re-survey keeps it (a centre that moves by d crosses a cell boundary with chance ~2 d / 10 m
#: per axis: 0.2 % for 1 cm) and a building elsewhere does not.  (The extent's six bounds on a
#: 1 m grid and the area on a 2 m^2 grid, before, changed every id of ~1 run in 6.)
IDENTITY_GRID = 10.0
#: degrees: wall orientation sectors in GlobalId keys
ANGLE_SECTOR = 10.0
#: the floor area and the height of the model in the identity, in bins of this ratio (two rooms
#: at one place differ; a value that changes by 1 % crosses a bin boundary with chance ~1/17)
AREA_BIN_RATIO = 2.0 ** 0.25


def _centroid(polys) -> np.ndarray:
    pts = np.concatenate([np.asarray(p, float).reshape(-1, 3)[:, :3] for p in polys]) if polys else np.zeros((1, 3))
    return pts.mean(axis=0)


class KeysMixin:
    """GlobalId keys; needs ``self.k`` (the kernel), ``self.offset``, ``self.model`` and ``self.layout``."""

    # ---- keys: what an element is, and its ordinal among similar ones by position ----------
    def gkey(self, p) -> str:
        return rounded(np.asarray(p, float).reshape(-1)[:3] + self.offset, GUID_TOLERANCE)

    def wall_keys_of(self, walls, faces) -> dict:
        """{face id: key} of every wall: its storey, the right angle of the building frame it
        faces (:func:`~pcrecon.export.ifc_kernel.direction_label`), and its ordinal among the
        walls of that storey and direction: first by the offset of its plane along its normal,
        then (walls in one plane) along the wall, then (pieces above one another, beside a stair)
        by height (:func:`~pcrecon.export.ifc_kernel.rank_labels`, clustered at ``GUID_TOLERANCE``).
        The mid-point of its room face is the position.
        No grid: a wall that moves by less than the tolerance keeps its key wherever it lies."""
        theta0 = frame_angle([faces[wp.face_id].normal for wp in walls])
        groups: dict = {}
        for wp in walls:
            face = faces[wp.face_id]
            n = np.asarray(face.normal, float)
            c = np.asarray(face.corners, float)
            mid = 0.5 * (c.min(0) + c.max(0))
            k = self.layout.storey_of(wp.origin[2])
            label = direction_label(n, theta0, ANGLE_SECTOR)
            # the frame's axes for that direction: offset along the normal, position along the wall
            a = theta0 + (math.radians(90.0 * int(label[1:])) if label[0] == "d" else math.atan2(n[1], n[0]))
            u, t = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
            groups.setdefault((k, label), []).append((wp.face_id, (float(mid[:2] @ u), float(mid[:2] @ t),
                                                                  float(mid[2]))))
        keys = {}
        for (k, label), items in sorted(groups.items()):
            for (fid, _), r in zip(items, rank_labels([xy for _, xy in items], GUID_TOLERANCE)):
                keys[fid] = self.k.unique(f"wall|s{k}|{label}|{r}")
        return keys

    def level_key(self, role, level, z) -> str:
        """Key of a slab, covering or stair on ``level``: its role and the level's ordinal among
        the model's levels of its kind (floors, ceilings) by elevation, then (levels at one
        height) by plan position."""
        if not hasattr(self, "_level_labels"):
            self._level_labels = {}
            for kind in sorted({v.kind for v in self.model.levels}):
                lv = [v for v in self.model.levels if v.kind == kind]
                pos = [[v.elevation, *_centroid(v.polygons)[:2]] for v in lv]
                self._level_labels.update({id(v): r for v, r in zip(lv, rank_labels(pos, GUID_TOLERANCE))})
        return self.k.unique(f"{role}|{self._level_labels.get(id(level), self.gkey(_centroid(level.polygons)))}")
