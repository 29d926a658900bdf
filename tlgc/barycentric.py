"""Barycentric coordinates of a start among the demonstrations' starts.

Notation: ``Q_j = (z_j, x_j, y_j)`` (j = 1..n) are the demonstrations' first
(kept) samples in the first section's frame (``z`` the depth along its tangent,
``(x, y)`` in its (n, b) plane), ``P = (z, q)`` a start there, [m]. The
*start hull* ``H`` is the convex hull of the ``Q_j``; its *shadow* ``H_2`` is
that of the ``q_j`` in the plane.

The coordinates are the piecewise-linear barycentric coordinates of a Delaunay
triangulation of the ``Q_j`` (``w >= 0``, ``sum w = 1``, ``sum w_j Q_j = P``:
linear precision, so every demonstration's own start gets exactly its own
weight ``e_j``, and a start that is a convex blend of the demonstrations' starts
gets that blend's weights wherever they are unique) of the point ``P*`` of
``H`` that stands for ``P``:

* its plane position is ``q`` if ``q`` lies in ``H_2``, else the point ``p_H`` of
  ``H_2`` nearest ``q``;
* its depth is ``z`` moved into the depths ``H`` spans there, ``[z_lo, z_hi]``
  (a start at another depth keeps its place in the plane; the join of
  :mod:`tlgc.approach` takes it to the path along the first tangent).

So the weights are continuous in the start and depend on nothing but the start
and the demonstrations. Where the ``Q_j`` span only a plane (three
demonstrations, or starts on a common plane) the triangulation is that of the
``q_j`` in the first plane and the depth does not matter; collinear starts (two
demonstrations, or starts on a line) make ``H_2`` a segment with the 1-D
piecewise-linear coordinates along it; coincident starts (in the plane) make it
a point, with equal weights ``1/n``. No case divides by zero.

Outside ``H_2``, :func:`start_weights` also answers the fraction ``beta`` of
the way from ``p_H`` to where the ray from ``p_H`` through ``q`` leaves the first
section (:mod:`tlgc._section_exit`): ``q = (1 - beta) p_H + beta g``
(:mod:`tlgc.correspondence` blends two reproductions the same way).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt
from scipy.spatial import ConvexHull, Delaunay, QhullError

from tlgc import _section_exit
from tlgc.cylinder import GeneralizedCylinder

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

# Starts closer than this to H_2 (relative to the first section's size) are on it.
_ON_HULL = 1e-12
# Relative spread below which the starts span one dimension fewer.
_FLAT = 1e-9
# Relative depth spread below which the starts count as on a plane (a thinner
# tetrahedron would give ill-conditioned coordinates for nothing).
_THIN = 1e-6
# Facets of H whose normal is this close to the plane bound no depth.
_UPRIGHT = 1e-12


@dataclass(frozen=True)
class StartHull:
    """The demonstrations' starts in the first frame, triangulated.

    Attributes
    ----------
    points : array, shape (n_demos, 3)
        ``Q_j = (z_j, x_j, y_j)``, [m].
    kind : {"tetrahedra", "triangles", "segment", "point"}
    simplices : array of int, shape (m, d + 1)
        Vertex indices of the triangulation's cells (``d`` = 3, 2, 1, 0).
    transforms : array, shape (m, d, d)
        Maps ``P* - origins`` to the first ``d`` barycentric coordinates.
    origins : array, shape (m, d)
        Each cell's last vertex, in the triangulation's coordinates.
    axis : array, shape (2,)
        The segment's direction in the plane (``"segment"`` only).
    edges : array of int, shape (e, 2)
        Boundary edges of ``H_2`` (vertex indices).
    facets : array, shape (f, 4)
        ``(a_z, a_x, a_y, b)`` of the facets of ``H`` that bound its depth,
        ``a . P + b <= 0`` inside (``"tetrahedra"`` only; else empty).
    scale : float
        The first section's largest radius, [m].
    """

    points: FloatArray
    kind: str
    simplices: IntArray
    transforms: FloatArray
    origins: FloatArray
    axis: FloatArray
    edges: IntArray
    facets: FloatArray
    scale: float

    @cached_property
    def edge_geometry(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Each edge of ``H_2``: its first vertex, its vector, its inward normal.

        Shapes (e, 2); the normal is ``(e_y, -e_x)`` or its opposite, whichever
        points to the starts' centre.
        """
        pts = self.points[:, 1:]
        a = pts[self.edges[:, 0]]
        e = pts[self.edges[:, 1]] - a
        normal = np.column_stack((e[:, 1], -e[:, 0]))
        towards = np.einsum("mi,mi->m", pts.mean(axis=0) - a, normal)
        normal *= np.where(towards < 0.0, -1.0, 1.0)[:, None]
        return a, e, normal


