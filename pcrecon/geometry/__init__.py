"""Shared geometry: topic modules of numpy array functions, one copy of each idea.

Every method package (manhattan, facades, scaffold, deviation, edges, building)
imports its geometry from here instead of writing it again:

* :mod:`~pcrecon.geometry.transforms`: rotation about Z, the pose-normalised frame
  (``to_pose`` / ``from_pose``), angle folding;
* :mod:`~pcrecon.geometry.polygons`: signed area and counter-clockwise order, convex
  hull, minimum-area rectangle, point containment (shapely);
* :mod:`~pcrecon.geometry.grids`: voxel keys and the one 64-bit key packer (raises
  where a key does not fit, never clips);
* :mod:`~pcrecon.geometry.neighbourhoods`: k-NN tree, neighbourhood PCA, statistical
  outlier filter;
* :mod:`~pcrecon.geometry.graphs`: connected components from index pairs;
* :mod:`~pcrecon.geometry.meshes`: triangle-mesh primitives (box, hexahedron, tube,
  cylinder, quad) and their concatenation;
* :mod:`~pcrecon.geometry.sight`: rays from a scanner station through a rectangle
  (ending on it, in front of it, beyond it).

Arrays in, arrays out; metres and radians.  Nothing is imported here, so
``import pcrecon.geometry`` costs nothing; heavy libraries (scipy, shapely) are
imported inside the functions that need them.  File formats are not geometry:
OBJ and PLY writers live in :mod:`pcrecon.io`.
"""
