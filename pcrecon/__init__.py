"""pcrecon: Scan-to-BIM toolkit.

``import pcrecon`` is deliberately light: it pulls in numpy only. Heavy or
optional libraries (open3d, ifcopenshell, opencv, manifold3d, bpy) are imported
inside the functions that need them.
"""

from __future__ import annotations

__version__ = "0.1.0"

from pcrecon.cloud import PointCloud  # noqa: E402
from pcrecon.errors import (  # noqa: E402
    CorruptFile,
    InputFileNotFound,
    InvalidParameter,
    InvalidPointCloud,
    PcreconError,
    ReconstructionError,
    UnsupportedFormat,
)

__all__ = [
    "__version__",
    "PointCloud",
    "PcreconError",
    "InputFileNotFound",
    "UnsupportedFormat",
    "CorruptFile",
    "InvalidPointCloud",
    "InvalidParameter",
    "ReconstructionError",
]
