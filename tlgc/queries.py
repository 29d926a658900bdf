"""Questions about the volume a cylinder encloses: membership, starts, its surface.

The cylinder is the union of its cross-sections swept along the directrix. A
point ``x`` lies on a plane of the sweep between sections ``i`` and ``i + 1`` when
its signed distances ``f_i = t_i . (x - c_i)`` and ``f_{i+1}`` differ in sign
(either way round: where the sections fold over each other, inside a tight
bend, the sweep passes backwards). It is inside when, for some such ``i``, it is
within the section interpolated linearly there: with ``s = f_i / (f_i - f_{i+1})``
its local coordinates ``(1 - s) x_i + s x_{i+1}`` lie within
``(1 - s) rho_i + s rho_{i+1}`` along their angle. A point on a section's plane is
judged against that section exactly. The lead-in and the lead-out
(:attr:`GeneralizedCylinder.lead`) are the first and the last section swept
straight along their tangents: a point at most ``lead[0]`` behind the first
plane is inside when its local coordinates in the first frame lie within the
first section (the same at the end).
"""

from __future__ import annotations

from typing import overload

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from tlgc import _checks
from tlgc._inputs import RNGLike, as_generator, as_point_batch
from tlgc._section_planes import SLACK, round_off
from tlgc.cross_sections import boundary_points
from tlgc.cylinder import GeneralizedCylinder
from tlgc.exceptions import InvalidInput
from tlgc.poses import PoseInside, tube_of, within_spread
from tlgc.quaternions import as_quaternions

FloatArray = npt.NDArray[np.float64]

# contains_near: sections moved per step of its walk, and pairs tried around it.
_JUMP = 256
_WALKS = 16
_NEAR = 8
# Points judged exactly at once: each point near the directrix lies in the
# reach of hundreds of section pairs, whose candidates are gathered together.
_BLOCK = 4096


@overload
def contains(
    model: GeneralizedCylinder,
    points: npt.ArrayLike,
    *,
    orientations: None = None,
    index: npt.ArrayLike | None = None,
) -> npt.NDArray[np.bool_]: ...


@overload
def contains(
    model: GeneralizedCylinder,
    points: npt.ArrayLike,
    *,
    orientations: npt.ArrayLike,
    index: npt.ArrayLike | None = None,
) -> PoseInside: ...


def contains(
    model: GeneralizedCylinder,
    points: npt.ArrayLike,
    *,
    orientations: npt.ArrayLike | None = None,
    index: npt.ArrayLike | None = None,
) -> npt.NDArray[np.bool_] | PoseInside:
    """Return whether each point (or pose) lies inside the demonstrated space.

    Parameters
    ----------
    model : GeneralizedCylinder
    points : array-like, shape (..., 3)
        Points, [m]: one ``(3,)``, rows ``(n, 3)`` or any leading batch axes.
    orientations : array-like, shape (..., 4) or (..., 3, 3), optional
        The tool's orientation at each point (unit quaternions, scalar-last
        ``x, y, z, w``, or rotation matrices), for a skill with orientations:
        each is judged against the cone of its directrix sample
        (:mod:`tlgc.orientation`).
    index : array-like of int, shape (...), optional
        That directrix sample for each pose: sample ``i`` of a reproduction (or
        of an aligned demonstration) belongs to ``i``. Default the sample
        nearest the point, a purely geometric test that is stricter where the
        tool turns fast along the skill (a demonstration lags or leads the mean
        in phase, so its sample ``i`` lies near another sample than ``i``).

    Returns
    -------
    array of bool, shape (...), or PoseInside
        One per point (a numpy bool for one point); with ``orientations``, a
        :class:`~tlgc.poses.PoseInside` of two such arrays (``.position``,
        ``.orientation``).

    Notes
    -----
    Linear in the points where they lie near the cylinder: a walk from each
    point's nearest directrix sample (:func:`contains_near`) settles the points
    its section pairs hold; only the others try every section pair within
    reach, a block at a time (memory bounded for millions of points).
    """
    _check_star_shaped_model(model, "contains")
    pts, lead = as_point_batch(points, "points")
    inside = _contains_rows(model, pts)
    if orientations is None:
        return inside.reshape(lead) if lead else inside[0]
    tube_of(model, "contains(orientations=...)")
    turns = as_quaternions(orientations, "orientations")
    if turns.shape[:-1] != lead:
        raise InvalidInput(
            f"orientations must have one orientation per point (leading shape "
            f"{lead}), got leading shape {turns.shape[:-1]}"
        )
    if index is None:
        which = _nearest_samples(model, pts)
    else:
        which = _sample_indices(index, lead, model.n_points)
    turned = within_spread(model, turns.reshape(-1, 4), which)
    if not lead:
        return PoseInside(inside[0], turned[0])
    return PoseInside(inside.reshape(lead), turned.reshape(lead))


