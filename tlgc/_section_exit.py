"""Where rays from points of the first section leave it, for many rays at once.

The first section is star-shaped about its centre (the directrix), not about
an arbitrary point of it, so a ray from a point ``o`` inside may leave and
enter it more than once. Its boundary is tabulated once per model as a polygon
of :data:`VERTICES` points ``rho_0(theta_k) (cos theta_k, sin theta_k)`` at
equal angles (cached on the model); each ray is cut with every edge at once.
The exit returned is the first crossing at or beyond the ray's target ``q``
where ``q`` lies inside the section (so ``q`` lies between ``o`` and the exit),
else the first crossing. Where ``q`` is outside, the crossing is then refined on
the section itself by bisection in a bracket of :data:`BRACKET` of its length
(the point is where a start outside is moved to: it must lie inside), and
whether ``q`` is inside is decided on the section itself too.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from tlgc.cylinder import GeneralizedCylinder

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Vertices of the tabulated boundary.
VERTICES = 1024
#: Relative half-width of the bracket the bisection refines.
BRACKET = 1e-3
_BISECTIONS = 40
# Rays cut with every edge at once: (rays, VERTICES) arrays of half a megabyte.
_RAYS = 64


def _excess(model: GeneralizedCylinder, x: FloatArray) -> FloatArray:
    """``|x| - rho_0(angle(x))`` (k,) for points (k, 2) of the first plane, [m]."""
    zero = np.zeros(len(x), dtype=np.intp)
    rho = model.sections.radius_at(zero, np.arctan2(x[:, 1], x[:, 0]))
    return np.asarray(np.hypot(x[:, 0], x[:, 1]) - rho, dtype=np.float64)


def _polygon(model: GeneralizedCylinder) -> FloatArray:
    """Return the tabulated boundary (VERTICES + 1, 2), closed (cached)."""
    cached = model._cache.get("first_boundary")
    if isinstance(cached, np.ndarray):
        return cached
    theta = np.linspace(0.0, 2.0 * np.pi, VERTICES + 1)
    theta[-1] = 0.0
    rho = model.sections.radius_at(np.zeros(len(theta), dtype=np.intp), theta)
    out = rho[:, None] * np.column_stack((np.cos(theta), np.sin(theta)))
    out.setflags(write=False)
    model._cache["first_boundary"] = out
    return out


def exit_points(
    model: GeneralizedCylinder, origin: FloatArray, q: FloatArray
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Where rays from ``origin`` (k, 2) through ``q`` (k, 2) leave the first section.

    Returns
    -------
    exit : array, shape (k, 2)
        [m], in the first plane.
    reach : array, shape (k,)
        Distance of the exit from ``origin``, [m]; ``inf`` where ``origin`` is
        not inside the section.
    q_inside : array of bool, shape (k,)
        Whether ``q`` lies inside the section.
    """
    span = q - origin
    length = np.linalg.norm(span, axis=1)
    d = span / length[:, None]
    # Both ends' tests in one call (a spline's radius costs per call).
    ends = _excess(model, np.concatenate((q, origin))) < 0.0
    q_inside, start_ok = ends[: len(q)], ends[len(q) :]
    # Blocks of rays whose (rays, edges) arrays stay in the cache.
    poly = _polygon(model)
    edges = poly[:-1], np.diff(poly, axis=0)
    near = np.where(q_inside, length, 0.0)
    first = np.empty(len(q))
    for lo in range(0, len(q), _RAYS):
        block = slice(lo, lo + _RAYS)
        first[block] = _first_crossing(edges, origin[block], d[block], near[block])
    # q inside but no crossing beyond it (the table's chords): its own distance.
    first = np.where(np.isfinite(first), first, length)
    out = np.flatnonzero(~q_inside & start_ok)
    if len(out):
        first[out] = _refine(model, origin[out], d[out], first[out])
    exit_ = origin + first[:, None] * d
    reach = np.where(start_ok, first, np.inf)
    return exit_, reach, q_inside


def _first_crossing(
    edges: tuple[FloatArray, FloatArray],
    origin: FloatArray,
    d: FloatArray,
    near: FloatArray,
) -> FloatArray:
    """Nearest ``t >= near`` (k,) at which ``origin + t d`` crosses the polygon.

    ``edges``: the polygon's vertices and edge vectors (VERTICES, 2) each;
    ``inf`` where no crossing is that far.
    """
    a, e = edges
    # o + t d = a + s e, for every ray (rows) and edge (columns).
    denom = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    w = a[None] - origin[:, None]
    safe = np.where(denom == 0.0, np.inf, denom)
    t = (w[..., 0] * e[None, :, 1] - w[..., 1] * e[None, :, 0]) / safe
    s = (w[..., 0] * d[:, None, 1] - w[..., 1] * d[:, None, 0]) / safe
    hit = (s >= 0.0) & (s <= 1.0) & (t > 0.0)
    beyond = hit & (t >= near[:, None])
    return np.asarray(np.where(beyond, t, np.inf).min(axis=1), dtype=np.float64)


def inside(model: GeneralizedCylinder, x: FloatArray) -> BoolArray:
    """Whether points (k, 2) of the first plane lie inside the first section."""
    return np.asarray(_excess(model, x) < 0.0, dtype=np.bool_)


def _refine(
    model: GeneralizedCylinder, origin: FloatArray, d: FloatArray, t: FloatArray
) -> FloatArray:
    """Return the section's own crossing near ``t`` (m,), from inside."""
    lo, hi = t * (1.0 - BRACKET), t * (1.0 + BRACKET)
    inside_lo = _excess(model, origin + lo[:, None] * d) < 0.0
    lo = np.where(inside_lo, lo, 0.0)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        outside = _excess(model, origin + mid[:, None] * d) >= 0.0
        hi = np.where(outside, mid, hi)
        lo = np.where(outside, lo, mid)
    return np.asarray(lo, dtype=np.float64)
