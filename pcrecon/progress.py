"""Progress reporting shared by the CLI (tqdm bar) and the Blender add-on.

Workflows take ``progress: Progress | None`` and call ``progress(stage, fraction)``
with ``fraction`` in [0, 1] over the whole job.  A callback may raise
:class:`Cancelled` to stop the job between stages (the Blender operator does).
"""

from __future__ import annotations

import sys
from typing import Callable, Optional

Progress = Callable[[str, float], None]


class Cancelled(Exception):
    """Raised by a progress callback to cancel the running workflow."""


def report(progress: Optional[Progress], stage: str, fraction: float) -> None:
    """Call ``progress`` if given; clamps ``fraction`` to [0, 1]."""
    if progress is not None:
        progress(stage, min(1.0, max(0.0, float(fraction))))


class CliProgress:
    """A tqdm bar on stderr (disabled when stderr is not a terminal unless forced)."""

    def __init__(self, desc: str = "pcrecon", disable: bool | None = None) -> None:
        if disable is None:
            disable = not sys.stderr.isatty()
        self._last = 0
        self._bar = None
        if disable:  # (no bar: tqdm is not even imported, ~20 ms of a short run)
            return
        from tqdm import tqdm

        self._bar = tqdm(total=1000, desc=desc, disable=disable, leave=False,
                         bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix}")

    def __call__(self, stage: str, fraction: float) -> None:
        if self._bar is None:
            return
        n = int(fraction * 1000)
        self._bar.set_postfix_str(stage, refresh=False)
        if n > self._last:
            self._bar.update(n - self._last)
            self._last = n
        else:
            self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> "CliProgress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
