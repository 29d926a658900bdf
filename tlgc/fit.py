"""Fit one cross-section per directrix sample to its effective points (paper §4.1.2).

Notation: ``local`` has shape ``(n_points, m, 2)``: the ``m`` effective points of
each section in its (n, b) plane, [m] (:mod:`tlgc.crossings`). Every fitted
section is star-shaped about the directrix (its origin) and encloses them.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from tlgc.cross_sections import (
    KNOTS_PER_PIECE,
    CircleSections,
    EllipseSections,
    SplineSections,
)
from tlgc.exceptions import TLGCError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

# Rays around the directrix that bound every section from below, so each section
# is star-shaped about the directrix with room to spare.
_CORE_RAYS = 8
_CORE_FRACTION = 0.05
# Half-width of the envelope that smooths sections along the skill, as a fraction
# of the number of samples.
_SMOOTHING_FRACTION = 0.01
#: Fixed angles at which a spline section samples its hull (paper profile).
SPLINE_ANGLES = 24
# Sections whose hulls are found together.
_HULL_BLOCK = 256
# A point this far (relative) inside its set's extreme points is no hull vertex.
_INTERIOR = 1e-6


def thickness(local: FloatArray, min_thickness: float) -> FloatArray:
    """Smallest half-width each section keeps about its origin, shape (n_points,)."""
    return np.maximum(_CORE_FRACTION * _farthest(local), min_thickness)


def _farthest(local: FloatArray) -> FloatArray:
    """Largest distance of each section's points from its origin, (n_points,).

    ``np.linalg.norm(local, axis=2).max(axis=1)`` to the bit, point by point:
    reductions over trailing axes of 2 and of a few points are slow.
    """
    x, y = local[..., 0], local[..., 1]
    dist = np.sqrt(x * x + y * y)
    out = dist[:, 0].copy()
    for j in range(1, dist.shape[1]):
        np.maximum(out, dist[:, j], out=out)
    return out


def upper_envelope(values: FloatArray, half_width: int) -> FloatArray:
    """Smooth ``values`` along axis 0 without ever going below them.

    A running maximum over ``2 w + 1`` samples, then a running mean over as many:
    each mean averages maxima whose windows all hold the centre sample, so the
    result is at least the input everywhere. The ends repeat their last value.

    Parameters
    ----------
    values : array, shape (n, ...)
    half_width : int
        ``w``, in samples; 0 returns a copy.
    """
    if half_width <= 0:
        return values.copy()
    size = 2 * half_width + 1
    peaks = ndimage.maximum_filter1d(values, size, axis=0, mode="nearest")
    smooth = ndimage.uniform_filter1d(peaks, size, axis=0, mode="nearest")
    # The running mean rounds; never let it dip below the input by round-off.
    return np.asarray(np.maximum(smooth, values), dtype=np.float64)


def smoothing_half_width(n_sections: int) -> int:
    """Half-width of the envelope along the skill: 1 % of the samples."""
    return max(1, round(_SMOOTHING_FRACTION * n_sections))


def fit_circles(local: FloatArray, min_thickness: float) -> CircleSections:
    """Circles through the farthest effective point, smoothed along the skill.

    The radii follow the upper envelope (:func:`upper_envelope`) of the farthest
    distances, so they never shrink below an effective point and do not jump
    where a demonstration's crossings change from one section to the next.
    """
    radii = _farthest(local)
    radii = upper_envelope(radii, smoothing_half_width(len(radii)))
    return CircleSections(np.maximum(radii, min_thickness))


def second_moments(local: FloatArray) -> FloatArray:
    """Second moments (n, 2, 2) of each section's distinct points about its origin.

    The mean of ``l l^T`` over a row's points, each counted once: a row with
    fewer crossings than the widest repeats its first point
    (:func:`tlgc.crossings.section_points`), and counted, the copies would
    weigh the first demonstration's crossing more (so the moments would depend
    on the demonstrations' order).
    """
    x, y = local[..., 0], local[..., 1]
    x0, y0 = x[:, 0], y[:, 0]
    xx, xy, yy, count = x0 * x0, x0 * y0, y0 * y0, np.ones(len(local))
    # Column by column (reductions over a few points are slow); the copies of
    # the first point are the only exact repeats of it.
    for j in range(1, local.shape[1]):
        xj, yj = x[:, j], y[:, j]
        distinct = (xj != x0) | (yj != y0)
        xx += np.where(distinct, xj * xj, 0.0)
        xy += np.where(distinct, xj * yj, 0.0)
        yy += np.where(distinct, yj * yj, 0.0)
        count += distinct
    moment = np.stack((np.stack((xx, xy), 1), np.stack((xy, yy), 1)), 1)
    return np.asarray(moment / count[:, None, None], dtype=np.float64)


def fit_ellipses(local: FloatArray, min_thickness: float) -> EllipseSections:
    """Ellipses centred on the directrix that enclose every effective point.

    The axes are the principal axes of the second moment of the effective points
    about the directrix (:func:`second_moments`: each distinct point counted
    once; the repeats that pad a row drew the axes towards the first
    demonstration on ``reaching1``, whose demos cross some planes up to seven
    times); both semi-axes are then scaled by the smallest factor that encloses
    every point. The minor axis is at least :func:`thickness`.
    """
    floor = thickness(local, min_thickness)
    evals, evecs = np.linalg.eigh(second_moments(local))  # ascending
    major = evecs[:, :, 1]
    angle = np.arctan2(major[:, 1], major[:, 0])
    s1 = np.maximum(np.sqrt(np.maximum(evals[:, 1], 0.0)), floor)
    s2 = np.maximum(np.sqrt(np.maximum(evals[:, 0], 0.0)), floor)
    u = np.einsum("imd,id->im", local, major)
    v = np.einsum("imd,id->im", local, evecs[:, :, 0])
    scale = np.sqrt((u / s1[:, None]) ** 2 + (v / s2[:, None]) ** 2).max(axis=1)
    scale = np.maximum(scale, 1.0)
    a = np.maximum(s1 * scale, floor)
    b = np.maximum(s2 * scale, floor)
    return EllipseSections(np.stack((a, b), axis=1), angle)


def fit_splines(local: FloatArray, min_thickness: float) -> SplineSections:
    """Fit closed splines around the convex hull of each section's effective points.

    A ring of :data:`_CORE_RAYS` points at :func:`thickness` about the origin joins
    the effective points, so the hull never degenerates (two demos, collinear
    points) and always holds the directrix inside. The hull's boundary is sampled
    at :data:`SPLINE_ANGLES` fixed angles of the section's (n, b) frame, and the
    closed cubic spline with centripetal breaks interpolates those samples, after
    each angle's samples are smoothed along the skill by their upper envelope
    (:func:`upper_envelope`); it is then scaled about its origin until it
    encloses every effective point (the scale factors smoothed the same way).

    Interpolating the hull's vertices themselves (the authors' code) makes a
    section jump wherever a point joins or leaves the vertex set, and a
    reproduction with it; the hull's boundary at fixed angles moves continuously
    with the data, and the evenly spread samples keep the spline from
    overshooting.

    Raises
    ------
    TLGCError
        If a fitted loop is not star-shaped about the directrix.
    """
    n_sections = local.shape[0]
    ring_angle = np.linspace(0.0, 2.0 * np.pi, _CORE_RAYS, endpoint=False)
    ring = np.stack((np.cos(ring_angle), np.sin(ring_angle)), axis=1)
    core = thickness(local, min_thickness)[:, None, None] * ring[None]
    cloud = np.concatenate((local, core), axis=1)
    angles = np.linspace(-np.pi, np.pi, SPLINE_ANGLES, endpoint=False)
    rho = np.empty((n_sections, SPLINE_ANGLES))
    # Blocks of sections: the (sections, m, m) pair arrays stay in the cache.
    for lo in range(0, n_sections, _HULL_BLOCK):
        block = cloud[lo : lo + _HULL_BLOCK]
        rho[lo : lo + _HULL_BLOCK] = _hull_radius(block, _hull_vertices(block), angles)
    half_width = smoothing_half_width(n_sections)
    rho = upper_envelope(rho, half_width)
    loops = rho[..., None] * np.stack((np.cos(angles), np.sin(angles)), axis=1)
    counts = np.full(n_sections, SPLINE_ANGLES, dtype=np.intp)
    sections = SplineSections.from_loops(loops, counts)
    _check_star_shaped(sections)
    index = np.broadcast_to(np.arange(n_sections)[:, None], local.shape[:2])
    dist = np.linalg.norm(local, axis=2)
    rho_pts = sections.radius_at(index, np.arctan2(local[..., 1], local[..., 0]))
    factor = np.maximum((dist / rho_pts).max(axis=1), 1.0)
    return sections.scaled(upper_envelope(factor, half_width))


def _hull_radius(
    cloud: FloatArray, vertex: npt.NDArray[np.bool_], angles: FloatArray
) -> FloatArray:
    """Distance from the origin to each set's hull boundary along ``angles``.

    Parameters
    ----------
    cloud : array, shape (n_sets, m, 2)
        Points whose hull contains the origin strictly.
    vertex : array of bool, shape (n_sets, m)
        Hull vertices (:func:`_hull_vertices`).
    angles : array, shape (n_angles,)
        Ray angles, [rad], in [-pi, pi).

    Returns
    -------
    array, shape (n_sets, n_angles)
    """
    n_sets, m, _ = cloud.shape
    polar = np.arctan2(cloud[..., 1], cloud[..., 0])
    order = np.argsort(np.where(vertex, polar, np.inf), axis=1)
    n_vertices = vertex.sum(axis=1)
    hull = np.take_along_axis(cloud, order[:, :, None], axis=1)  # vertices first
    hull_angle = np.take_along_axis(polar, order, axis=1)
    # Edge k runs from vertex k to vertex k + 1 (cyclically); a ray crosses the
    # edge whose start angle is the last one not above the ray's angle.
    key = np.where(np.arange(m)[None, :] < n_vertices[:, None], hull_angle, np.inf)
    edge = (key[:, None, :] <= angles[None, :, None]).sum(axis=2) - 1
    edge = np.where(edge < 0, n_vertices[:, None] - 1, edge)
    row = np.arange(n_sets)[:, None]
    a = hull[row, edge]
    ab = hull[row, (edge + 1) % n_vertices[:, None]] - a
    cos, sin = np.cos(angles), np.sin(angles)
    # t (cos, sin) = a + s (b - a)  =>  t = (a x ab) / (d x ab).
    return np.asarray(
        (a[..., 0] * ab[..., 1] - a[..., 1] * ab[..., 0])
        / (cos * ab[..., 1] - sin * ab[..., 0]),
        dtype=np.float64,
    )


def _hull_vertices(cloud: FloatArray) -> npt.NDArray[np.bool_]:
    """Mark the convex-hull vertices of small planar point sets, (n_sets, m) bool.

    A point is a vertex when the directions to all other points leave an angular
    gap wider than pi. Of coincident points only the first can be a vertex.
    Points well inside the quadrilateral of a set's extreme points cannot be, so
    only the others are tested.
    """
    n_sets, m, _ = cloud.shape
    x, y = cloud[..., 0], cloud[..., 1]
    scale = np.abs(cloud).max(axis=(1, 2))
    sets, point = np.nonzero(~_well_inside_extremes(x, y, scale))
    dx = x[sets] - x[sets, point][:, None]  # (candidates, to)
    dy = y[sets] - y[sets, point][:, None]
    tol = np.broadcast_to(1e-12 * scale[sets][:, None], dx.shape)
    # hypot(dx, dy) <= tol, evaluated only where it can hold (a few pairs).
    near = (np.abs(dx) <= tol) & (np.abs(dy) <= tol)
    same = np.zeros(dx.shape, dtype=bool)
    same[near] = np.hypot(dx[near], dy[near]) <= tol[near]
    angles = np.sort(np.where(same, np.nan, np.arctan2(dy, dx)), axis=1)  # NaN last
    valid = (~same).sum(axis=1)
    first = angles[:, 0]
    last = np.take_along_axis(angles, (valid - 1)[:, None], axis=1)[:, 0]
    gaps = np.diff(angles, axis=1)
    inner = np.where(np.isnan(gaps), -np.inf, gaps).max(axis=1)
    wrap = first + 2.0 * np.pi - last
    vertex = np.maximum(inner, wrap) > np.pi + 1e-9
    earlier_twin = (same & (np.arange(m) < point[:, None])).any(axis=1)
    out = np.zeros((n_sets, m), dtype=bool)
    out[sets, point] = vertex & ~earlier_twin
    return out


def _well_inside_extremes(
    x: FloatArray, y: FloatArray, scale: FloatArray
) -> npt.NDArray[np.bool_]:
    """Points well inside each set's polygon of its extreme points, (n, m) bool.

    The polygon joins the points farthest along eight directions 45 degrees
    apart, counter-clockwise (a hull vertex counted twice adds an empty edge);
    "well inside" is farther than :data:`_INTERIOR` times the set's scale from
    every edge.
    """
    plus, minus = x + y, x - y
    corners = np.stack(
        (
            x.argmin(axis=1),  # 180 degrees
            plus.argmin(axis=1),  # 225
            y.argmin(axis=1),  # 270
            minus.argmax(axis=1),  # 315
            x.argmax(axis=1),  # 0
            plus.argmax(axis=1),  # 45
            y.argmax(axis=1),  # 90
            minus.argmin(axis=1),  # 135
        ),
        axis=1,
    )
    qx = np.take_along_axis(x, corners, axis=1)
    qy = np.take_along_axis(y, corners, axis=1)
    ex, ey = np.roll(qx, -1, axis=1) - qx, np.roll(qy, -1, axis=1) - qy
    length = np.hypot(ex, ey)
    # Signed distance from each edge's line (times its length), positive inside.
    cross = ex[:, :, None] * (y[:, None, :] - qy[:, :, None])
    cross -= ey[:, :, None] * (x[:, None, :] - qx[:, :, None])
    ok = cross > (_INTERIOR * scale[:, None] * length)[:, :, None]
    ok |= (length == 0.0)[:, :, None]  # a corner counted twice
    polygon = (length > 0.0).sum(axis=1) >= 3
    return np.asarray(ok.all(axis=1) & polygon[:, None])


def _check_star_shaped(sections: SplineSections) -> None:
    """Raise unless every loop's polar angle rises through its tabulated knots."""
    table = sections.knot_angles
    n_knots = sections.n_pieces * KNOTS_PER_PIECE
    used = np.arange(table.shape[1] - 1)[None, :] < n_knots[:, None]
    bad = used & (np.diff(table, axis=1) <= 0.0)
    if bad.any():
        i = int(np.argwhere(bad)[0, 0])
        raise TLGCError(
            f"the spline cross-section {i} is not star-shaped about the directrix; "
            "use cross_section='ellipse' or 'circle' for these demonstrations"
        )
