"""Reproductions that avoid spherical obstacles unknown at learning time (paper §7.2).

Notation: an obstacle is a sphere ``(c_o, r_o)`` (:class:`tlgc.spheres.Sphere`);
with ``clearance`` every point of a reproduction must keep
``|p_i - c_o| >= r_o + clearance =: r'``. A reproduction with start angle
``theta`` runs along the rays ``x_i(eta) = c_i + eta (g_i - c_i)``,
``g_i = c_i + rho_i(theta) (cos theta n_i + sin theta b_i)`` the boundary point, so
a sphere blocks, at section ``i``, the open interval of ratios
``eta_-, eta_+ = (v.w -+ sqrt((v.w)^2 - |v|^2 (|w|^2 - r'^2))) / |v|^2`` with
``v = g_i - c_i`` and ``w = c_o - c_i`` (paper Fig. 18: the law of cosines in the
triangle ``c_o q c_i``, exact off the section plane too).

Method I (``avoidance="ratio"``, adaptive ratio, eq. 10): the sections where
some sphere blocks the ray form runs. For the first run that the path would hit,
the ratios left free at *every* section of the run form a corridor (for one
sphere: below the lowest ``eta_-`` or above the highest ``eta_+``; the paper takes
the section nearest ``c_o``, which is the same when the sections agree and which
this makes safe when they do not). The corridor side nearest the current ratio
is taken (the paper's "root nearest eta_0"); its edge is the critical ratio
``eta_c``, reached at ``u_c``, the arc length from the start to the section before
the run; ``eta_f`` lies beyond the edge by ``EPSILON`` of the way, so
``gamma_c = ln((eta_0 - eta_f)/(eta_c - eta_f)) / u_c``
``= ln((1 + EPSILON)/EPSILON) / u_c``.
One obstacle: the path is exactly the adaptive-ratio reproduction with
``(eta_f, gamma_c)``. Several: each later run the path would still hit starts a
new exponential from the ratio at the end of the previous run. A ray the
obstacles block entirely, or a run too close to where the ratio may change,
raises :class:`~tlgc.exceptions.NoFeasibleReproduction`.

Method II (``avoidance="deform"``): each sphere the path enters becomes one LTE
positional constraint (:func:`tlgc.generalize.deform_model`, no landmark moves so
``s = 1`` and the sections keep their size): the directrix sample where the path
goes deepest, pushed across the path away from the centre until the path clears
``r'`` (a secant step allows for the frames turning with the bump). The samples
within three mean steps of either end, and the trimmed ones, stay put, so the
start and the goal do not move. Repeated until the path is clear.

With ``correspondence="demos"`` (:mod:`tlgc.correspondence`) both methods start
from the demonstrations' blend ``D_i``: Method I runs along the rays
``x_i(eta) = o_i + eta rho_i(theta_i) u_i``, with ``o_i = c_i + a_i t_i`` (the
blend's own depth ``a_i`` off plane ``i``) and ``theta_i``, ``u_i`` the angle and
unit direction of its offset in the plane, so that ``eta_i = |offset| / rho_i``
gives ``D_i`` back wherever no obstacle is hit (off plane ``i``, a ratio up to 1
on that ray need not be inside the cylinder: the path is then drawn in where it
would leave, :func:`tlgc.containment.keep_inside`); Method II deforms the
demonstrations with the cylinder (``with_demos=True``) and blends them again.
Either way the path then joins its start (:mod:`tlgc.approach`).

Every returned point is checked; a start or a last section inside an obstacle is
refused. Only the samples are checked, not the chords between them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal, TypeAlias

import numpy as np
import numpy.typing as npt

from tlgc import frames
from tlgc.approach import check_depths, join_start
from tlgc.containment import keep_inside
from tlgc.correspondence import Correspondence, joined_paths
from tlgc.cylinder import GeneralizedCylinder
from tlgc.exceptions import NoFeasibleReproduction
from tlgc.generalize import deform_model, untrimmed_directrix
from tlgc.polar import (
    Outside,
    Strategy,
    section_offsets,
)
from tlgc.spheres import Sphere, as_spheres, bounding_sphere

__all__ = [
    "AVOIDANCE",
    "EPSILON",
    "Avoidance",
    "Sphere",
    "as_spheres",
    "avoid",
    "bounding_sphere",
    "check_clear",
]

FloatArray = npt.NDArray[np.float64]
Avoidance: TypeAlias = Literal["ratio", "deform"]
AVOIDANCE: tuple[Avoidance, ...] = ("ratio", "deform")

#: Method I: ``eta_f`` lies beyond the corridor's edge by this fraction of the way
#: (the paper's footnote 10: the critical ratio within 2-5 % of ``eta_f``).
EPSILON = 0.03


# Relative slack of the clearance tests (round-off only).
_SLACK = 1e-9


# Method II: deformations tried, and how far past r' a constrained point is put.
_DEFORM_ROUNDS = 12


_DEFORM_MARGIN = 1e-3


def _check_ends(
    model: GeneralizedCylinder,
    starts: FloatArray,
    centres: FloatArray,
    reach: FloatArray,
) -> None:
    gap = np.linalg.norm(starts[:, None] - centres[None], axis=2) - reach
    if (gap < 0.0).any():
        k, j = np.argwhere(gap < 0.0)[0]
        raise NoFeasibleReproduction(
            f"obstacles[{j}] swallows the start {starts[k].tolist()}: it lies "
            f"{-gap[k, j]:.4g} m inside radius + clearance {reach[j]:.4g} m"
        )
    last = model.n_points - 1
    if (np.linalg.norm(model.directrix[last] - centres, axis=1) >= reach).all():
        return  # the directrix's end is part of the last section, and it is clear
    theta = np.linspace(0.0, 2.0 * np.pi, 64, endpoint=False)
    rho = model.sections.radius_at(np.full(64, last, dtype=np.intp), theta)
    rim = model.directrix[last] + section_offsets(model.frames[last], theta, rho)
    ring = np.vstack((model.directrix[last], rim))
    inside = (np.linalg.norm(ring[:, None] - centres[None], axis=2) < reach).all(0)
    if inside.any():
        j = int(np.argmax(inside))
        raise NoFeasibleReproduction(
            f"obstacles[{j}] swallows the end of the skill: the whole last "
            f"cross-section (at {model.directrix[last].tolist()}) lies within its "
            f"radius + clearance {reach[j]:.4g} m"
        )


def _blocked(
    rays: FloatArray, centres_rel: FloatArray, far: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Blocked ratio intervals (lo, hi), shape (n_obstacles, n); empty: lo = hi = 2.

    ``rays`` (3, n) holds ``v = g_i - c_i`` and ``centres_rel`` (3, n_obstacles, n)
    ``w = c_o - c_i``, one coordinate per row (the dot products are summed in
    the order of a sum over a trailing axis); ``far`` (n_obstacles, n) is
    ``|w|^2 - r'^2``.
    """
    x, y, z = rays
    vv = x * x + y * y + z * z
    vw = x * centres_rel[0] + y * centres_rel[1] + z * centres_rel[2]
    disc = vw**2 - vv * far
    root = np.sqrt(np.maximum(disc, 0.0))
    lo, hi = (vw - root) / vv, (vw + root) / vv
    empty = (disc <= 0.0) | (hi <= 0.0) | (lo >= 1.0)
    return np.where(empty, 2.0, lo), np.where(empty, 2.0, hi)


