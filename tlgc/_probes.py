"""The weights whose blends the blend factors are fitted and checked at.

Notation as :mod:`tlgc.blend_factors`: ``n`` demonstrations, convex weights
``w``, ``e_j`` the weights of demonstration ``j`` alone. The *probe weights*
(:func:`probe_weights`) are the ones the factors are fitted at; the *check
weights* (:func:`check_weights`), denser next to each demonstration, are the
ones every squeezed sample is checked at after the fit.
"""

from __future__ import annotations

from itertools import combinations_with_replacement
from math import comb

import numpy as np
import numpy.typing as npt

__all__ = ["check_weights", "concentration", "probe_weights"]

FloatArray = npt.NDArray[np.float64]

# At most this many grid weights: the grid is as fine as that allows.
_MAX_GRID = 40
# Fractions of the way from a vertex towards each other vertex, and towards the
# others' mean, of the probe weights next to the vertices; and towards each
# other vertex, of those along the edges.
_NEAR = (0.05, 0.12)
_EDGE = (0.2, 0.3, 0.4)
# Fractions of the way from a vertex of the weights that check the squeezed
# samples (check_weights).
_CHECK_STEPS = tuple(np.geomspace(0.005, 0.3, 8))


def concentration(weights: FloatArray) -> FloatArray:
    """``lambda(w) = (|w|^2 - 1/n) / (1 - 1/n)`` of weights (..., n), in [0, 1].

    1 at a demonstration, 0 at the mean (and 1 for a single demonstration).
    """
    n = weights.shape[-1]
    if n < 2:
        return np.ones(weights.shape[:-1])
    square = np.einsum("...j,...j->...", weights, weights)
    out = (square - 1.0 / n) / (1.0 - 1.0 / n)
    return np.asarray(np.clip(out, 0.0, 1.0), dtype=np.float64)


def probe_weights(n: int) -> tuple[FloatArray, int]:
    """Return the probe weights (m, n) of the module notes and how many are coarse.

    First the coarse ones, which screen every sampled row: the pairs' midpoints
    and ``(1 - f) e_j + f e_k`` for every ``j != k`` at the largest ``f`` of
    :data:`_NEAR`. Then the grid ``{m / res : sum m = res}`` on the simplex
    (``res`` the finest, up to 6, that keeps at most :data:`_MAX_GRID` points)
    without its vertices and centre (a demonstration, and the mean, where
    ``v = 0``), ``(1 - f) e_j + f e_k`` and ``(1 - f) e_j + f (1 - e_j) /
    (n - 1)`` for every ``j != k`` and ``f`` in :data:`_NEAR`, and ``(1 - f)
    e_j + f e_k`` for ``f`` in :data:`_EDGE` (a blend of two demonstrations
    crosses a spline section's concave stretch between their crossings: with
    only the grid there, blends between its points left by up to 1.4 %).
    """
    if n < 2:
        return np.zeros((0, max(n, 1))), 0
    eye = np.eye(n)
    coarse = [0.5 * (eye[j] + eye[k]) for j in range(n) for k in range(j + 1, n)]
    if n == 2:
        coarse = []  # the midpoint is the mean
    f = _NEAR[-1]
    coarse += [
        (1 - f) * eye[j] + f * eye[k] for j in range(n) for k in range(n) if k != j
    ]
    res = 2
    for r in range(6, 1, -1):
        if comb(r + n - 1, n - 1) - n <= _MAX_GRID:
            res = r
            break
    rows = []
    for combo in combinations_with_replacement(range(n), res):
        counts = np.bincount(combo, minlength=n)
        if counts.max() < res and counts.min() * n != res:
            rows.append(counts / res)
    for f in _NEAR:
        for j in range(n):
            rows.append((1.0 - f) * eye[j] + f * (1.0 - eye[j]) / (n - 1))
            rows.extend((1.0 - f) * eye[j] + f * eye[k] for k in range(n) if k != j)
    for f in _EDGE:
        for j in range(n):
            rows.extend((1.0 - f) * eye[j] + f * eye[k] for k in range(n) if k != j)
    seen = {tuple(np.round(w, 12)) for w in coarse}
    rest = []
    for w in rows:
        key = tuple(np.round(w, 12))
        if key not in seen:
            seen.add(key)
            rest.append(w)
    return np.asarray(coarse + rest, dtype=np.float64), len(coarse)


def check_weights(n: int) -> FloatArray:
    """Return the weights (m, n) every squeezed sample is checked at.

    The probe weights (:func:`probe_weights`), and weights along each edge and
    towards the others' mean from every vertex, at the fractions
    :data:`_CHECK_STEPS`: where the sections fold (a squeeze), the blends between
    probe weights next to a demonstration can leave although the probe points
    hold (needle_threading, a start 3.8 % of the way from one demonstration to
    another, by 0.16 %).
    """
    probes = probe_weights(n)[0]
    if n < 2:
        return probes
    eye = np.eye(n)
    rest = (1.0 - eye) / (n - 1)
    rows = [
        (1.0 - f) * eye[j] + f * towards
        for f in _CHECK_STEPS
        for j in range(n)
        for towards in (rest[j], *(eye[k] for k in range(n) if k != j))
    ]
    return np.concatenate((probes, np.asarray(rows)))
