"""Keep freed memory in the process instead of handing it back page by page.

glibc's malloc returns a freed block of more than 128 KiB to the kernel (or
trims the heap above that much free memory), so the next array of that size
faults its pages in again, one by one. On this project's virtual machines a page
fault costs about 4 us: an encode of 4 x 1500 samples faults ~170 pages (0.7 ms)
and a 5-landmark TPS generalization of a spline model ~1500 (6 ms), each time.
:func:`keep_freed_memory` raises both thresholds once for the whole process
(the same thing glibc does on its own after the first large block is freed).
"""

from __future__ import annotations

import ctypes
import sys

# mallopt(3) parameters and glibc's largest mmap threshold on 64-bit systems.
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_MMAP_THRESHOLD_MAX = 32 * 1024 * 1024


def keep_freed_memory(limit: int = _MMAP_THRESHOLD_MAX) -> bool:
    """Let glibc keep up to ``2 * limit`` bytes of freed heap memory.

    Blocks below ``limit`` come from the heap and are reused, and the heap is
    trimmed only when more than ``2 * limit`` of it is free. The process keeps
    that much more memory after a peak; nothing else changes.

    Parameters
    ----------
    limit : int
        [bytes], at most 32 MiB.

    Returns
    -------
    bool
        Whether it applied (``False`` off glibc, e.g. on macOS or musl).
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    limit = min(int(limit), _MMAP_THRESHOLD_MAX)
    return bool(mallopt(_M_MMAP_THRESHOLD, limit)) and bool(
        mallopt(_M_TRIM_THRESHOLD, 2 * limit)
    )
