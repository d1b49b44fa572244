"""Hand-built result objects shared by the exporter tests (exact, no reconstruction involved)."""

import numpy as np


def box_model(offset=(500000.0, 5400000.0, 120.0), with_openings=True, rotation=0.3):
    """A 5 x 4 x 3 m room (pose frame [0,5]x[0,4]x[0,3]) with a door and a window, by hand."""
    import trimesh

    from pcrecon.model import BuildingModel, Cuboid, Level, Mesh, Opening, Projection, WallFace

    pivot = np.array([2.0, -1.0, 0.0])
    c, s = np.cos(rotation), np.sin(rotation)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def local(p):  # pose-normalised -> local, inverse of R @ (p - pivot)
        return np.asarray(p, float) @ R + pivot

    box = trimesh.creation.box(bounds=[[0, 0, 0], [5, 4, 3]])
    solid = Mesh(local(box.vertices), np.asarray(box.faces, dtype=np.int64))
    corners = local([[x, y, z] for x in (0, 5) for y in (0, 4) for z in (0, 3)])
    # walls: south (y=0, normal +y, runs along -x), east, north, west
    walls = []
    for wid, (p0, p1, n) in enumerate([((5, 0), (0, 0), (0, 1, 0)), ((5, 4), (5, 0), (-1, 0, 0)),
                                        ((0, 4), (5, 4), (0, -1, 0)), ((0, 0), (0, 4), (1, 0, 0))]):
        q = [[*p0, 0], [*p1, 0], [*p1, 3], [*p0, 3]]
        walls.append(WallFace(wid, local(q), np.asarray(n, float) @ R))
    openings = []
    if with_openings:
        door = [[3.9, 0, 0], [3.0, 0, 0], [3.0, 0, 2.1], [3.9, 0, 2.1]]
        win = [[5, 1.0, 0.9], [5, 2.5, 0.9], [5, 2.5, 2.1], [5, 1.0, 2.1]]
        openings = [Opening("door", 0, local(door)), Opening("window", 1, local(win))]
    edges = []
    for a in range(8):
        for b in range(a + 1, 8):
            pa, pb = corners[a], corners[b]
            qa, qb = (pa - pivot) @ R.T, (pb - pivot) @ R.T
            if np.sum(np.abs(qa - qb) > 1e-9) == 1:
                edges.append((pa, pb))
    kinds = ["room"] * len(edges)
    for op in openings:
        cc = np.asarray(op.corners)
        for k in range(4):
            edges.append((cc[k], cc[(k + 1) % 4]))
            kinds.append(op.kind)
    img = np.zeros((40, 50), bool)
    img[2:38, 2:48] = True
    projs = (
        Projection("XY", img, np.array([-0.25, -0.2]), 0.11, np.array([[0, 0], [5, 0], [5, 4], [0, 4.0]]),
                   np.array([[0, 0], [5, 0], [5, 4], [0, 4.0]])),
        Projection("XZ", img[:30], np.array([-0.25, -0.2]), 0.11, np.array([[0, 0], [5, 0], [5, 3], [0, 3.0]]),
                   np.array([[0, 0], [5, 0], [5, 3], [0, 3.0]])),
        Projection("YZ", img[:30, :40], np.array([-0.2, -0.2]), 0.11, np.array([[0, 0], [4, 0], [4, 3], [0, 3.0]]),
                   np.array([[0, 0], [4, 0], [4, 3], [0, 3.0]])),
    )
    return BuildingModel(
        solid=solid,
        cuboids=(Cuboid(np.zeros(3), np.array([5.0, 4.0, 3.0])),),
        rotation=rotation,
        pivot=pivot,
        corners=corners,
        wall_faces=tuple(walls),
        openings=tuple(openings),
        levels=(Level("floor", 0.0, (local([[0, 0, 0], [5, 0, 0], [5, 4, 0], [0, 4, 0]]),)),
                Level("ceiling", 3.0, (local([[0, 0, 3], [5, 0, 3], [5, 4, 3], [0, 4, 3]]),))),
        wireframe=np.array(edges, dtype=float),
        wireframe_kinds=np.array(kinds),
        offset=np.asarray(offset, float),
        crs="EPSG:25832",
        parameters={"grid_xy": 0.02, "wall_buffer": 0.2, "openings": {"grid": {0: 0.0225}}},
        stats={"timing": {"pose": 0.0123456789, "csg": 0.5}, "points": {"input": 1234567, "virtual": 4567}},
        projections=projs,
    )
