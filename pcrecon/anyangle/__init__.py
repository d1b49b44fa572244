"""Rooms whose walls stand at any plan angle (issue 19).

A package of its own rather than more modules in :mod:`pcrecon.manhattan`:
the Manhattan method's frame (one rotation, axis-parallel cuboids, images per
coordinate plane) is its core assumption, and everything here works without
it (wall lines at measured angles, a plan polygon from their arrangement,
prisms).  The Manhattan reconstruction calls :func:`pcrecon.anyangle.dispatch.route`
first: a scan whose walls all follow one Manhattan frame goes on exactly as
before; any other is modelled by :func:`pcrecon.anyangle.reconstruct.reconstruct`.
What is shared with the Manhattan method is reused from it (parameters,
measurements, the opening detector, levels of a solid).
"""
