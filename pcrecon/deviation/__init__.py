"""Scan-vs-BIM deviation of steel structures (seed 003, METHODS.md section 4).

Stages, in the order the workflow runs them:

- :mod:`~pcrecon.deviation.sample_ifc`   IFC -> per-element triangle meshes -> as-designed cloud
- :mod:`~pcrecon.deviation.registration` coarse (level + yaw correlation, FPFH+RANSAC) and fine
  (point-to-plane ICP, member consensus); the paper's 4PCS and 3D-NDT are in
  :mod:`~pcrecon.deviation.baselines`, for the benchmark only
- :mod:`~pcrecon.deviation.extract`      keep scan points in cells occupied by the design
- :mod:`~pcrecon.deviation.m3c2`         M3C2 (Lague et al. 2013), compiled grid walk (numba)
- :mod:`~pcrecon.deviation.members`      per-member statistics and statuses (stages over a MemberScene)
- :mod:`~pcrecon.deviation.member_fit`   the rigid fit of one member (start: ``member_search``,
  point-to-surface terms: ``member_outline``)
- :mod:`~pcrecon.deviation.visibility`   scanner stations (estimated) and rays through design faces
- :mod:`~pcrecon.deviation.report`       heat map, histogram, HTML, CSV/JSON, coloured clouds, IFC, BCF
"""
