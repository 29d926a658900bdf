"""The sections' planes and frames as table rows, for the membership ratio.

:mod:`tlgc._section_ratio` walks a point between two section planes and takes
its ratio there from these tables: each section's tangent and frame as rows
(long contiguous loops over the coordinates), the signed distance to a plane
in one fixed order (``((x_0 t_0 + x_1 t_1) + x_2 t_2) - t . c``, the same
numbers whatever the layout), and a bucket table that sorts arc lengths into
the sections faster than ``searchsorted`` for many keys.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from tlgc.cylinder import GeneralizedCylinder

__all__ = [
    "PLANE_SLACK",
    "SLACK",
    "Planes",
    "along",
    "clip",
    "dot_rows",
    "lookup",
    "pair_reach",
    "plane_distances",
    "planes",
    "position",
    "round_off",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

#: Relative slack of the boundary (as :func:`tlgc.contains`).
SLACK = 1e-9
#: Distance within which a point lies on a plane, relative to the size of the
#: model's coordinates (as :func:`tlgc.contains`).
PLANE_SLACK = 1e-12
# Buckets of the lookup table per section (position), and the fewest keys
# worth it.
_BUCKETS = 8
_LOOKUP = 2048


@dataclass(frozen=True)
class Planes:
    """The sections' planes and frames as table rows, for the walk.

    Attributes
    ----------
    tangent : array, shape (5, n_sections)
        Rows ``t_x, t_y, t_z, t . c, u``: each section's tangent, the dot of
        its centre on it, [m], and the arc length of its centre, [m].
    frame : array, shape (8, n_sections)
        Rows ``n_x, b_x, n_y, b_y, n_z, b_z, n . c, b . c`` (normals and
        binormals, the dots of the centres on them, [m]).
    u : array, shape (n_sections,)
        Arc length of each section's centre, [m].
    centres : array, shape (n_sections, 3)
    inner_u : array, shape (n_sections - 2,)
        ``u[1:-1]``: its sorted position is the pair of a jump, clipped.
    bounds : array, shape (n_sections,)
        ``inner_u`` between ``-inf`` and ``inf``.
    guess : array of int, shape (n_buckets + 1,)
        Sorted position in ``bounds`` of the start of each of the
        ``n_buckets`` equal steps of ``inner_u``'s span (:func:`position`).
    lowest, per_bucket : float
        The span's start, [m], and buckets per metre.
    """

    tangent: FloatArray
    frame: FloatArray
    u: FloatArray
    centres: FloatArray
    inner_u: FloatArray
    bounds: FloatArray
    guess: IntArray
    lowest: float
    per_bucket: float

    @property
    def top(self) -> int:
        """The last pair's index."""
        return len(self.u) - 2


def planes(model: GeneralizedCylinder) -> Planes:
    """Return the :class:`Planes` of ``model`` (cached on it)."""
    cached = model._cache.get("planes")
    if isinstance(cached, Planes):
        return cached
    n_sec = model.sections.n_sections
    c = np.ascontiguousarray(model.directrix[:n_sec])
    frames = model.frames[:n_sec]
    u = np.ascontiguousarray(model.arc_length[:n_sec], dtype=np.float64)
    dots = [np.einsum("ij,ij->i", c, frames[:, :, a]) for a in range(3)]
    tangent = np.vstack((frames[:, :, 0].T, dots[0], u))
    frame = np.vstack(
        [frames[:, a, b] for a in range(3) for b in (1, 2)] + [dots[1], dots[2]]
    )
    out = Planes(
        np.ascontiguousarray(tangent),
        np.ascontiguousarray(frame),
        u,
        c,
        *lookup(np.ascontiguousarray(u[1:-1])),
    )
    model._cache["planes"] = out
    return out


def round_off(model: GeneralizedCylinder) -> float:
    """Return the distance below which points differ by round-off only, [m] (cached).

    :data:`PLANE_SLACK` of the size of the model's coordinates: a point this
    near a plane lies on it, a start this near a path's first point starts it.
    """
    cached = model._cache.get("round_off")
    if isinstance(cached, float):
        return cached
    tol = PLANE_SLACK * max(float(np.abs(model.directrix).max()), 1.0)
    model._cache["round_off"] = tol
    return tol