def start_hull(model: GeneralizedCylinder) -> StartHull:
    """Return the start hull of ``model``'s demonstrations (cached on the model)."""
    cached = model._cache.get("start_hull")
    if isinstance(cached, StartHull):
        return cached
    first = model.trimmed_demos[:, 0]
    local = (first - model.directrix[0]) @ model.frames[0]
    scale = float(model.sections.select(slice(0, 1)).max_radius()[0])
    hull = _triangulate(local, scale)
    model._cache["start_hull"] = hull
    return hull


def _triangulate(local: FloatArray, scale: float) -> StartHull:
    q = local[:, 1:]
    n = len(q)
    flat_sv = np.linalg.svd(q - q.mean(axis=0), compute_uv=False)
    none = np.zeros((0, 4))
    if flat_sv[0] <= _FLAT * scale:
        return StartHull(
            local,
            "point",
            np.arange(n)[None],
            np.zeros((1, 0, 0)),
            np.zeros((1, 0)),
            np.zeros(2),
            np.zeros((0, 2), dtype=np.intp),
            none,
            scale,
        )
    if flat_sv[1] <= _FLAT * flat_sv[0] or n < 3:
        return _segment(local, scale)
    edges = np.asarray(ConvexHull(q).simplices, dtype=np.intp)
    sv = np.linalg.svd(local - local.mean(axis=0), compute_uv=False)
    if n >= 4 and sv[2] > _THIN * sv[0]:
        try:
            cells = Delaunay(local)
        except QhullError:
            pass
        else:
            facets = _depth_facets(local, np.asarray(cells.convex_hull))
            hull = _cells_hull(local, "tetrahedra", cells, edges, facets, scale)
            if hull is not None:
                return hull
    try:
        cells = Delaunay(q)
    except QhullError:
        return _segment(local, scale)
    return _cells_hull(local, "triangles", cells, edges, none, scale) or _segment(
        local, scale
    )


def _cells_hull(
    local: FloatArray,
    kind: str,
    cells: Delaunay,
    edges: IntArray,
    facets: FloatArray,
    scale: float,
) -> StartHull | None:
    """Return the :class:`StartHull` of a triangulation's cells that are not flat.

    Near-coplanar starts can leave flat cells, whose transform is not-a-number;
    the others still cover the hull (the flat ones have no volume), so they are
    dropped. None if every cell is flat.
    """
    d = cells.ndim
    ok = np.isfinite(cells.transform).all(axis=(1, 2))
    if not ok.any():
        return None
    return StartHull(
        local,
        kind,
        np.asarray(cells.simplices[ok], dtype=np.intp),
        cells.transform[ok, :d],
        cells.transform[ok, d],
        np.zeros(2),
        edges,
        facets,
        scale,
    )


def _segment(local: FloatArray, scale: float) -> StartHull:
    q = local[:, 1:]
    axis = np.linalg.svd(q - q.mean(axis=0))[2][0]
    order = np.argsort(q @ axis, kind="stable")
    s = q[order] @ axis
    keep = np.flatnonzero(np.diff(s) > 0.0)
    simplices = np.column_stack((order[keep], order[keep + 1])).astype(np.intp)
    step = s[keep + 1] - s[keep]
    return StartHull(
        local,
        "segment",
        simplices,
        -1.0 / step[:, None, None],
        s[keep + 1][:, None],
        axis,
        np.column_stack((order[:-1], order[1:])).astype(np.intp),
        np.zeros((0, 4)),
        scale,
    )


