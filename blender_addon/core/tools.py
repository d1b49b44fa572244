"""Results of the other pcrecon tools -> meshes (no bpy).  All in the scan's local frame,
the frame the imported scan object uses, so results line up with it."""

from __future__ import annotations

import numpy as np

from .model import _BOX_FACES, MeshSpec


def edge_specs(run) -> list[MeshSpec]:
    """One edge mesh per segment kind (vertical / horizontal / oblique)."""
    out = []
    segs = run.result.segments
    for kind in sorted({s.kind for s in segs}):
        sel = [s for s in segs if s.kind == kind]
        v = np.array([[s.p0, s.p1] for s in sel], dtype=np.float64).reshape(-1, 3)
        out.append(MeshSpec(f"Edges {kind}", "edges", v, [], [(2 * i, 2 * i + 1) for i in range(len(sel))],
                            props={"segments": len(sel)}))
    return out


def cylinder(start, end, radius: float, sides: int = 8) -> tuple[np.ndarray, list]:
    """Vertices and faces of a closed prism of ``sides`` sides around the axis start-end."""
    a, b = np.asarray(start, np.float64), np.asarray(end, np.float64)
    d = b - a
    d /= max(np.linalg.norm(d), 1e-12)
    u = np.cross(d, [0, 0, 1.0] if abs(d[2]) < 0.9 else [1.0, 0, 0])
    u /= np.linalg.norm(u)
    w = np.cross(d, u)
    ang = np.arange(sides) * 2 * np.pi / sides
    ring = radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * w)
    v = np.r_[a + ring, b + ring]
    faces = [[i, (i + 1) % sides, sides + (i + 1) % sides, sides + i] for i in range(sides)]
    faces += [list(range(sides))[::-1], list(range(sides, 2 * sides))]
    return v, faces


def scaffold_specs(result) -> list[MeshSpec]:
    out = []
    for i, t in enumerate(result.tubes):
        v, f = cylinder(t.start, t.end, t.radius)
        out.append(MeshSpec(f"Tube {i + 1:03d} {t.role}", "tube", v, f,
                            props={"radius_m": float(t.radius), "role": t.role}))
    for i, tb in enumerate(result.toeboards):
        c, ax, sz = np.asarray(tb.centre), np.asarray(tb.axes), np.asarray(tb.size)
        signs = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
                          [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], float)
        v = c + (signs * sz / 2) @ ax
        out.append(MeshSpec(f"Toeboard {i + 1:02d}", "toeboard", v, _BOX_FACES,
                            props={"length_m": float(sz[0]), "height_m": float(sz[1])}))
    return out


def facade_specs(result) -> list[MeshSpec]:
    return [MeshSpec(f"Facade {f.id:03d} {f.kind}", "facade", np.asarray(f.border, np.float64),
                     [list(range(len(f.border)))] if len(f.border) >= 3 else [],
                     props={"points": int(f.n_points), "rms_m": float(f.rms)})
            for f in result.facades]
