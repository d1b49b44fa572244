"""Which panel tools can run here (no bpy): the operators' ``poll`` asks :func:`missing`.

A zip bundles the wheels that exist for its platform and Python (``bundle.json`` lists what was
left out and why); a tool whose modules are not importable is disabled with that reason instead
of failing after its work.  Only ``importlib.util.find_spec`` is used (no import: poll runs on
every redraw and ``import open3d`` takes a second).
"""

from __future__ import annotations

import importlib.util
import json
from functools import lru_cache
from pathlib import Path

#: module -> the distribution a user would recognise
NAMES = {"laspy": "laspy", "lazrs": "lazrs (LAZ compression)", "open3d": "Open3D", "numba": "numba",
         "ifcopenshell": "IfcOpenShell", "scipy": "SciPy", "cv2": "OpenCV", "manifold3d": "manifold3d",
         "ezdxf": "ezdxf", "shapefile": "pyshp", "pyproj": "pyproj", "matplotlib": "matplotlib",
         "pye57": "pye57"}
#: modules each tool imports on its way (the LAZ outputs of scaffold and facades need lazrs)
TOOLS = {
    "import": ("laspy",),
    "build": ("scipy", "cv2", "manifold3d", "ifcopenshell", "ezdxf", "matplotlib"),
    "export": ("ifcopenshell", "ezdxf"),
    "deviation": ("open3d", "numba", "ifcopenshell", "matplotlib"),
    "edges": ("scipy", "ezdxf", "matplotlib"),
    "scaffold": ("lazrs", "ifcopenshell", "matplotlib"),
    "facades": ("lazrs", "shapefile", "pyproj", "matplotlib"),
}
#: inputs that need a module of their own
BY_SUFFIX = {".laz": "lazrs", ".e57": "pye57"}


@lru_cache(maxsize=None)
def _importable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


@lru_cache(maxsize=1)
def _bundle() -> dict:
    p = Path(__file__).resolve().parents[1] / "bundle.json"
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return {}


def _reason(module: str) -> str:
    name = NAMES.get(module, module)
    b = _bundle()
    for dist, why in b.get("missing", {}).items():
        if dist.replace("-cpu", "").replace("-", "_") in (module, NAMES.get(module, "").lower()):
            return f"needs {name}: {why}"
    where = f" ({b['platform']}, Python {b['python']})" if b else ""
    return f"needs {name}, which is not installed in this Blender{where}"


def missing(tool: str, path: str | None = None) -> str | None:
    """None when ``tool`` can run, else one line saying what is missing and why."""
    mods = list(TOOLS[tool])
    if path:
        mod = BY_SUFFIX.get(Path(path).suffix.lower())
        if mod:
            mods.append(mod)
    for m in mods:
        if not _importable(m):
            return _reason(m)
    return None