def _depth_facets(local: FloatArray, triangles: IntArray) -> FloatArray:
    """Outward plane equations (f, 4) of the hull facets that bound the depth."""
    a, b, c = (local[triangles[:, i]] for i in range(3))
    normal = np.cross(b - a, c - a)
    offset = -np.einsum("fi,fi->f", normal, a)
    flip = normal @ local.mean(axis=0) + offset > 0.0
    normal[flip] *= -1.0
    offset[flip] *= -1.0
    size = np.linalg.norm(normal, axis=1)
    keep = np.abs(normal[:, 0]) > _UPRIGHT * size
    return np.column_stack((normal[keep], offset[keep]))


@dataclass(frozen=True)
class StartWeights:
    """Where a batch of starts lies among the demonstrations' starts.

    Attributes
    ----------
    weights : array, shape (k, n_demos)
        Convex weights of ``P*`` (module notes).
    beta : array, shape (k,)
        0 inside ``H_2``; outside, the fraction of the way from ``p_H`` to the
        first section's boundary ``g``, in (0, 1] for a start inside the
        section, ``> 1`` for one outside it, ``inf`` where ``p_H`` itself is
        outside the section.
    boundary : array, shape (k, 2)
        ``g`` (meaningful where ``0 < beta < inf``), [m].
    nearest : array, shape (k, 2)
        ``q`` inside ``H_2``, ``p_H`` outside, [m].
    """

    weights: FloatArray
    beta: FloatArray
    boundary: FloatArray
    nearest: FloatArray


def start_weights(
    model: GeneralizedCylinder, hull: StartHull, local: FloatArray
) -> StartWeights:
    """Return the weights of starts ``local`` (k, 3): ``(z, x, y)``, first frame."""
    q = local[:, 1:]
    k = len(q)
    nearest, gap = _nearest_in_shadow(hull, q)
    weights = _coordinates(hull, local[:, 0], nearest)
    beta = np.zeros(k)
    boundary = np.zeros((k, 2))
    out = np.flatnonzero(gap > _ON_HULL * hull.scale)
    if len(out):
        _anchor_inside(model, hull, local[out], nearest, weights, gap, out)
        g, reach, _ = _section_exit.exit_points(model, nearest[out], q[out])
        boundary[out] = g
        beta[out] = np.where(np.isfinite(reach), gap[out] / reach, np.inf)
    return StartWeights(weights, beta, boundary, nearest)


def _anchor_inside(
    model: GeneralizedCylinder,
    hull: StartHull,
    local: FloatArray,
    nearest: FloatArray,
    weights: FloatArray,
    gap: FloatArray,
    rows: IntArray,
) -> None:
    """Move ``p_H`` into the first section where ``H_2`` sticks out of it.

    For a start inside the section whose nearest point ``p_H`` of ``H_2`` is
    not, the anchor becomes where the ray from the starts' centroid (inside
    ``H_2``, which is convex, when the centroid is inside the section) through
    ``p_H`` leaves the section (:func:`tlgc._section_exit.exit_points`, from
    inside): the start then lies between the
    anchor and the section's boundary, as every other start outside ``H_2``
    does, and the anchor moves continuously with it. ``nearest``, ``weights``
    and ``gap`` are updated in place at those ``rows``.
    """
    q = local[:, 1:]
    p = nearest[rows]
    centre = hull.points[:, 1:].mean(axis=0)
    # The centroid's, the starts' and the anchors' tests in one call.
    held = _section_exit.inside(model, np.concatenate((centre[None], q, p)))
    if not held[0]:
        return
    fix = np.flatnonzero(held[1 : 1 + len(q)] & ~held[1 + len(q) :])
    if len(fix) == 0:
        return
    origin = np.broadcast_to(centre, (len(fix), 2))
    anchor = _section_exit.exit_points(model, origin, p[fix])[0]
    at = rows[fix]
    nearest[at] = anchor
    weights[at] = _coordinates(hull, local[fix, 0], anchor)
    gap[at] = np.linalg.norm(q[fix] - anchor, axis=1)


