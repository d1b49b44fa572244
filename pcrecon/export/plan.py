"""``plan.png``: what was found, at a glance.

Three panels, one per coordinate-plane projection of the pose-normalised cloud
(:attr:`BuildingModel.projections`): the occupancy image (grey), the traced
boundary (orange), the final Manhattan polygon (blue), and the model drawn over
them in the same frame: the solid's wireframe (black), doors (green) and
windows (magenta) with their wall; a fourth panel lists the numbers.  Axes
are in metres (pose-normalised frame), with a scale bar.

The model lives in the local frame; it is taken to the pose-normalised frame
with the model's own rotation and pivot (``R(rotation) @ (p - pivot)``, the
convention of :func:`pcrecon.manhattan.pose.to_pose`), which is a change of
frame for drawing, not a recomputation of geometry.
"""

from __future__ import annotations

import math
import os

import numpy as np

from pcrecon.export.atomic import atomic_path
from pcrecon.model import BuildingModel

#: colours of the plan (also used by the tests)
COLOURS = {
    "occupied": "#d4d4d4",
    "boundary": "#ff8c00",
    "polygon": "#1f4fd8",
    "room": "#000000",
    "door": "#00b050",
    "window": "#d000d0",
}
_AXES = {"XY": (0, 1), "YZ": (1, 2), "XZ": (0, 2)}


def to_pose(p: np.ndarray, angle: float, pivot: np.ndarray) -> np.ndarray:
    """Local -> pose-normalised frame, ``R(angle) @ (p - pivot)``; any (..., 3)."""
    c, s = math.cos(angle), math.sin(angle)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return (np.asarray(p, dtype=np.float64) - np.asarray(pivot, dtype=np.float64)) @ R.T


