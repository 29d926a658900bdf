"""Each sample's local section: its nearest directrix sample on its own pass.

Notation: ``demos`` has shape ``(n_demos, n_points, 3)`` (aligned), the directrix
``c`` shape ``(n_points, 3)``. The walk starts from each sample's own time index
(the demonstrations are time-aligned), so a loop's other pass never captures a
sample; :mod:`tlgc.crossings` then tests each segment against the planes of its
samples' local sections.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from tlgc._scratch import BLOCK, scratch

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

# Half-width of the walk's window, and the stride of its anchors.
_WALK = 8
_STRIDE = 16


def local_sections(demos: FloatArray, directrix: FloatArray) -> IntArray:
    """Return each sample's nearest directrix index on its own pass of the skill.

    Every :data:`_STRIDE`-th sample (an anchor) starts at its time index; a
    window of :data:`_WALK` sections on either side is searched and re-centred
    (and widened) on its best index until that index is not on the window's
    edge: a local minimum of the distance, reached by continuity from the time
    alignment. The other samples then walk the same way from the index
    interpolated between their anchors, which is usually a step or two away.

    Parameters
    ----------
    demos : array, shape (n_demos, n_points, 3)
    directrix : array, shape (n_points, 3)

    Returns
    -------
    array of int, shape (n_demos, n_points)
    """
    n_demos, n_points, _ = demos.shape
    columns = [np.ascontiguousarray(directrix[:, k]) for k in range(3)]
    anchors = np.unique(np.r_[np.arange(0, n_points, _STRIDE), n_points - 1])
    coarse = _walk(columns, demos[:, anchors].reshape(-1, 3), np.tile(anchors, n_demos))
    coarse = coarse.reshape(n_demos, len(anchors))
    samples = np.arange(n_points)
    start = np.stack([np.interp(samples, anchors, row) for row in coarse])
    fine = _walk(columns, demos.reshape(-1, 3), np.rint(start).astype(np.intp).ravel())
    return fine.reshape(n_demos, n_points)


def _walk(columns: list[FloatArray], x: FloatArray, centre: IntArray) -> IntArray:
    """Walk each point of ``x`` (m, 3) from ``centre`` to a local nearest index.

    Window entry ``j`` of a point is the directrix sample
    ``clip(centre + j - half, 0, n - 1)``; the first minimum of the window wins.
    A point whose minimum is on its window's edge walks on with a window twice
    as wide about that edge, which holds the old window: only the new half is
    evaluated, against the old minimum (an earlier entry wins a tie).
    """
    n_points = len(columns[0])
    coords = [np.ascontiguousarray(x[:, k]) for k in range(3)]
    centre = centre.copy()
    index, low = _window_min(columns, coords, centre, -_WALK, _WALK)
    best = np.clip(index, 0, n_points - 1)
    side = best - centre
    todo = np.flatnonzero((np.abs(side) == _WALK) & (side != 0))
    centre = best
    half = _WALK
    while len(todo):
        wider = min(2 * half, n_points)
        at = centre[todo]
        pts = [xk[todo] for xk in coords]
        if wider == 2 * half:
            new, value = np.empty_like(at), np.empty(len(at))
            right = side[todo] > 0
            for mask, first, last in ((right, 1, wider), (~right, -wider, -1)):
                rows = np.flatnonzero(mask)
                if len(rows):
                    new[rows], value[rows] = _window_min(
                        columns, [p[rows] for p in pts], at[rows], first, last
                    )
            old = low[todo]
            take = np.where(right, value < old, value <= old)
            best = np.where(take, np.clip(new, 0, n_points - 1), at)
            low[todo] = np.where(take, value, old)
        else:
            new, low[todo] = _window_min(columns, pts, at, -wider, wider)
            best = np.clip(new, 0, n_points - 1)
        step = best - at
        centre[todo] = best
        side[todo] = step
        todo = todo[(np.abs(step) == wider) & (step != 0)]
        half = wider
    return centre


def _window_min(
    columns: list[FloatArray],
    coords: list[FloatArray],
    at: IntArray,
    first: int,
    last: int,
) -> tuple[IntArray, FloatArray]:
    """First nearest entry ``at + j``, ``first <= j <= last``, and its distance^2.

    The entry is not clipped; its distance is that of the clipped sample.
    """
    index = np.empty(len(at), dtype=np.intp)
    low = np.empty(len(at))
    rows = max(1, BLOCK // (last - first + 1))
    for lo in range(0, len(at), rows):
        part = slice(lo, lo + rows)
        index[part], low[part] = _block_min(
            columns, [xk[part] for xk in coords], at[part], first, last
        )
    return index, low


def _block_min(
    columns: list[FloatArray],
    xs: list[FloatArray],
    at: IntArray,
    first: int,
    last: int,
) -> tuple[IntArray, FloatArray]:
    # Candidates along axis 0 and points along axis 1, so that every numpy loop
    # runs along the points; take(mode="clip") is the edge-padded window.
    shape = (last - first + 1, len(at))
    window, dist, term = _walk_buffers(shape)
    np.add(at, np.arange(first, last + 1)[:, None], out=window)
    columns[0].take(window, out=dist, mode="clip")
    np.subtract(dist, xs[0], out=dist)
    np.square(dist, out=dist)
    for col, xk in zip(columns[1:], xs[1:], strict=True):
        col.take(window, out=term, mode="clip")
        np.subtract(term, xk, out=term)
        np.square(term, out=term)
        np.add(dist, term, out=dist)
    low = np.minimum.reduce(dist, axis=0)
    return at + first + _first_argmin(dist, low), low


def _first_argmin(dist: FloatArray, low: FloatArray) -> IntArray:
    """``argmin(dist, axis=0)`` (the first minimum) of a (s, m) array.

    ``low`` is its minimum along axis 0. A comparison and a maximum along axis
    0 run along the long axis, where an argmin along axis 0 would not.
    """
    size = len(dist)
    if size > 255:
        return np.asarray(np.argmin(dist, axis=0), dtype=np.intp)
    weight = np.arange(size, 0, -1, dtype=np.uint8)[:, None]
    first = np.maximum.reduce((dist == low) * weight, axis=0)
    return size - first.astype(np.intp)


def _walk_buffers(shape: tuple[int, int]) -> tuple[IntArray, FloatArray, FloatArray]:
    """Window, distance and term arrays of ``shape`` (:func:`tlgc._scratch.scratch`)."""
    ints, floats, _ = scratch("walk", shape, 1, 2, 0)
    return ints[0], floats[0], floats[1]
