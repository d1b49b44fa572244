"""Pure-Python logic of the Blender add-on (no ``bpy`` here, tested without Blender).

Like Bonsai's ``core``: functions that decide *what* to show and *which* pcrecon
workflow to run; the ``tool`` layer turns their plain results into Blender
objects, and operators only translate UI events.
"""