def write_plan(path: str | os.PathLike, model: BuildingModel, *, dpi: int = 110) -> None:
    """Draw the projections and the model; write a PNG atomically.

    Parameters
    ----------
    path : path-like
        Output ``.png``.
    model : BuildingModel
    dpi : int
        Resolution of the figure (14 x 10 inches).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Polygon

    occupied_cmap = ListedColormap(["#ffffff", COLOURS["occupied"]])

    projs = {p.plane: p for p in model.projections}
    wf = to_pose(np.asarray(model.wireframe, dtype=np.float64).reshape(-1, 2, 3), model.rotation, model.pivot)
    kinds = np.asarray(model.wireframe_kinds).reshape(-1)
    openings = [(op, to_pose(np.asarray(op.corners), model.rotation, model.pivot)) for op in model.openings]

    # panel sizes follow the room's extent (pose frame), so a long hallway or a
    # narrow stairwell still fills the page; bounded so that no panel vanishes
    size = _pose_size(model, wf)
    wx, wy, wz = (max(float(v), 0.5) for v in size)
    widths = [max(wx, wy), max(wx, 0.6 * max(wx, wy))]
    heights = [max(wy, wz), max(wz, 0.6 * max(wy, wz))]
    fig, axs = plt.subplots(2, 2, figsize=(14, 10), gridspec_kw={"width_ratios": widths, "height_ratios": heights})
    panels = [("XY", axs[0, 0]), ("XZ", axs[0, 1]), ("YZ", axs[1, 0])]
    for plane, ax in panels:
        i, j = _AXES[plane]
        pr = projs.get(plane)
        if pr is not None:
            img = np.asarray(pr.image, dtype=bool)
            h, w = img.shape
            ox, oy = map(float, np.asarray(pr.origin).reshape(2))
            g = float(pr.grid)
            ax.imshow(
                img,
                origin="lower",
                extent=(ox, ox + w * g, oy, oy + h * g),
                cmap=occupied_cmap,  # light grey, so the drawing over it stays readable
                vmin=0,
                vmax=1,
                interpolation="nearest",
            )
            b = np.asarray(pr.boundary, dtype=np.float64).reshape(-1, 2)
            if len(b):
                bb = np.vstack([b, b[:1]])
                ax.plot(bb[:, 0], bb[:, 1], color=COLOURS["boundary"], lw=0.8)
            q = np.asarray(pr.polygon, dtype=np.float64).reshape(-1, 2)
            if len(q):
                qq = np.vstack([q, q[:1]])
                ax.plot(qq[:, 0], qq[:, 1], color=COLOURS["polygon"], lw=3.0)  # under the wireframe
        # the model: room edges, then openings on top
        room = wf[kinds == "room"]
        if len(room):
            xs = np.stack([room[:, 0, i], room[:, 1, i], np.full(len(room), np.nan)], axis=1).ravel()
            ys = np.stack([room[:, 0, j], room[:, 1, j], np.full(len(room), np.nan)], axis=1).ravel()
            ax.plot(xs, ys, color=COLOURS["room"], lw=0.9)
        for n, (op, c) in enumerate(openings):
            col = COLOURS.get(op.kind, "red")
            pts = c[:, [i, j]]
            span = np.ptp(pts, axis=0)
            if span.min() < 1e-6:  # seen edge-on: a thick segment
                ax.plot(pts[:, 0], pts[:, 1], color=col, lw=4.0, solid_capstyle="butt")
            else:
                ax.add_patch(Polygon(pts, closed=True, facecolor=col, alpha=0.35, edgecolor=col, lw=1.5))
            ctr = pts.mean(axis=0)
            ax.annotate(f"{op.kind[0].upper()}{n}", ctr, color=col, fontsize=7, ha="center", va="center",
                        xytext=(0, 7), textcoords="offset points")
        ax.set_aspect("equal")
        ax.set_xlabel(f"{plane[0].lower()} (m, pose-normalised)")
        ax.set_ylabel(f"{plane[1].lower()} (m)")
        ax.set_title(f"{plane} projection" + ("" if pr is not None else " (no image)"))
        ax.autoscale_view()
        _scale_bar(ax)
        ax.grid(True, lw=0.3, alpha=0.4)

    ax = axs[1, 1]
    ax.axis("off")
    handles = [
        Patch(facecolor=COLOURS["occupied"], label="occupied pixels (projection)"),
        Line2D([], [], color=COLOURS["boundary"], lw=1, label="traced boundary"),
        Line2D([], [], color=COLOURS["polygon"], lw=3, label="Manhattan polygon"),
        Line2D([], [], color=COLOURS["room"], lw=1, label="solid wireframe"),
        Patch(facecolor=COLOURS["door"], alpha=0.6, label="door"),
        Patch(facecolor=COLOURS["window"], alpha=0.6, label="window"),
    ]
    ax.legend(handles=handles, loc="upper left", fontsize=10, frameon=False)
    ax.text(0.0, 0.45, _summary(model), transform=ax.transAxes, fontsize=10, va="top", family="monospace")
    fig.suptitle("pcrecon: interior reconstruction", fontsize=14)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)


def _pose_size(model: BuildingModel, wf: np.ndarray) -> np.ndarray:
    """Extent (x, y, z) of the model in the pose frame, from the solid (else the wireframe)."""
    v = np.asarray(model.solid.vertices, dtype=np.float64).reshape(-1, 3)
    pts = to_pose(v, model.rotation, model.pivot) if len(v) else wf.reshape(-1, 3)
    return np.ptp(pts, axis=0) if len(pts) else np.ones(3)


def _summary(model: BuildingModel) -> str:
    v = to_pose(np.asarray(model.solid.vertices, dtype=np.float64).reshape(-1, 3), model.rotation, model.pivot)
    size = np.ptp(v, axis=0) if len(v) else np.zeros(3)
    kinds = [o.kind for o in model.openings]
    off = np.asarray(model.offset, dtype=float).reshape(3)
    lines = [
        f"extent      {size[0]:.3f} x {size[1]:.3f} x {size[2]:.3f} m (pose frame)",
        f"volume      {model.solid.volume if len(v) else 0.0:.3f} m3",
        f"rotation    {math.degrees(model.rotation):.4f} deg",
        f"corners     {len(np.asarray(model.corners).reshape(-1, 3))}",
        f"wall faces  {len(model.wall_faces)}",
        f"doors       {kinds.count('door')}",
        f"windows     {kinds.count('window')}",
    ]
    bottoms = {f.id: float(np.asarray(f.corners)[:, 2].min()) for f in model.wall_faces}
    for n, op in enumerate(model.openings):
        # sill above the bottom of its wall face (the floor there), as in report.json
        sill = op.sill - bottoms.get(op.wall_id, 0.0)
        lines.append(f"  {op.kind[0].upper()}{n} wall {op.wall_id}: {op.width:.3f} x {op.height:.3f} m"
                     + (f", sill {sill:.3f}" if op.kind == "window" else ""))
        if n >= 14:
            lines.append(f"  ... {len(model.openings) - n - 1} more")
            break
    lines.append(f"offset      {off[0]:.3f} {off[1]:.3f} {off[2]:.3f}")
    if model.crs:
        lines.append(f"crs         {model.crs}")
    return "\n".join(lines)


def _scale_bar(ax) -> None:
    """A scale bar of a round length (about a fifth of the axis width)."""
    from matplotlib.offsetbox import AnchoredOffsetbox, AuxTransformBox, TextArea, VPacker
    from matplotlib.patches import Rectangle

    x0, x1 = ax.get_xlim()
    width = abs(x1 - x0)
    if not np.isfinite(width) or width <= 0:
        return
    target = width / 5.0
    mag = 10 ** math.floor(math.log10(target))
    length = max(m for m in (1, 2, 5, 10) if m * mag <= target) * mag
    box = AuxTransformBox(ax.transData)
    y0, y1 = ax.get_ylim()
    box.add_artist(Rectangle((0, 0), length, abs(y1 - y0) * 0.008, fc="black", ec="black"))
    label = TextArea(f"{length:g} m")
    pack = VPacker(children=[box, label], align="center", pad=0, sep=2)
    ax.add_artist(AnchoredOffsetbox(loc="lower right", child=pack, pad=0.4, frameon=True, borderpad=0.4))
