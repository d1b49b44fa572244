"""Manhattan interior reconstruction from multi-dimensional primitives (seed 001).

Entry point: ``from pcrecon.manhattan.reconstruct import reconstruct``.

Stages, in the order it runs them:

``params``      automatic parameters from measured spacing and noise
``pose``        rotation about Z (histogram start, exact minimum-area rectangle,
                refinement on the original wall points)
``extent``      robust room extent (dominant planes, ceiling footprint)
``projection``  per-plane count / binary images
``boundary``    boundary tracing, Douglas-Peucker, group merging, Manhattan
                lines (Hough in Hessian form + least squares on original points)
``primitives``  rectangles along vertical lines, cuboids by extrusion
``csg``         manifold3d union per plane and intersection of the three
``wireframe``   feature edges, corners, wall faces, levels of the solid
``openings``    doors and windows in the wall faces

Heavy libraries (cv2, manifold3d, shapely, scipy) are imported inside the
functions that use them.
"""

