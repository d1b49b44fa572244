"""Moved to :mod:`pcrecon.io.atomic` (atomic writes sit below the I/O layer, which must not import
``export``).  This name stays importable for the callers not yet updated; it is the same module object,
so its state (the output claims) is shared."""

import sys

from pcrecon.io import atomic as _atomic

sys.modules[__name__] = _atomic
