"""The occupancy grid of a union of axis-aligned boxes: its cells, corners, edges and faces.

The grid is spanned by the distinct box coordinates, so the union is exact on it (the
rules for corners, boundary edges and faces: :mod:`pcrecon.synth.groundtruth`);
:func:`_rectangles` splits a face mask into rectangles along vertical lines.
"""

from __future__ import annotations

import numpy as np


# ------------------------------------------------------------------ the grid
class _Grid:
    """Occupancy of the union of boxes on the grid of their distinct coordinates."""

    def __init__(self, boxes: np.ndarray):
        self.boxes = boxes
        self.c = [np.unique(np.round(boxes[:, :, a].ravel(), 9)) for a in range(3)]
        mids = [0.5 * (c[1:] + c[:-1]) for c in self.c]
        X, Y, Z = np.meshgrid(*mids, indexing="ij")
        p = np.stack([X, Y, Z], axis=-1)
        occ = np.zeros(X.shape, dtype=bool)
        for lo, hi in boxes:
            occ |= np.all((p > lo) & (p < hi), axis=-1)
        # pad with empty cells so that every boundary lies between two cells
        self.occ = np.pad(occ, 1)

    def cell_size(self, a: int) -> np.ndarray:
        return np.diff(self.c[a])

    def volume(self) -> float:
        dx, dy, dz = (self.cell_size(a) for a in range(3))
        vol = dx[:, None, None] * dy[None, :, None] * dz[None, None, :]
        return float((vol * self.occ[1:-1, 1:-1, 1:-1]).sum())

    def corners(self) -> np.ndarray:
        """(c, 3) corners of the interior polyhedron, sorted lexicographically."""
        o = self.occ
        # cells around vertex (i, j, k) of the coordinate grid: o[i:i+2, j:j+2, k:k+2]
        n = [len(c) for c in self.c]
        cube = np.stack([o[di:di + n[0], dj:dj + n[1], dk:dk + n[2]]
                         for di in (0, 1) for dj in (0, 1) for dk in (0, 1)], axis=-1)
        cube = cube.reshape(n[0], n[1], n[2], 2, 2, 2)
        inv_x = np.all(cube[:, :, :, 0] == cube[:, :, :, 1], axis=(-1, -2))
        inv_y = np.all(cube[:, :, :, :, 0] == cube[:, :, :, :, 1], axis=(-1, -2))
        inv_z = np.all(cube[..., 0] == cube[..., 1], axis=(-1, -2))
        is_corner = ~(inv_x | inv_y | inv_z)
        idx = np.argwhere(is_corner)
        return np.column_stack([self.c[a][idx[:, a]] for a in range(3)])

    def edges(self) -> np.ndarray:
        """(e, 2, 3) boundary edges of the polyhedron, merged along straight runs."""
        o = self.occ
        n = [len(c) for c in self.c]
        out = []
        for a in range(3):
            b, d = [x for x in range(3) if x != a]
            # grid edge along axis a from vertex index i to i+1, at vertex indices (j, k) on b, d:
            # its four cells are o[i+1 (cell), j:j+2, k:k+2] in padded indexing
            quads = []
            for db in (0, 1):
                for dd in (0, 1):
                    s = [slice(1, n[a]), None, None]
                    s[1] = slice(db, db + n[b])
                    s[2] = slice(dd, dd + n[d])
                    oo = np.moveaxis(o, [a, b, d], [0, 1, 2])
                    quads.append(oo[s[0], s[1], s[2]])
            q = np.stack(quads, axis=-1).reshape(n[a] - 1, n[b], n[d], 2, 2)
            inv_b = np.all(q[..., 0, :] == q[..., 1, :], axis=-1)
            inv_d = np.all(q[..., :, 0] == q[..., :, 1], axis=-1)
            is_edge = ~(inv_b | inv_d)
            for j in range(n[b]):
                for k in range(n[d]):
                    col = is_edge[:, j, k]
                    if not col.any():
                        continue
                    # runs of consecutive edges; split where the cross-section changes
                    sig = q[:, j, k].reshape(n[a] - 1, 4)
                    i = 0
                    while i < n[a] - 1:
                        if not col[i]:
                            i += 1
                            continue
                        i0 = i
                        while i + 1 < n[a] - 1 and col[i + 1] and np.array_equal(sig[i + 1], sig[i0]):
                            i += 1
                        p0, p1 = np.zeros(3), np.zeros(3)
                        p0[a], p1[a] = self.c[a][i0], self.c[a][i + 1]
                        p0[b] = p1[b] = self.c[b][j]
                        p0[d] = p1[d] = self.c[d][k]
                        out.append([p0, p1])
                        i += 1
        return np.asarray(out, dtype=np.float64).reshape(-1, 2, 3)

    def faces(self, a: int):
        """Boundary faces perpendicular to axis ``a``.

        Yields ``(plane_index, sign, mask)`` where ``mask`` is a 2D boolean grid over the
        cells of the other two axes (in increasing axis order) and ``sign`` (+1/-1) is the
        direction of the inward normal along ``a``.
        """
        o = np.moveaxis(self.occ, a, 0)
        for i in range(len(self.c[a])):
            minus, plus = o[i], o[i + 1]
            for sign, mask in ((+1, plus & ~minus), (-1, minus & ~plus)):
                mask = mask[1:-1, 1:-1]
                if mask.any():
                    yield i, sign, mask


def _runs(col: np.ndarray) -> list[tuple[int, int]]:
    out, k, n = [], 0, len(col)
    while k < n:
        if col[k]:
            k0 = k
            while k + 1 < n and col[k + 1]:
                k += 1
            out.append((k0, k + 1))
        k += 1
    return out


def _rectangles(mask: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Split a (nu, nz) mask into rectangles along vertical lines: (u0, u1, z0, z1) cell indices.

    Each column's vertical runs are extended over the following columns that have the
    same run, so a plain wall is one rectangle and a stepped one is split at the steps.
    """
    nu = mask.shape[0]
    runs = [_runs(mask[j]) for j in range(nu)]
    used = [set() for _ in range(nu)]
    out = []
    for j in range(nu):
        for r in runs[j]:
            if r in used[j]:
                continue
            j1 = j
            while j1 + 1 < nu and r in runs[j1 + 1] and r not in used[j1 + 1]:
                j1 += 1
            for jj in range(j, j1 + 1):
                used[jj].add(r)
            out.append((j, j1 + 1, r[0], r[1]))
    return out