def _sample_indices(
    index: npt.ArrayLike, lead: tuple[int, ...], n_points: int
) -> npt.NDArray[np.intp]:
    arr = np.asarray(index)
    if arr.dtype.kind not in "iu" or np.broadcast_shapes(arr.shape, lead) != lead:
        raise InvalidInput(
            f"index must be integers broadcastable to the points' leading shape "
            f"{lead}, got {arr.dtype} of shape {arr.shape}"
        )
    if arr.size and (arr.min() < 0 or arr.max() >= n_points):
        raise InvalidInput(
            f"index must lie in [0, {n_points}), got [{arr.min()}, {arr.max()}]"
        )
    return np.broadcast_to(arr, lead).reshape(-1).astype(np.intp)


def _contains_rows(
    model: GeneralizedCylinder, pts: FloatArray
) -> npt.NDArray[np.bool_]:
    """:func:`contains` for validated points (n, 3).

    :func:`contains_near` from each point's nearest directrix sample settles
    the points it holds (a sufficient condition, linear in ``n``); the others
    are judged exactly, :data:`_BLOCK` at a time.
    """
    if len(pts) == 0:
        return np.zeros(0, dtype=bool)
    inside = contains_near(model, pts, _nearest_samples(model, pts))
    rest = np.flatnonzero(~inside)
    for lo in range(0, len(rest), _BLOCK):
        rows = rest[lo : lo + _BLOCK]
        inside[rows] = _contains_exact(model, pts[rows])
    return inside


def _nearest_samples(
    model: GeneralizedCylinder, pts: FloatArray
) -> npt.NDArray[np.intp]:
    """Return the directrix sample (n,) nearest each point (n, 3) (tree cached)."""
    tree = model._cache.get("directrix_tree")
    if not isinstance(tree, cKDTree):
        tree = model._cache["directrix_tree"] = cKDTree(model.directrix)
    return np.asarray(tree.query(pts)[1], dtype=np.intp)


def _contains_exact(
    model: GeneralizedCylinder, pts: FloatArray
) -> npt.NDArray[np.bool_]:
    """:func:`contains` of points (n, 3), every section pair in reach tried."""
    n_sec = model.sections.n_sections
    c = model.directrix[:n_sec]
    # Section pair (i, i + 1) can hold only points within its larger radius plus
    # the step between them of c_i: one ball query per section pair.
    rho_max = model.sections.max_radius()
    steps = np.linalg.norm(np.diff(c, axis=0), axis=1)
    reach = np.maximum(rho_max[:-1], rho_max[1:]) + steps
    reach *= 1.0 + SLACK
    found = cKDTree(pts).query_ball_point(c[:-1], r=reach)
    counts = np.array([len(hits) for hits in found], dtype=np.intp)
    inside = _in_leads(model, pts)
    if counts.sum() == 0:
        return inside
    i = np.repeat(np.arange(len(found)), counts)
    owner = np.concatenate([np.asarray(hits, dtype=np.intp) for hits in found])
    tol = round_off(model)
    inside[owner[_pairs_hold(model, pts[owner], i, tol)]] = True
    return inside


