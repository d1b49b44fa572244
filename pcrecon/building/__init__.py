"""Whole buildings: storeys, rooms, shared walls and the openings between rooms (issue 18).

Result objects are in :mod:`pcrecon.building.model`.
"""