def _corridors(lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Free sub-intervals of [0, 1] outside the union of (lo, hi); shape (m, 2)."""
    order = np.argsort(lo)
    gaps = np.empty((len(lo) + 1, 2))
    gaps[0, 0], gaps[-1, 1] = 0.0, 1.0
    np.maximum.accumulate(hi[order], out=gaps[1:, 0])
    gaps[:-1, 1] = lo[order]
    np.minimum(np.maximum(gaps, 0.0, out=gaps), 1.0, out=gaps)
    return gaps[gaps[:, 1] - gaps[:, 0] > _SLACK]


def _avoid_one(
    u: FloatArray, eta: FloatArray, lo: FloatArray, hi: FloatArray
) -> FloatArray:
    """Return Method I's ratios (n,) for one start: clear of every blocked interval."""
    eta = eta.copy()
    blocked = (lo < 2.0).any(axis=0)
    padded = np.zeros(lo.shape[1] + 2, dtype=np.bool_)
    padded[1:-1] = blocked
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    s = 0
    for r0, r1 in zip(edges[0::2], edges[1::2] - 1, strict=True):
        run = slice(r0, r1 + 1)
        if not ((lo[:, run] < eta[run]) & (eta[run] < hi[:, run])).any():
            s = r1
            continue
        hit = sorted({int(j) for j in np.flatnonzero((lo[:, run] < 2.0).any(axis=1))})
        gaps = _corridors(lo[:, run].ravel(), hi[:, run].ravel())
        where = f"sections {r0}..{r1} (u = {u[r0]:.4g}..{u[r1]:.4g} m)"
        if len(gaps) == 0:
            full = np.flatnonzero(((lo[:, run] <= 0.0) & (hi[:, run] >= 1.0)).any(0))
            what = (
                f"fill the cross-section along this start's ray at section "
                f"{r0 + int(full[0])} (u = {u[r0 + int(full[0])]:.4g} m)"
                if len(full)
                else f"leave no ratio free along this start's ray over {where}"
            )
            raise NoFeasibleReproduction(
                f"obstacles {hit} {what}: no reproduction at this start angle "
                "passes them; start at another angle or use avoidance='deform'"
            )
        eta_s = eta[s]
        dist = np.maximum(gaps[:, 0] - eta_s, 0.0) + np.maximum(eta_s - gaps[:, 1], 0.0)
        a, b = gaps[int(np.argmin(dist))]
        if a <= eta_s <= b:
            eta[s + 1 :] = eta_s
        else:
            edge = b if eta_s > b else a
            eta_f = min(max(edge + EPSILON * (edge - eta_s), a), b)
            u_c = u[r0 - 1] - u[s] if r0 >= 1 else 0.0
            if u_c <= 0.0 or eta_f == edge:
                raise NoFeasibleReproduction(
                    f"obstacles {hit} block this start's ray at {where}, too close "
                    f"to section {s} where its ratio can start to change; start "
                    "elsewhere or use avoidance='deform'"
                )
            gamma = np.log((eta_s - eta_f) / (edge - eta_f)) / u_c
            eta[s + 1 :] = eta_f + (eta_s - eta_f) * np.exp(-gamma * (u[s:-1] - u[s]))
        s = r1
    return eta


def _distances(points: FloatArray, centres: FloatArray) -> FloatArray:
    """``|p - c_o|`` of points (..., 3) from each centre, shape (n_obstacles, ...)."""
    # One coordinate at a time: a trailing axis of 3 makes numpy's loops short.
    shape = (-1,) + (1,) * (points.ndim - 1)
    d2 = sum((points[..., j] - centres[:, j].reshape(shape)) ** 2 for j in range(3))
    return np.asarray(np.sqrt(d2), dtype=np.float64)


def _clearances(path: FloatArray, centres: FloatArray, reach: FloatArray) -> FloatArray:
    """``|p_i - c_o| - r'`` for each obstacle and point, shape (n_obstacles, n)."""
    return _distances(path, centres) - reach[:, None]


def _clearances_batch(
    paths: FloatArray, centres: FloatArray, reach: FloatArray
) -> FloatArray:
    """Smallest ``|p - c_o| - r'`` of each path (k, n, 3) over its points, (k, n)."""
    dist = _distances(paths, centres).min(axis=2) - reach[:, None]
    return np.asarray(dist.T, dtype=np.float64)


def check_clear(path: FloatArray, spheres: Sequence[Sphere], clearance: float) -> None:
    """Raise :class:`NoFeasibleReproduction` if a point of ``path`` (..., 3) is near.

    The test allows round-off: ``|p - c_o| >= (r_o + clearance)(1 - 1e-9)``.
    """
    centres = np.array([sp.center for sp in spheres])
    reach = np.array([sp.radius for sp in spheres]) + clearance
    gap = _clearances(path.reshape(-1, 3), centres, reach)
    bad = gap < -_SLACK * reach[:, None]
    if bad.any():
        j, i = np.argwhere(bad)[0]
        raise NoFeasibleReproduction(
            f"the reproduction passes {-gap[j, i]:.4g} m inside obstacles[{j}] "
            f"(radius + clearance {reach[j]:.4g} m) at point {i % path.shape[-2]}"
        )


def avoid(
    model: GeneralizedCylinder,
    starts: FloatArray,
    spheres: Sequence[Sphere],
    *,
    avoidance: Avoidance = "ratio",
    clearance: float = 0.0,
    strategy: Strategy = "fixed",
    eta_f: float | None = None,
    gamma: float | None = None,
    outside: Outside = "raise",
    correspondence: Correspondence = "polar",
) -> FloatArray:
    """Reproduce from validated starts (k, 3) clear of the obstacles (module notes).

    Returns
    -------
    array, shape (k, n_points, 3)

    Raises
    ------
    NoFeasibleReproduction
        An obstacle swallows a start or the last section, blocks a start's ray
        entirely, or cannot be avoided.
    """
    centres = np.array([sp.center for sp in spheres])
    reach = np.array([sp.radius for sp in spheres]) + clearance
    starts = check_depths(model, starts, outside)

    def unobstructed(
        current: GeneralizedCylinder, at: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        return joined_paths(
            current, at, strategy, eta_f, gamma, outside, correspondence
        )

    out, starts = unobstructed(model, starts)
    _check_ends(model, starts, centres, reach)
    hit = np.flatnonzero((_clearances_batch(out, centres, reach) < 0).any(1))
    if avoidance == "deform":
        for j in hit:
            out[j] = _deform_one(
                model, starts[j], centres, reach, unobstructed, correspondence
            )
    elif len(hit):
        origins, rays, eta = _rays(model, out[hit])
        for row, k in enumerate(hit):
            rel = centres.T[:, :, None] - origins[row].T[:, None, :]
            far = sum(w * w for w in rel) - reach[:, None] ** 2
            lo, hi = _blocked(rays[row].T, rel, far)
            new = _avoid_one(model.arc_length, eta[row], lo, hi)
            out[k] = origins[row] + new[:, None] * rays[row]
        if correspondence == "demos":
            # Off its section's plane a ratio up to 1 along the ray need not be
            # inside (the planes tilt): drawn in where the new ratios leave.
            keep_inside(model, out, rows=hit)
    out = join_start(model, out, starts)
    check_clear(out, spheres, clearance)
    return out


def _rays(
    model: GeneralizedCylinder, paths: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return Method I's origins, rays (k, n, 3) and ratios (k, n) through paths.

    ``path = origin + eta * ray`` at every sample (see the module notes).
    """
    local = np.einsum("kij,ijl->kil", paths - model.directrix, model.frames)
    theta = np.arctan2(local[..., 2], local[..., 1])
    r = np.hypot(local[..., 1], local[..., 2])
    index = np.broadcast_to(np.arange(model.n_points), theta.shape)
    rho = model.sections.radius_at(index, theta)
    normal, binormal = model.frames[:, :, 1], model.frames[:, :, 2]
    rays = rho[..., None] * (
        np.cos(theta)[..., None] * normal + np.sin(theta)[..., None] * binormal
    )
    origins = model.directrix + local[..., :1] * model.frames[:, :, 0]
    return origins, rays, r / rho


def _deform_one(
    model: GeneralizedCylinder,
    start: FloatArray,
    centres: FloatArray,
    reach: FloatArray,
    path_of: Callable[[GeneralizedCylinder, FloatArray], tuple[FloatArray, FloatArray]],
    correspondence: Correspondence,
) -> FloatArray:
    """Return Method II's path for one start: deformed by LTE until it is clear."""
    full, head, _ = untrimmed_directrix(model)
    k = model.n_points
    # The untrimmed samples, and the kept ones within a few mean steps of either
    # end (the span of an end tangent, see tlgc.frames.tangents), stay put: the
    # first and last frames, hence the start and the goal, do not move.
    u = frames.arc_length(full)
    # Within round-off of three steps is within them (an evenly sampled skill
    # once pinned one more sample or not with the last bits of u).
    reach_u = 3.0 * u[-1] / (len(full) - 1) * (1.0 + _SLACK)
    pinned = np.flatnonzero((u <= u[head] + reach_u) | (u >= u[head + k - 1] - reach_u))
    pinned = np.union1d(pinned, np.r_[: head + 2, head + k - 2 : len(full)])
    ends = (pinned >= head) & (pinned < head + k)
    free = np.ones(k, dtype=bool)
    free[pinned[ends] - head] = False
    current = model
    target = reach * (1.0 + _DEFORM_MARGIN)
    anchor = np.zeros(len(centres), dtype=np.intp)
    away = np.zeros((len(centres), 3))
    amount = np.zeros(len(centres))
    step = np.zeros(len(centres))
    depth = np.zeros(len(centres))
    for _ in range(_DEFORM_ROUNDS):
        path = path_of(current, start[None])[0][0]
        gap = _clearances(path, centres, reach)
        bad = gap < 0.0
        if not bad.any():
            return path
        if bad[:, ~free].any():
            raise NoFeasibleReproduction(
                "avoidance='deform': an obstacle covers the start or the end of this "
                "reproduction, which the deformation keeps in place; try "
                "avoidance='ratio' or another start"
            )
        for o in np.flatnonzero(bad.any(axis=1)):
            i = int(np.argmin(gap[o]))
            if amount[o] == 0.0:
                # The sphere's constraint: the sample where the path goes deepest,
                # pushed across the path, away from the centre.
                anchor[o] = i
                away[o] = _push_direction(current, path, centres[o], anchor[o])
            t = current.frames[i, :, 0]
            e = away[o] - np.dot(away[o], t) * t
            e /= np.linalg.norm(e)
            w = path[i] - centres[o]
            we = float(np.dot(w, e))
            need = -we + np.sqrt(max(we**2 - float(w @ w) + target[o] ** 2, 0.0))
            # The frames turn with the bump, so a push moves the path by less than
            # itself: divide by the gain seen in the previous round (secant step).
            gain = (gap[o, i] - depth[o]) / step[o] if step[o] > 0.0 else 1.0
            step[o] = need / min(max(gain, 0.25), 1.0)
            depth[o] = gap[o, i]
            amount[o] += step[o]
        used = amount > 0.0
        index, where = np.unique(anchor[used], return_inverse=True)
        shift = np.zeros((len(index), 3))
        np.add.at(shift, where, amount[used, None] * away[used])
        current = deform_model(
            model,
            np.concatenate((pinned, head + index)),
            np.vstack((full[pinned], model.directrix[index] + shift)),
            with_demos=correspondence == "demos",
        )
    raise NoFeasibleReproduction(
        f"avoidance='deform' found no deformation clear of the obstacles within "
        f"{_DEFORM_ROUNDS} rounds; try avoidance='ratio' or another start"
    )


def _push_direction(
    model: GeneralizedCylinder, path: FloatArray, centre: FloatArray, i: int
) -> FloatArray:
    """Return the unit direction away from ``centre``, across the path at ``i``."""
    t = model.frames[i, :, 0]
    for v in (path[i] - centre, model.directrix[i] - centre):
        v = v - np.dot(v, t) * t
        if np.linalg.norm(v) > 1e-9 * max(float(np.abs(centre).max()), 1.0):
            return np.asarray(v / np.linalg.norm(v), dtype=np.float64)
    return np.asarray(model.frames[i, :, 1], dtype=np.float64)