def _nearest_in_shadow(hull: StartHull, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Nearest point of ``H_2`` (k, 2) to each ``q``, and the distance (k,)."""
    if hull.kind == "point":
        centre = hull.points[:, 1:].mean(axis=0)
        nearest = np.broadcast_to(centre, q.shape).copy()
        return nearest, np.linalg.norm(q - nearest, axis=1)
    a, e, inward = hull.edge_geometry
    nearest, gap = q.copy(), np.zeros(len(q))
    if hull.kind == "segment":
        out = np.arange(len(q))
    else:
        # Inside the polygon (on the inner side of every edge): q itself.
        side = q @ inward.T - np.einsum("mi,mi->m", a, inward)
        out = np.flatnonzero((side < 0.0).any(axis=1))
    if len(out) == 0:
        return nearest, gap
    rel = q[out, None, :] - a[None]
    length2 = np.einsum("mi,mi->m", e, e)
    s = np.divide(
        np.einsum("kmi,mi->km", rel, e),
        length2,
        out=np.zeros((len(out), len(a))),
        where=length2 > 0.0,
    )
    foot = a[None] + np.clip(s, 0.0, 1.0)[..., None] * e[None]
    dist = np.linalg.norm(rel - (foot - a[None]), axis=2)
    best = np.argmin(dist, axis=1)
    rows = np.arange(len(out))
    nearest[out], gap[out] = foot[rows, best], dist[rows, best]
    return nearest, gap


def _coordinates(hull: StartHull, depth: FloatArray, plane: FloatArray) -> FloatArray:
    """Weights (k, n) of the points ``P*`` with plane positions on ``H_2``."""
    k, n = len(plane), len(hull.points)
    weights = np.zeros((k, n))
    if hull.kind == "point":
        weights[:] = 1.0 / n
        return weights
    if hull.kind == "tetrahedra":
        z = _clamp_depth(hull, depth, plane)
        x = np.column_stack((z, plane))
    elif hull.kind == "triangles":
        x = plane
    else:
        x = (plane @ hull.axis)[:, None]
    # Barycentric coordinates in every cell; the cell whose smallest one is
    # largest holds the point (up to round-off, which the clip removes).
    b = np.einsum("mij,kmj->kmi", hull.transforms, x[:, None, :] - hull.origins[None])
    bary = np.concatenate((b, 1.0 - b.sum(axis=2, keepdims=True)), axis=2)
    cell = np.argmax(bary.min(axis=2), axis=1)
    rows = np.arange(k)
    chosen = np.clip(bary[rows, cell], 0.0, None)
    chosen /= chosen.sum(axis=1, keepdims=True)
    np.add.at(weights, (rows[:, None], hull.simplices[cell]), chosen)
    return weights


def depth_span(hull: StartHull, plane: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(z_lo, z_hi)`` (k,) each: the depths ``H`` spans at plane positions (k, 2).

    For positions in ``H_2``. Where the starts span a plane or a line that is
    not along the tangent, one depth (``z_lo = z_hi``, the blend of the
    ``z_j`` with the position's weights); where they share one plane position,
    their smallest and largest depth.
    """
    f = hull.facets
    z = hull.points[:, 0]
    if hull.kind == "point":
        return np.full(len(plane), z.min()), np.full(len(plane), z.max())
    if hull.kind != "tetrahedra":
        at = _coordinates(hull, np.zeros(len(plane)), plane) @ z
        return at, at.copy()
    # On facet f: a_z z + a_x x + a_y y + b = 0.
    at = -(plane @ f[:, 1:3].T + f[:, 3]) / f[:, 0]
    upper = f[:, 0] > 0.0
    hi = np.min(np.where(upper, at, np.inf), axis=1)
    lo = np.max(np.where(upper, -np.inf, at), axis=1)
    mid = 0.5 * (lo + hi)
    crossed = lo > hi
    return np.where(crossed, mid, lo), np.where(crossed, mid, hi)


def _clamp_depth(hull: StartHull, depth: FloatArray, plane: FloatArray) -> FloatArray:
    """``z`` (k,) moved into the depths ``H`` spans at ``plane``."""
    lo, hi = depth_span(hull, plane)
    return np.asarray(np.clip(depth, lo, hi), dtype=np.float64)