def lookup(
    inner_u: FloatArray,
) -> tuple[FloatArray, FloatArray, IntArray, float, float]:
    """Return the fields ``inner_u`` to ``per_bucket`` of :class:`Planes`."""
    n_buckets = _BUCKETS * max(len(inner_u), 1)
    lowest = float(inner_u[0]) if len(inner_u) else 0.0
    span = float(inner_u[-1]) - lowest if len(inner_u) else 0.0
    per_bucket = n_buckets / span if span > 0.0 else 0.0
    edges = lowest + np.arange(n_buckets + 1) * (span / n_buckets)
    bounds = np.concatenate(([-np.inf], inner_u, [np.inf]))
    guess = np.searchsorted(inner_u, edges) + 1
    return inner_u, bounds, guess, lowest, per_bucket


def pair_reach(model: GeneralizedCylinder, p: Planes) -> FloatArray:
    """Pair ``j``'s larger largest radius plus its step (s - 1,), [m] (cached)."""
    cached = model._cache.get("pair_reach")
    if isinstance(cached, np.ndarray):
        return cached
    sections = model.sections
    vertices = getattr(sections, "coefs", None)
    if sections.kind == "spline" and vertices is not None:
        # Twice the farthest loop vertex (a piece's first point): sampling every
        # loop finely costs more than all the searches. A pair beyond a reach
        # too short would only be missed: a point it holds counts as outside.
        rho_max = 2.0 * np.linalg.norm(vertices[:, :, 0, :], axis=-1).max(axis=1)
    else:
        rho_max = sections.max_radius()
    steps = np.linalg.norm(np.diff(p.centres, axis=0), axis=1)
    reach = (np.maximum(rho_max[:-1], rho_max[1:]) + steps) * (1.0 + SLACK)
    model._cache["pair_reach"] = reach
    return np.asarray(reach, dtype=np.float64)


def along(p: Planes, x: FloatArray, j: IntArray) -> FloatArray:
    """``t_j . x - t_j . c_j`` for rows ``x`` (3, m) and pairs ``j`` (m,) or (r, m).

    Evaluated as ``((x_0 t_0 + x_1 t_1) + x_2 t_2) - t . c`` (the same numbers
    for every layout of ``j``), in place on one gather of the table.
    """
    g = p.tangent[:4].take(j, axis=1)
    return dot_rows(g, x, j.ndim)


def dot_rows(g: FloatArray, x: FloatArray, ndim: int) -> FloatArray:
    """``((g_0 x_0 + g_1 x_1) + g_2 x_2) - g_3`` of gathered rows ``g``, in place."""
    xs = x.reshape((3,) + (1,) * (ndim - 1) + x.shape[1:])
    g[:3] *= xs
    out = g[0]
    out += g[1]
    out += g[2]
    out -= g[3]
    return out


def plane_distances(p: Planes, x: FloatArray) -> FloatArray:
    """Signed distances (n_sections, m) of rows ``x`` (3, m) to every plane.

    In :func:`dot_rows`' order (the numbers :func:`along` gives), without
    gathering the table per point.
    """
    t = p.tangent[:4, :, None]
    out = t[0] * x[0]
    out += t[1] * x[1]
    out += t[2] * x[2]
    out -= t[3]
    return np.asarray(out, dtype=np.float64)


def clip(j: IntArray, top: int) -> IntArray:
    """``j`` clipped to ``[0, top]``, in place."""
    np.maximum(j, 0, out=j)
    np.minimum(j, top, out=j)
    return j


def position(p: Planes, key: FloatArray) -> IntArray:
    """``np.searchsorted(p.inner_u, key)``, by a table's guess for many keys.

    The guess, the position of the start of the key's bucket, is moved up
    once; where that does not put the key between its neighbours in
    ``bounds`` (``inner_u`` is not spread evenly enough there, or the key is
    not a number) it is searched for.
    """
    if len(key) < _LOOKUP:
        return np.searchsorted(p.inner_u, key)
    b = key - p.lowest
    b *= p.per_bucket
    np.fmax(b, 0.0, out=b)
    np.fmin(b, len(p.guess) - 1, out=b)
    e = p.guess.take(b.astype(np.intp))
    e += p.bounds.take(e) < key
    ok = p.bounds.take(e) >= key
    ok &= p.bounds.take(e - 1) < key
    e -= 1
    if not ok.all():
        bad = np.flatnonzero(~ok)
        e[bad] = np.searchsorted(p.inner_u, key[bad])
    return e
