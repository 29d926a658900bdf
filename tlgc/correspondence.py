"""Reproduce by the start's relation to the demonstrations (``correspondence="demos"``).

An extension beyond the paper, and :func:`tlgc.reproduce`'s default for a model
of the ``paper`` profile (:func:`default_correspondence`). Notation: ``X_j[i]``
is demonstration ``j``'s kept sample ``i`` (time-aligned with the directrix
sample ``c_i``, which is their mean), ``w`` the start's convex weights among the
demonstrations' starts (:mod:`tlgc.barycentric`: barycentric coordinates of the
start among their first samples). The reproduction blends the demonstrations'
``i``-th samples,

    D_i = c_i + f_i(w(i)) (sum_j w_j(i) X_j[i] - c_i),

so a demonstration's own start reproduces that demonstration, and every point
is a convex blend of the demonstrations at its index, drawn towards their mean
(it lies in their convex hull, the time-indexed demonstration space). Blending
their crossings of section ``i`` instead would keep every point on its section
plane, but a demonstration's crossing of plane ``i`` lies far from its own
``i``-th sample (phase, not tilt: 0.3-0.4 of the demos' spread on the paper's
sets), so the reproduction from a demonstration's start would not be that
demonstration. ``f_i`` in ``[0, 1]`` (:mod:`tlgc.blend_factors`) draws the
blends towards the directrix where the cylinder is not convex enough to hold
them; it is 1 on most samples and at every demonstration, except where the
demonstrations lie far apart along the skill.

Strategies move the weights from ``w`` to a target ``w_f`` along the skill,
``w(i) = w_f + (w - w_f) a_i``: ``"convergent"`` to the mean ``1/n`` (the blend
becomes the directrix), ``"divergent"`` to the start's nearest demonstration
``e_j*`` (its largest weight: towards that demonstration, the edge of the
demonstrated space), ``"adaptive"`` to ``(1 - eta_f)/n + eta_f e_j*``;
``"fixed"`` keeps ``w``. The schedule is eq. 10's ``exp(-gamma u_{i-1})`` (the
same ``gamma`` defaults as :func:`tlgc.polar.ratios`) rescaled to fall from 1
to 0 over the skill, ``a_i = (exp(-gamma u_{i-1}) - e) / (1 - e)`` with ``e``
its last value: the weights reach their target at the end exactly (a
convergent reproduction ends on the demonstrations' mean end).

Starts outside the shadow ``H_2`` of the demonstrations' start hull but inside
the first section (the section is larger than ``H_2``: it encloses the
demonstrations' crossings with a margin): with ``q = (1 - beta) p_H + beta g``
(:func:`tlgc.barycentric.start_weights`), the reproduction is
``(1 - beta) D(p_H) + beta G(g)``, ``G`` the paper's (polar) reproduction from
the boundary point ``g`` (ratio 1) with the same strategy and schedule. It is
continuous across the edge of ``H_2`` (``beta = 0``) and reaches the paper's
boundary path on the section's boundary (``beta = 1``). Where ``p_H`` itself
lies outside the section (``H_2`` sticks out of it), the anchor is where the
ray from the starts' centroid through ``p_H`` leaves the section
(:func:`tlgc.barycentric.start_weights`), so every start inside the section is
reproduced from where it is. A start outside both the section and ``H_2`` is
refused, or clamped (``outside="clamp"``) onto ``g`` (or onto ``p_H`` where
``H_2`` sticks out of the section). Such a mixed path, and the join from a
start at a depth the hull does not span, are not held inside the cylinder by
the blend factors: :func:`tlgc.approach.join_inside` draws them in where they
would leave (``mixed`` of :func:`demo_paths`, and the join's first samples),
with or without obstacles.
"""

from __future__ import annotations

from typing import Literal, TypeAlias

import numpy as np
import numpy.typing as npt

from tlgc import barycentric, blend_factors
from tlgc.approach import join_inside
from tlgc.blend_factors import Factors
from tlgc.cylinder import GeneralizedCylinder
from tlgc.exceptions import InvalidInput
from tlgc.polar import (
    Outside,
    Strategy,
    points_from_radii,
    points_from_ratios,
    ratios,
    schedule,
    start_coordinates,
)

