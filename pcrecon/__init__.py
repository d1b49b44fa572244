"""pcrecon: Scan-to-BIM toolkit.

``import pcrecon`` is deliberately light: not even numpy is imported until
:class:`PointCloud` is first used (so that the command line can still set up
the process, e.g. BLAS threads, before numpy loads).  Heavy or optional
libraries (open3d, ifcopenshell, opencv, manifold3d, bpy) are imported inside
the functions that need them.
"""

from __future__ import annotations

__version__ = "0.1.0"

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


def __getattr__(name: str):
    # PEP 562: ``pcrecon.PointCloud`` / ``from pcrecon import PointCloud`` import numpy on first use
    if name == "PointCloud":
        from pcrecon.cloud import PointCloud

        return PointCloud
    raise AttributeError(f"module 'pcrecon' has no attribute {name!r}")
