"""Temporal alignment of demonstrations of different lengths (paper §4.1).

``resample``: a cubic spline through each demonstration over its normalised time
(its time stamps scaled to [0, 1], or ``linspace(0, 1, n_i)`` without stamps),
evaluated at ``n_points`` equally spaced times. A demonstration that already has
``n_points`` samples and no time stamps is kept as it is.

``dtw``: every demonstration is first resampled, then warped onto the first one
by dynamic time warping: sample ``k`` of the result is the mean of the samples the
optimal warping path matches with sample ``k`` of the first demonstration.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, TypeAlias

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline

from tlgc import quaternions

FloatArray = npt.NDArray[np.float64]
Alignment: TypeAlias = Literal["resample", "dtw"]
ALIGNMENTS: tuple[Alignment, ...] = ("resample", "dtw")


def resample(
    demo: FloatArray, n_points: int, times: FloatArray | None = None
) -> FloatArray:
    """Resample one demonstration to ``n_points`` by a cubic spline over time.

    Parameters
    ----------
    demo : array, shape (n_i, 3)
    n_points : int
    times : array, shape (n_i,), optional
        Strictly increasing time stamps, [s].

    Returns
    -------
    array, shape (n_points, 3)
    """
    if times is None:
        if len(demo) == n_points:
            return demo.copy()
        times = np.linspace(0.0, 1.0, len(demo))
    else:
        times = (times - times[0]) / (times[-1] - times[0])
    spline = CubicSpline(times, demo, axis=0, bc_type="not-a-knot")
    return np.asarray(spline(np.linspace(0.0, 1.0, n_points)), dtype=np.float64)


def dtw_path(
    a: FloatArray, b: FloatArray
) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """Return the optimal dynamic-time-warping path between two curves.

    The accumulated cost is filled one anti-diagonal at a time (each diagonal is
    one vectorised step), then the path is traced back.

    Parameters
    ----------
    a : array, shape (n, 3)
    b : array, shape (m, 3)

    Returns
    -------
    ia, ib : arrays of int, shape (path_length,)
        Matched sample indices, both non-decreasing, from (0, 0) to (n-1, m-1).
    """
    n, m = len(a), len(b)
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for d in range(2, n + m + 1):
        rows = np.arange(max(1, d - m), min(n, d - 1) + 1)
        cols = d - rows
        best = np.minimum(
            np.minimum(acc[rows - 1, cols], acc[rows, cols - 1]),
            acc[rows - 1, cols - 1],
        )
        acc[rows, cols] = cost[rows - 1, cols - 1] + best
    path_a, path_b = [n - 1], [m - 1]
    i, j = int(n), int(m)
    while i > 1 or j > 1:
        moves = (acc[i - 1, j - 1], acc[i - 1, j], acc[i, j - 1])
        step = int(np.argmin(moves))
        if step == 0:
            i, j = i - 1, j - 1
        elif step == 1:
            i -= 1
        else:
            j -= 1
        path_a.append(i - 1)
        path_b.append(j - 1)
    return np.array(path_a[::-1], dtype=np.intp), np.array(path_b[::-1], dtype=np.intp)


def align(
    demos: Sequence[FloatArray],
    n_points: int,
    method: Alignment = "resample",
    times: Sequence[FloatArray] | None = None,
) -> FloatArray:
    """Align demonstrations to a common length.

    Parameters
    ----------
    demos : sequence of array, shape (n_i, 3)
    n_points : int
        Common length ``N``.
    method : {"resample", "dtw"}
    times : sequence of array, shape (n_i,), optional

    Returns
    -------
    array, shape (n_demos, n_points, 3)
    """
    return align_poses(demos, None, n_points, method, times)[0]


def align_poses(
    demos: Sequence[FloatArray],
    orientations: Sequence[FloatArray] | None,
    n_points: int,
    method: Alignment = "resample",
    times: Sequence[FloatArray] | None = None,
) -> tuple[FloatArray, FloatArray | None]:
    """Align demonstrations and their orientations to a common length.

    The orientations follow the positions' alignment: resampled at the same
    normalised times, on the sphere (piecewise slerp, not component-wise), and
    for ``dtw`` averaged over the same matched samples (chordal mean).

    Parameters
    ----------
    demos : sequence of array, shape (n_i, 3)
    orientations : sequence of array, shape (n_i, 4), or None
        Unit quaternions, scalar-last ``(x, y, z, w)``, one per position.
    n_points : int
    method : {"resample", "dtw"}
    times : sequence of array, shape (n_i,), optional

    Returns
    -------
    positions : array, shape (n_demos, n_points, 3)
    orientations : array, shape (n_demos, n_points, 4), or None
        Sign-continuous along each demo.
    """
    stamps: Sequence[FloatArray | None] = (
        times if times is not None else [None] * len(demos)
    )
    out = np.stack(
        [resample(d, n_points, t) for d, t in zip(demos, stamps, strict=True)]
    )
    turns = None
    if orientations is not None:
        turns = np.empty((len(orientations), n_points, 4))
        for j, (q, t) in enumerate(zip(orientations, stamps, strict=True)):
            resample_orientations(q, n_points, t, out=turns[j])
    if method == "dtw":
        reference = out[0]
        for j in range(1, len(out)):
            ia, ib = dtw_path(reference, out[j])
            counts = np.bincount(ia, minlength=n_points)[:, None]
            sums = np.zeros((n_points, 3))
            np.add.at(sums, ia, out[j][ib])
            if turns is not None:
                qsum = np.zeros((n_points, 4))
                np.add.at(qsum, ia, turns[j][ib])
                np.divide(qsum, np.linalg.norm(qsum, axis=1, keepdims=True), out=qsum)
                quaternions.make_continuous(qsum)
                turns[j] = qsum
            out[j] = sums / counts
    return out, turns


def resample_orientations(
    q: FloatArray,
    n_points: int,
    times: FloatArray | None = None,
    *,
    out: FloatArray | None = None,
) -> FloatArray:
    """Resample unit quaternions (n_i, 4) to ``n_points`` on the sphere.

    Like :func:`resample`, at the same normalised times, by piecewise slerp.
    ``out`` (``(n_points, 4)``), if given, receives the result and is returned.
    """
    if times is None and len(q) == n_points:
        if out is None:
            return quaternions.continuous(q)
        out[...] = q
        quaternions.make_continuous(out)
        return out
    q = quaternions.continuous(q)
    if times is None:
        times = np.linspace(0.0, 1.0, len(q))
    else:
        times = (times - times[0]) / (times[-1] - times[0])
    result = quaternions.resample(q, times, np.linspace(0.0, 1.0, n_points))
    if out is None:
        return result
    out[...] = result
    return out
