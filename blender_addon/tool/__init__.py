"""The only layer that creates Blender data (like Bonsai's ``tool``)."""
