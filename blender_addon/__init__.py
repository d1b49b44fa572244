"""pcrecon Scan-to-BIM: the whole pcrecon workflow in a Blender sidebar panel.

Split like Bonsai: ``core`` (pure Python, no bpy) decides, ``tool`` creates Blender
data, ``operators`` translate UI events, ``ui`` draws.  pcrecon itself and its
dependencies come as bundled wheels (numpy is Blender's own).
"""

from __future__ import annotations

from . import operators, props, ui

_modules = (props, operators, ui)


def register() -> None:
    for m in _modules:
        m.register()


def unregister() -> None:
    for m in reversed(_modules):
        m.unregister()
