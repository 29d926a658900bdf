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
from scipy import ndimage

from tlgc._scratch import BLOCK, scratch

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

# Half-width of the walk's window, and the stride of its anchors.
_WALK = 8
_STRIDE = 16
# Half-width of the fine walk's first window; the certificate's margin below 1,
# and its limits on a point's distance and the chords' spread (see _certificate).
_INNER = 2
_CERTAIN = 1e-3
_FAR = 1e5
_SPREAD = 100.0
# Points below which np.argmin along axis 0 beats _first_argmin's comparisons.
_FEW = 400


def local_sections(demos: FloatArray, directrix: FloatArray) -> IntArray:
    """Return each sample's nearest directrix index on its own pass of the skill.

    Every :data:`_STRIDE`-th sample (an anchor) starts at its time index; a
    window of :data:`_WALK` sections on either side is searched and re-centred
    (and widened) on its best index until that index is not on the window's
    edge: a local minimum of the distance, reached by continuity from the time
    alignment. The other samples then walk the same way from the index
    interpolated between their anchors, which is usually a step or two away
    (:func:`_fine_walk` finds the same index with fewer distances).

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
    fine = _fine_walk(
        columns, demos.reshape(-1, 3), np.rint(start).astype(np.intp).ravel()
    )
    return fine.reshape(n_demos, n_points)


def _walk(columns: list[FloatArray], x: FloatArray, centre: IntArray) -> IntArray:
    """Walk each point of ``x`` (m, 3) from ``centre`` to a local nearest index.

    Window entry ``j`` of a point is the directrix sample
    ``clip(centre + j - half, 0, n - 1)``; the first minimum of the window wins.
    A point whose minimum is on its window's edge walks on with a window twice
    as wide about that edge (:func:`_walk_on`).
    """
    coords = [np.ascontiguousarray(x[:, k]) for k in range(3)]
    index, low = _window_min(columns, coords, centre, -_WALK, _WALK)
    return _walk_on(columns, coords, centre, index, low)


def _walk_on(
    columns: list[FloatArray],
    coords: list[FloatArray],
    centre: IntArray,
    index: IntArray,
    low: FloatArray,
) -> IntArray:
    """Go on walking from the first window's first minimum (entry, distance^2).

    ``low`` is overwritten.

    A point whose minimum is on its window's edge walks on with a window twice
    as wide about that edge, which holds the old window: only the new half is
    evaluated, against the old minimum (an earlier entry wins a tie). The new
    halves of points walking either way are one block of windows.
    """
    n_points = len(columns[0])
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
            right = side[todo] > 0
            # Entries at + 1 .. at + wider to the right, at - wider .. at - 1 to
            # the left.
            first = np.where(right, at + 1, at - wider)
            new, value = _window_min(columns, pts, first, 0, wider - 1)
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


def _fine_walk(columns: list[FloatArray], x: FloatArray, start: IntArray) -> IntArray:
    """:func:`_walk` from starts near the answer, with fewer distances.

    The :data:`_INNER` entries on either side of the start are evaluated first.
    Where their first minimum is not on their edge and :func:`_certificate`
    shows every other entry of the walk's first window strictly farther, that
    minimum is the walk's answer (the walk would stop there). The other points
    get the rest of their first window and walk on as :func:`_walk` does.
    """
    n_points = len(columns[0])
    coords = [np.ascontiguousarray(x[:, k]) for k in range(3)]
    index, low = _window_min(columns, coords, start, -_INNER, _INNER)
    inner = np.abs(index - start) < _INNER
    # No clipped entry in the first window.
    inner &= (start >= _WALK) & (start < n_points - _WALK)
    at = np.where(inner, index, 0)
    k1, k2, tangent = _certificate(columns)
    along = (coords[0] - columns[0][at]) * tangent[0][at]
    along += (coords[1] - columns[1][at]) * tangent[1][at]
    along += (coords[2] - columns[2][at]) * tangent[2][at]
    with np.errstate(invalid="ignore"):  # not a number: no proof
        bound = np.abs(along) * k1[at] + np.sqrt(low) * k2[at]
    done = inner & (bound < 1.0 - _CERTAIN)
    out = np.where(done, index, start)
    rest = np.flatnonzero(~done)
    if len(rest):
        pts = [xk[rest] for xk in coords]
        centre = start[rest]
        index, low = index[rest], low[rest]
        # The left and right parts of the first window in one block, then the
        # first minimum of left part, inner part, right part, in that order.
        m = len(rest)
        both, both_low = _window_min(
            columns,
            [np.concatenate((p, p)) for p in pts],
            np.concatenate((centre - _WALK, centre + _INNER + 1)),
            0,
            _WALK - _INNER - 1,
        )
        left, right = both[:m], both[m:]
        left_low, right_low = both_low[:m], both_low[m:]
        take = left_low <= low
        index = np.where(take, left, index)
        low = np.where(take, left_low, low)
        take = right_low < low
        index = np.where(take, right, index)
        low = np.where(take, right_low, low)
        out[rest] = _walk_on(columns, pts, centre, index, low)
    return out


def _certificate(
    columns: list[FloatArray],
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per-sample factors that prove a directrix sample locally nearest.

    For sample ``i``, a point ``x`` at ``r = |x - c_i|`` with ``a = (x - c_i) .
    t_i`` is strictly nearer ``c_i`` than every ``c_j``, ``2 <= |j - i| <=
    _WALK + 1``, if ``|a| k1_i + r k2_i < 1``; ``t_i`` is the sum of the unit
    chords at ``i`` (the bisector, not normalised: ``k1`` divides by its
    length).

    With ``Delta = c_j - c_i`` (``|j - i| = o``), ``|x - c_j|^2 - r^2 =
    |Delta|^2 - 2 (x - c_i) . Delta`` and ``(x - c_i) . Delta <= |a| |Delta| +
    r |Delta_perp|`` (``perp`` to the unit bisector). Over the window, with the
    shortest and longest chords ``L_min``, ``L_max`` and the largest turn
    ``phi`` between chords, every chord is within ``(o + 1/2) phi`` of the
    bisector, so ``|Delta| >= o L_min cos(9 phi)`` and ``|Delta_perp| <= L_max
    phi o^2 / 2``: ``k1 = 1 / (L_min cos)``, ``k2 = L_max phi / (L_min cos)^2``.
    A turn is at most ``1.001`` times the gap between its unit chords (for gaps
    up to 0.1), and ``cos(9 phi) >= 1 - 40.5 phi^2``. A bound of ``1 -
    _CERTAIN`` leaves a gap of ``_CERTAIN L_min^2`` at least, far above the
    distances' round-off: ``k2`` is at least ``k1 / _FAR`` (so ``r < _FAR
    L_min``), the chords' lengths are within a factor :data:`_SPREAD`, else the
    factors are not a number.

    Returns
    -------
    k1, k2 : array, shape (n_points,)
    tangent : array, shape (3, n_points)
        The bisectors, coordinates along axis 0 (0 at the ends, whose factors
        are not a number).
    """
    n_points = len(columns[0])
    tangent = np.zeros((3, n_points))
    if n_points < 2 * _WALK + 3:
        return np.full(n_points, np.nan), np.full(n_points, np.nan), tangent
    # Coordinates along axis 0: each step is one numpy call for all three.
    chord = np.diff(np.stack(columns), axis=1)
    length = np.sqrt((chord * chord).sum(axis=0))
    # Lengths, minus lengths and minus turns, each at the sample after it.
    spread = np.empty((3, n_points))
    spread[0, :-1] = length
    spread[0, -1] = length[-1]
    spread[1] = -spread[0]
    spread[2, [0, -1]] = 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        unit = chord / length
        np.add(unit[:, :-1], unit[:, 1:], out=tangent[:, 1:-1])
        step = unit[:, 1:] - unit[:, :-1]
        gap = np.sqrt((step * step).sum(axis=0))
        # A turn that is not a number (a chord of no length) proves nothing.
        gap[np.isnan(gap)] = np.inf
        np.multiply(gap, -1.001, out=spread[2, 1:-1])
        # Over chords i - w - 1 .. i + w and turns at i - w .. i + w about i.
        low = ndimage.minimum_filter1d(spread, 2 * _WALK + 3, axis=1, mode="nearest")
        shortest, longest, turn = low[0], -low[1], -low[2]
        size = np.sqrt((tangent * tangent).sum(axis=0))
        ok = (turn <= 0.1001) & (longest < shortest * _SPREAD) & (size > 1.0)
        # Not a number where nothing is proved: every bound fails.
        inverse = 1.0 / np.where(ok, shortest * (1.0 - 40.5 * turn * turn), np.nan)
        k1 = inverse / size
        k2 = np.maximum(longest * turn * inverse * inverse, inverse / _FAR)
    return k1, k2, tangent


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
    rows = max(1, BLOCK // (last - first + 1))
    if len(at) <= rows:
        return _block_min(columns, coords, at, first, last)
    index = np.empty(len(at), dtype=np.intp)
    low = np.empty(len(at))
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
    0 run along the long axis, where an argmin along axis 0 would not (for
    fewer than :data:`_FEW` points, np.argmin is faster).
    """
    size, width = dist.shape
    # Few points: numpy's own argmin costs fewer calls (it is slow along axis
    # 0 of long rows only).
    if size > 255 or width < _FEW:
        return np.asarray(np.argmin(dist, axis=0), dtype=np.intp)
    weight = np.arange(size, 0, -1, dtype=np.uint8)[:, None]
    first = np.maximum.reduce((dist == low) * weight, axis=0)
    return size - first.astype(np.intp)


def _walk_buffers(shape: tuple[int, int]) -> tuple[IntArray, FloatArray, FloatArray]:
    """Window, distance and term arrays of ``shape`` (:func:`tlgc._scratch.scratch`)."""
    ints, floats, _ = scratch("walk", shape, 1, 2, 0)
    return ints[0], floats[0], floats[1]
