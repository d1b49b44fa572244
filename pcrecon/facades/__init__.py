"""Facade recognition at city scale (seed 004, METHODS.md section 5).

Stages, in the order the workflow (:mod:`pcrecon.workflows.facades`) runs them:

``footprints``  read and repair building footprints (GeoJSON, shapefile, CSV of polygons).
``partition``   footprints -> constrained Delaunay triangulation with footprints as holes ->
                dual graph -> second constrained triangulation -> BFS region growing ->
                Regions of Influence (RoIs); vectorized point-in-polygon (holes supported).
``segment``     per RoI chunk: normals, region growing into smooth segments.
``hough``       Hough transforms: planes (theta, phi, rho) and vertical cylinders (r1, r2).
``recognize``   per chunk: segments -> primitives -> facade test -> per-point labels.
``merge``       per chunk: primitives merged, turned into cylinders, grown over left-over points.
``parametric``  border polygons, gap filling / resampling from the fitted surfaces, LOD1 solids.
``distributed`` run the independent chunks serially or on a Dask cluster (same results).
"""
