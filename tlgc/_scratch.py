"""Scratch arrays that each thread keeps between calls.

A block of numpy work on fresh arrays of a few hundred kilobytes faults their
pages in on every call (glibc hands such blocks back to the kernel when they
are freed, and a page fault costs about 4 us on this project's VMs); views
into buffers kept per thread cost nothing after the first call.
"""

from __future__ import annotations

import threading

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

#: Elements per block of the kept buffers (their arrays stay in the cache).
BLOCK = 32768

_LOCAL = threading.local()


def scratch(
    name: str, shape: tuple[int, int], n_int: int, n_float: int, n_bool: int
) -> tuple[IntArray, FloatArray, npt.NDArray[np.bool_]]:
    """Return int, float and bool arrays (count, *shape): views into kept buffers.

    Kept between calls under ``name``: fresh arrays of a block's size would
    fault their pages in on every call. The views are valid until the next
    call with the same name.
    """
    size = shape[0] * shape[1]
    store: dict[str, tuple[np.ndarray, ...]] = getattr(_LOCAL, "scratch", None) or {}
    _LOCAL.scratch = store
    have = store.get(name)
    if have is None or have[1].shape[1] < size:
        room = max(size, BLOCK)
        have = store[name] = (
            np.empty((n_int, room), dtype=np.intp),
            np.empty((n_float, room)),
            np.empty((n_bool, room), dtype=bool),
        )
    return tuple(a[:, :size].reshape(-1, *shape) for a in have)  # type: ignore[return-value]