def _pairs_hold(
    model: GeneralizedCylinder, x: FloatArray, i: npt.NDArray[np.intp], tol: float
) -> npt.NDArray[np.bool_]:
    """Whether section pair ``(i, i + 1)`` (m,) holds each point (m, 3).

    The test of the module notes; ``tol``: distance within which a point is on
    a plane, [m].
    """
    c, frames = model.directrix, model.frames
    f0 = np.einsum("ij,ij->i", x - c[i], frames[i, :, 0])
    f1 = np.einsum("ij,ij->i", x - c[i + 1], frames[i + 1, :, 0])
    f0 = np.where(np.abs(f0) <= tol, 0.0, f0)
    f1 = np.where(np.abs(f1) <= tol, 0.0, f1)
    hold = np.zeros(len(x), dtype=bool)
    between = np.flatnonzero(f0 * f1 <= 0.0)
    i, x, f0, f1 = i[between], x[between], f0[between], f1[between]
    denom = f0 - f1
    s = np.divide(f0, denom, out=np.zeros_like(f0), where=denom != 0)
    local0 = np.einsum("ij,ijk->ik", x - c[i], frames[i, :, 1:3])
    local1 = np.einsum("ij,ijk->ik", x - c[i + 1], frames[i + 1, :, 1:3])
    local = (1.0 - s)[:, None] * local0 + s[:, None] * local1
    lx, ly = local[:, 0], local[:, 1]
    # Both planes' radii toward the point in one call (one ray solve for splines).
    ends = model.sections.radius_toward(np.stack((i, i + 1)), lx, ly)
    rho = (1.0 - s) * ends[0] + s * ends[1]
    hold[between] = np.hypot(lx, ly) <= rho * (1.0 + SLACK)
    return hold


def contains_near(
    model: GeneralizedCylinder, points: FloatArray, index: npt.NDArray[np.intp]
) -> npt.NDArray[np.bool_]:
    """Whether points (m, 3) lie inside, judged near section ``index`` (m,) only.

    The test of :func:`contains` (and the lead-in and lead-out), with only the
    section pairs ``j, j + 1`` near the point's own plane tried: from ``index``,
    ``j`` moves by the point's signed distance to plane ``j`` in local directrix
    steps (until it settles, at most :data:`_WALKS` times and :data:`_JUMP`
    sections at a time), then the pairs
    within :data:`_NEAR` of it are tested. A sufficient condition for
    :func:`contains` (never true where it is false), linear in ``m``, for points
    known to lie near the sections around ``index``.
    """
    n_sec = model.sections.n_sections
    c = model.directrix[:n_sec]
    t = model.frames[:n_sec, :, 0]
    steps = np.maximum(np.linalg.norm(np.diff(c, axis=0), axis=1), np.finfo(float).tiny)
    j = np.clip(index, 0, n_sec - 2)
    for _ in range(_WALKS):
        f = np.einsum("ij,ij->i", points - c[j], t[j])
        jump = np.clip(np.rint(f / steps[j]), -_JUMP, _JUMP).astype(np.intp)
        if not jump.any():
            break
        j = np.clip(j + jump, 0, n_sec - 2)
    index = j
    w = _NEAR
    inside = _in_leads(model, points)
    tol = round_off(model)
    todo = np.flatnonzero(~inside)
    # The walk's own pair first: it holds most points, the others few.
    for shift in sorted(range(-w, w + 1), key=abs):
        if len(todo) == 0:
            break
        i = index[todo] + shift
        ok = (i >= 0) & (i < n_sec - 1)
        rows = todo[ok]
        inside[rows[_pairs_hold(model, points[rows], i[ok], tol)]] = True
        todo = np.flatnonzero(~inside)
    return inside


