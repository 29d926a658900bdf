"""Keep a reproduction inside its cylinder: the last step of both correspondences.

Notation: ``x_i`` is point ``i`` of a path (``i = 0`` its start), ``c_i`` the
directrix sample of the same index, ``r_i`` the point's membership ratio
(:func:`tlgc._section_ratio.ratios`, that of :func:`tlgc.contains`: ``r <= 1``
is inside). The paper's path lies on the section planes, inside; a blend of
the demonstrations from a start in their start hull is held inside by the
blend factors (:mod:`tlgc.blend_factors`). Neither holds for a start beside
the hull's shadow, where the blend is mixed with the paper's boundary path
(:func:`tlgc.correspondence.demo_paths`' ``mixed``), nor for the first samples
of a path joined from a start off the first plane
(:func:`tlgc.approach.join_inside`): these may leave where the sections'
planes, through the demonstrations' crossings, tilt away from the path.

Each such path that leaves is drawn towards the directrix where it leaves,

    x_i <- c_i + (1 - e_i) (x_i - c_i),

with ``e_i`` the upper envelope (:func:`tlgc.fit.upper_envelope`, over the
model's smoothing width) of the deficits ``d_i = 1 - rho / r_i`` of the points
outside (0 elsewhere), which would bring a point of ratio proportional to its
offset to the target ratio ``rho``: ``e >= d`` everywhere, it is continuous,
and it is 0 away from where the path leaves, so a path that stays inside is
returned unchanged (bit for bit). The start (``i = 0``) never moves. A point's
ratio need not be proportional to its offset (its section plane turns as it
moves), so the check is repeated: the target starts at ``1 - MARGIN``, its
distance from the boundary doubles each round, and the last of :data:`ROUNDS`
rounds puts the points still outside on the directrix (ratio 0). The envelope
of that round can draw a neighbour out (a radial draw about ``c_i`` need not
stay inside where the point's section planes are not those of ``c_i``): the
last round is repeated up to ``_EXTRA`` times, and a point still outside then
is put on the directrix alone. Only the samples a round moves change.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from tlgc import _section_ratio
from tlgc.cylinder import GeneralizedCylinder
from tlgc.fit import smoothing_half_width, upper_envelope

__all__ = ["MARGIN", "ROUNDS", "keep_inside"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

#: How far inside a point outside is brought at first: to ratio ``1 - MARGIN``.
MARGIN = 0.01
#: Shrinks of a path that still leaves; the last one is onto the directrix.
ROUNDS = 6
# Rounds after the last that again put the points still outside on the
# directrix (a neighbour's envelope can draw a point out).
_EXTRA = 4


def keep_inside(
    model: GeneralizedCylinder,
    paths: FloatArray,
    upto: int | None = None,
    pairs: IntArray | None = None,
    rows: IntArray | None = None,
) -> FloatArray:
    """Return ``paths`` (n, K, 3), each drawn into the cylinder where it leaves it.

    Rows that stay inside are not touched; the others are changed in place,
    only at the samples the draw moves. ``rows`` (k,): the rows to hold
    (default all); the others are not looked at. ``upto``: only the samples
    before it can leave (default all); a sample the draw moves is checked from
    then on too. ``pairs`` (k, upto - 1): a section pair that likely holds each
    of samples ``1 .. upto - 1`` of those rows, asked first
    (:func:`tlgc._section_ratio.held`); -1 for a sample known to be inside. A
    sample a pair holds counts as inside (as for :func:`tlgc.contains`) until a
    round moves it.
    """
    n_points = paths.shape[1]
    rows = np.arange(len(paths)) if rows is None else np.asarray(rows, dtype=np.intp)
    k = len(rows)
    stop = n_points if upto is None else min(upto, n_points)
    cols = np.arange(1, stop)
    if k == 0 or len(cols) == 0:
        return paths
    width = smoothing_half_width(model.n_points)
    # The ratio of every sample that can leave (0: known inside); a round
    # changes only the samples it moves, so only those are asked again.
    ratio = np.zeros((k, n_points))
    # Rows by an index array, samples by a slice: one contiguous copy (an index
    # array on the middle axis would make a transposed copy that the reshape
    # copies again, for 1000 paths about 75 ms against 8 ms on these VMs).
    points = paths[rows, 1:stop].reshape(-1, 3)
    hint = np.tile(cols, k)
    if pairs is None:
        ratio[:, 1:stop] = _section_ratio.ratios(model, points, hint).reshape(k, -1)
    else:
        flat = np.zeros(len(points))
        ask = np.flatnonzero(pairs.ravel() >= 0)
        ask = ask[~_section_ratio.held(model, points[ask], pairs.ravel()[ask])]
        if len(ask):
            flat[ask] = _section_ratio.ratios(model, points[ask], hint[ask])
        ratio[:, 1:stop] = flat.reshape(k, -1)
    for round_ in range(ROUNDS + _EXTRA + 1):
        out = ratio > 1.0
        leaving = np.flatnonzero(out.any(axis=1))
        if len(leaving) == 0:
            break
        rows, ratio, out = rows[leaving], ratio[leaving], out[leaving]
        if round_ == ROUNDS + _EXTRA:
            # Drawn out again and again by their neighbours' envelopes: onto
            # the directrix, these points alone.
            row, col = np.nonzero(out)
            paths[rows[row], col] = model.directrix[col]
            break
        target = 0.0 if round_ >= ROUNDS - 1 else 1.0 - MARGIN * 2.0**round_
        deficit = np.where(out, 1.0 - target / np.where(out, ratio, 1.0), 0.0)
        keep = 1.0 - np.minimum(upper_envelope(deficit.T, width).T, 1.0)
        keep[:, 0] = 1.0
        row, col = np.nonzero(keep < 1.0)
        centre = model.directrix[col]
        moved = centre + keep[row, col, None] * (paths[rows[row], col] - centre)
        paths[rows[row], col] = moved
        ratio[row, col] = _section_ratio.ratios(model, moved, col)
    return paths