__all__ = [
    "CORRESPONDENCES",
    "Correspondence",
    "default_correspondence",
    "demo_paths",
    "joined_paths",
    "shrink",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Correspondence: TypeAlias = Literal["demos", "polar"]
CORRESPONDENCES: tuple[Correspondence, ...] = ("demos", "polar")

# beta above 1 by less than this is round-off (the start is on the boundary).
_BETA_SLACK = 1e-9
# Path samples reproduced at once (about 50 MB a copy of them).
_BLOCK_POINTS = 1 << 21


def default_correspondence(model: GeneralizedCylinder) -> Correspondence:
    """Return the correspondence :func:`tlgc.reproduce` uses when given none.

    ``"demos"``; ``"polar"`` for a model of the ``reference`` profile (the
    authors' code has only the paper's).
    """
    return "polar" if model.profile == "reference" else "demos"


def shrink(model: GeneralizedCylinder) -> Factors:
    """Compute once what every reproduction of ``model`` shares (cached on it).

    The start hull (:func:`tlgc.barycentric.start_hull`) and the blend factors
    (:func:`tlgc.blend_factors.factors`), which are returned; a learner calls
    this so that the first reproduction does not pay for them.
    """
    barycentric.start_hull(model)
    return blend_factors.factors(model)


def joined_paths(
    model: GeneralizedCylinder,
    starts: FloatArray,
    strategy: Strategy,
    eta_f: float | None,
    gamma: float | None,
    outside: Outside,
    correspondence: Correspondence,
) -> tuple[FloatArray, FloatArray]:
    """Reproduce from starts (k, 3) within the start depths, no obstacles.

    Returns
    -------
    paths : array, shape (k, n_points, 3)
        By ``correspondence``, joined from their starts and held inside the
        cylinder (:func:`tlgc.approach.join_inside`).
    starts : array, shape (k, 3)
        Where they start (moved by ``outside="clamp"`` if they had to).

    Starts are reproduced :data:`_BLOCK_POINTS` path samples at a time (the
    containment's temporaries are several copies of the paths: 5000 paths of
    3000 samples once took 3.5 GB); each path is the same as alone, to
    round-off (the blend's matrix product may add in another order for
    another number of rows: a last bit).
    """
    rows = max(1, _BLOCK_POINTS // model.n_points)
    if len(starts) > rows:
        paths = np.empty((len(starts), model.n_points, 3))
        moved = np.empty((len(starts), 3))
        for lo in range(0, len(starts), rows):
            part = slice(lo, lo + rows)
            paths[part], moved[part] = joined_paths(
                model, starts[part], strategy, eta_f, gamma, outside, correspondence
            )
        return paths, moved
    if correspondence == "demos":
        paths, starts, mixed = demo_paths(
            model, starts, strategy, eta_f, gamma, outside
        )
        return join_inside(model, paths, starts, mixed), starts
    coords = start_coordinates(model, starts, outside)
    eta = ratios(model, coords.eta0, strategy, eta_f, gamma)
    paths = points_from_radii(model, coords.theta, eta, coords.rho)
    # The starts at their own depth, with their (clamped) projections.
    t0 = model.frames[0, :, 0]
    depth = (starts - model.directrix[0]) @ t0
    joined = coords.points + depth[:, None] * t0
    return join_inside(model, paths, joined), joined


def _flat_demos(model: GeneralizedCylinder) -> FloatArray:
    """Return the kept demonstrations as rows (n_demos, n_points * 3), cached."""
    cached = model._cache.get("flat_demos")
    if isinstance(cached, np.ndarray):
        return cached
    flat = np.ascontiguousarray(model.trimmed_demos.reshape(model.n_demos, -1))
    flat.setflags(write=False)
    model._cache["flat_demos"] = flat
    return flat


def weight_schedule(
    model: GeneralizedCylinder,
    k: int,
    strategy: Strategy = "fixed",
    eta_f: float | FloatArray | None = None,
    gamma: float | FloatArray | None = None,
) -> tuple[FloatArray, FloatArray] | None:
    """Return ``(eta_f, a)`` of the module notes for ``k`` starts, or None (fixed).

    ``a`` has shape (k, n_points): 1 at the first two samples, 0 at the last
    (where eq. 10's factor decays at all; ``gamma = 0`` keeps it 1).
    """
    plan = schedule(model, k, strategy, eta_f, gamma)
    if plan is None:
        return None
    final, factor = plan
    end = factor[:, -1:]
    span = 1.0 - end
    moving = span[:, 0] > 0.0
    factor[moving] = (factor[moving] - end[moving]) / span[moving]
    return final, factor


def demo_paths(
    model: GeneralizedCylinder,
    starts: FloatArray,
    strategy: Strategy = "fixed",
    eta_f: float | None = None,
    gamma: float | None = None,
    outside: Outside = "raise",
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Reproduce from validated starts (k, 3) by the demonstrations (module notes).

    Returns
    -------
    paths : array, shape (k, n_points, 3)
        Before the join onto the start (:func:`tlgc.approach.join_start`).
    starts : array, shape (k, 3)
        The starts, moved onto the boundary where ``outside="clamp"`` did.
    mixed : array of bool, shape (k,)
        The starts beside the start hull's shadow: their paths blend with the
        paper's boundary path and may leave the cylinder anywhere, where
        :func:`tlgc.approach.join_inside` draws them in (as it does the join
        from a start at a depth the hull does not span there).

    Raises
    ------
    InvalidInput
        A start outside both the first section and the start hull's shadow with
        ``outside="raise"``; a model of the ``reference`` profile.
    """
    if model.profile != "paper":
        raise InvalidInput(
            "correspondence 'demos' needs a model of profile 'paper', got profile "
            f"{model.profile!r}; use correspondence='polar'"
        )
    n = model.n_demos
    frame0 = model.frames[0]
    local = (starts - model.directrix[0]) @ frame0
    hull = barycentric.start_hull(model)
    where = barycentric.start_weights(model, hull, local)
    beta = where.beta
    bad = beta > 1.0 + _BETA_SLACK
    if bad.any():
        if outside == "raise":
            i = int(np.argmax(bad))
            raise InvalidInput(
                f"start {starts[i].tolist()} must lie inside the first cross-section "
                "or the demonstrations' start hull; pass outside='clamp' to move it "
                "onto the nearer of their boundaries"
            )
        beta = np.where(np.isfinite(beta), np.minimum(beta, 1.0), 0.0)
        b = beta[bad, None]
        nearest = (1.0 - b) * where.nearest[bad] + b * where.boundary[bad]
        starts = starts.copy()
        starts[bad] = (
            model.directrix[0]
            + local[bad, :1] * frame0[:, 0]
            + nearest @ frame0[:, 1:].T
        )
    beta = np.minimum(beta, 1.0)
    plan = weight_schedule(model, len(starts), strategy, eta_f, gamma)
    paths = _blend(model, where.weights, plan, n)
    edge = np.flatnonzero(beta > 0.0)
    if len(edge):
        g = where.boundary[edge]
        theta = np.arctan2(g[:, 1], g[:, 0])
        if plan is None:
            eta = np.ones((len(edge), 1))
        else:
            final, factor = plan[0][edge], plan[1][edge]
            eta = final[:, None] + (1.0 - final)[:, None] * factor
        polar = points_from_ratios(
            model, theta, np.broadcast_to(eta, (len(edge), model.n_points))
        )
        b = beta[edge, None, None]
        # (1 - b) D + b G, in place (a batch's paths are tens of megabytes).
        polar *= b
        if len(edge) == len(paths):
            paths *= 1.0 - b
            paths += polar
        else:
            part = paths[edge]
            part *= 1.0 - b
            part += polar
            paths[edge] = part
    return paths, starts, beta > 0.0


def _blend(
    model: GeneralizedCylinder,
    weights: FloatArray,
    plan: tuple[FloatArray, FloatArray] | None,
    n: int,
) -> FloatArray:
    """``D`` (k, n_points, 3) of the module notes for start weights (k, n)."""
    demos = _flat_demos(model)
    k, size = len(weights), model.n_points
    shape = (k, size, 3)
    factors = shrink(model)
    active = _active_samples(model, factors)
    if plan is None:
        paths = (weights @ demos).reshape(shape)
        lam = blend_factors.concentration(weights)[:, None]
    else:
        final, a = plan
        nearest = np.eye(n)[np.argmax(weights, axis=1)]
        target = (1.0 - final)[:, None] / n + final[:, None] * nearest
        diff = weights - target
        # T X + a (w - T) X, in place; the mean's blend is the directrix.
        paths = (diff @ demos).reshape(shape)
        paths *= a[..., None]
        if final.any():
            paths += (target @ demos).reshape(shape)
        else:
            paths += model.directrix
        lam = _concentration_along(target, diff, a[:, active], n)
    if len(active):
        scale = np.power(lam, factors.pull[active]) * factors.squeeze[active]
        # The active samples come in a few runs: each a view, drawn in place.
        breaks = np.flatnonzero(np.diff(active) > 1) + 1
        for lo, hi in zip(np.r_[0, breaks], np.r_[breaks, len(active)], strict=True):
            run = slice(int(active[lo]), int(active[hi - 1]) + 1)
            part, c = paths[:, run], model.directrix[run]
            part -= c
            part *= scale[:, lo:hi, None]
            part += c
    return paths


def _concentration_along(
    target: FloatArray, diff: FloatArray, a: FloatArray, n: int
) -> FloatArray:
    """``lambda(T + a (w - T))`` (k, m) for schedule values ``a`` (k, m)."""
    if n < 2:
        return np.ones(a.shape)
    # |w(i)|^2 = |T|^2 + 2 a T.(w - T) + a^2 |w - T|^2.
    square = np.einsum("kj,kj->k", target, target)[:, None]
    square = square + a * (
        2.0 * np.einsum("kj,kj->k", target, diff)[:, None]
        + a * np.einsum("kj,kj->k", diff, diff)[:, None]
    )
    return np.asarray(
        np.clip((square - 1.0 / n) / (1.0 - 1.0 / n), 0.0, 1.0), dtype=np.float64
    )


def _active_samples(
    model: GeneralizedCylinder, factors: Factors
) -> npt.NDArray[np.intp]:
    """Return the samples (m,) where the blend factor can be below 1 (cached)."""
    cached = model._cache.get("active_samples")
    if isinstance(cached, np.ndarray):
        return cached
    out = np.flatnonzero((factors.pull > 0.0) | (factors.squeeze < 1.0))
    out.setflags(write=False)
    model._cache["active_samples"] = out
    return out