def _in_leads(model: GeneralizedCylinder, pts: FloatArray) -> npt.NDArray[np.bool_]:
    """Whether each point (n, 3) lies in the lead-in or the lead-out prism."""
    inside = np.zeros(len(pts), dtype=bool)
    last = model.sections.n_sections - 1
    tol = round_off(model)
    for index, depth, sign in ((0, model.lead[0], -1.0), (last, model.lead[1], 1.0)):
        if depth <= 0.0:
            continue
        local = (pts - model.directrix[index]) @ model.frames[index]
        along = sign * local[:, 0]
        band = (along >= -tol) & (along <= depth * (1.0 + SLACK) + tol)
        if not band.any():
            continue
        x, y = local[band, 1], local[band, 2]
        rho = model.sections.radius_toward(np.full(len(x), index, dtype=np.intp), x, y)
        hit = np.hypot(x, y) <= rho * (1.0 + SLACK)
        inside[np.flatnonzero(band)[hit]] = True
    return inside


def _check_star_shaped_model(model: GeneralizedCylinder, name: str) -> None:
    # The authors' spline sections need not hold the directrix (ALGORITHM.md
    # §8.10), so the ray from it is ill-posed there and so is this question.
    if model.profile == "reference" and model.cross_section == "spline":
        raise InvalidInput(
            f"{name} needs sections that are star-shaped about the directrix; the "
            "reference profile's spline sections are not (use tlgc.reference."
            "random_starts for the authors' starts, or profile='paper')"
        )


def sample_starts(
    model: GeneralizedCylinder, n: int, rng: RNGLike | None = None
) -> FloatArray:
    """Draw start points uniformly over the area of the first cross-section.

    Rejection sampling in the disc that bounds the section: exact for any
    star-shaped section.

    Parameters
    ----------
    model : GeneralizedCylinder
    n : int
        Number of starts.
    rng : int, numpy.random.Generator or None, optional
        Source of randomness, as numpy's and scipy's ``rng=`` (SPEC 7): it
        becomes ``numpy.random.default_rng(rng)``. A Generator is drawn from
        (its state moves); an int ``>= 0`` (or a ``SeedSequence`` or
        ``BitGenerator``) seeds a new one, so the same seed gives the same
        starts; ``None`` (the default) seeds one from the operating system.
        numpy's global state is never used.

    Returns
    -------
    array, shape (n, 3)
        Points on the first section's plane, [m].
    """
    _check_star_shaped_model(model, "sample_starts")
    n = _checks.check_positive_int(n, "n", minimum=0)
    gen = as_generator(rng)
    bound = float(model.sections.max_radius()[0])
    accepted: list[FloatArray] = []
    have = 0
    while have < n:
        batch = max(2 * (n - have), 16)
        xy = gen.uniform(-bound, bound, size=(batch, 2))
        theta = np.arctan2(xy[:, 1], xy[:, 0])
        rho = model.sections.radius_at(np.zeros(batch, dtype=np.intp), theta)
        keep = xy[np.hypot(xy[:, 0], xy[:, 1]) < rho]
        accepted.append(keep)
        have += len(keep)
    xy = np.concatenate(accepted)[:n]
    frame = model.frames[0]
    return np.asarray(
        model.directrix[0] + xy[:, :1] * frame[:, 1] + xy[:, 1:] * frame[:, 2],
        dtype=np.float64,
    )


def surface_points(model: GeneralizedCylinder, n_around: int = 48) -> FloatArray:
    """Return the cylinder's boundary in world coordinates, as closed rings.

    Parameters
    ----------
    model : GeneralizedCylinder
    n_around : int
        Boundary samples per section, at equally spaced angles.

    Returns
    -------
    array, shape (n_sections, n_around + 1, 3)
        One ring per section (its first point repeated at the end), [m].
    """
    if not isinstance(n_around, int | np.integer) or n_around < 3:
        raise InvalidInput(f"n_around must be an int >= 3, got {n_around!r}")
    local = boundary_points(model.sections, int(n_around))
    local = np.concatenate((local, local[:, :1]), axis=1)
    n = model.sections.n_sections
    frames = model.frames[:n]
    return np.asarray(
        model.directrix[:n, None, :]
        + local[..., :1] * frames[:, None, :, 1]
        + local[..., 1:] * frames[:, None, :, 2],
        dtype=np.float64,
    )
