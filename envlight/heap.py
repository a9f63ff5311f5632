"""Handing freed C-heap memory back to the system (peak RSS of the big resampling steps)."""

from __future__ import annotations

import functools
from typing import Any


def release_freed_memory() -> None:
    """Return the C heap's free pages to the system (glibc ``malloc_trim(0)``; a no-op where
    there is none). Changes no values, only the process's resident size.

    Temporaries under glibc's mmap threshold (which grows to 32 MB once large arrays have
    been freed) are carved from the heap, and their pages stay resident after ``free`` while
    a live block lies above them: at 8K, ~60 MB after the cube maps' resampling maps were
    built and ~100 MB more during the faces (docs/performance.md).
    """
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


@functools.lru_cache(maxsize=1)
def _malloc_trim() -> Any:
    import ctypes

    try:
        return ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError):
        return None
