"""Line frames from edges (seed 000: PCA descriptors + DBSCAN + alpha shape), as vector lines.

Stages (each a module, arrays in and small dataclasses out):

* :mod:`~pcrecon.edges.preprocess` -- statistical outlier removal, voxel down-sampling
  (3 cm default, the paper's best);
* :mod:`~pcrecon.edges.features` -- per-point PCA on the k = 10 nearest neighbours:
  curvature, anisotropy, linearity, planarity, verticality, normals (vectorized);
* :mod:`~pcrecon.edges.candidates` -- the paper's mean thresholds or a robust
  scale-free curvature cut (default);
* :mod:`~pcrecon.edges.boundary` -- edges where a surface ends in free space
  (openings, reveals), with occlusion shadows and sparse sampling rejected through
  per-station range images;
* :mod:`~pcrecon.edges.cluster` -- DBSCAN (eps = 2 voxels);
* :mod:`~pcrecon.edges.refine` -- alpha-shape / ball-pivoting refinement (alpha 0.08);
* :mod:`~pcrecon.edges.lines` -- direction-guided sequential RANSAC, collinear merging,
  snapping to the scan's dominant directions;
* :mod:`~pcrecon.edges.faces` -- segments moved onto the faces that meet there, dropped
  inside one flat face, extended over the edge points that continue them;
* :mod:`~pcrecon.edges.bridge` -- collinear crease pieces joined across gaps both faces span;
* :mod:`~pcrecon.edges.corners` -- short edges (a reveal's depth, a beam's end) joining the
  ends of found segments where a scanned face ends along them (with scanner stations);
* :mod:`~pcrecon.edges.evaluate` -- segment-level precision / recall / F1.

:func:`pcrecon.edges.pipeline.extract_edges` runs them all on an (n, 3) array;
:func:`pcrecon.workflows.edges.run_edges` reads a file and writes edges.dxf,
edge_points.ply, segments.json and edges.png; ``pcrecon-ifc edges`` is the CLI.
Ground-truth scenes are in :mod:`pcrecon.synth.edges`.
"""
