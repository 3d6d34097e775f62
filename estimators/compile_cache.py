"""Whether numba has cached the compiled kernels yet.

The first process on a fresh clone compiles every kernel it calls (about two and a half
minutes of CPU for the env and all estimators, see the README's "Compile time and
cache"); later processes load them from numba's cache: ``__pycache__`` next to each
module, or ``NUMBA_CACHE_DIR`` when it is set. :func:`kernels_cached` lets a command say so
before it goes quiet for that long.
"""

from __future__ import annotations

import glob
import os
import sys

__all__ = ["kernels_cached", "say_if_compiling"]


def kernels_cached(cache_dir: str | None = None) -> bool:
    """True if the EKF's stage kernels (the largest to compile) have a cache index.

    Args:
        cache_dir: where to look; default ``NUMBA_CACHE_DIR`` if set, else the
            ``__pycache__`` next to ``estimators/stages.py``.
    """
    cache_dir = cache_dir or os.environ.get("NUMBA_CACHE_DIR")
    if cache_dir:
        return bool(glob.glob(os.path.join(glob.escape(cache_dir), "**", "stages.*.nbi"), recursive=True))
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "__pycache__")  # stages.py's too
    return bool(glob.glob(os.path.join(glob.escape(here), "stages.*.nbi")))


def say_if_compiling(command: str) -> bool:
    """Tell stderr that ``command`` compiles the kernels now, when none is cached yet
    (:func:`kernels_cached`). Returns whether it said so."""
    if kernels_cached():
        return False
    print(f"{command}: compiling the numba kernels on this first run (about two and a half minutes of CPU, "
          "once; later runs load them from the cache)", file=sys.stderr, flush=True)
    return True
