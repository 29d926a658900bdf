"""Reproduce a skill from a new start point (paper §4.2, eqs. 8-10).

Notation: the start ``p_0`` has local coordinates ``(r cos theta, r sin theta)``
in the first section's (n, b) plane. Its ratio is ``eta_0 = r / rho_0(theta)``
(eq. 8). Because the frames are transported without twist, the start's angle
``theta`` is kept along the whole skill and every point of the reproduction is

    p_i = c_i + eta_i rho_i(theta) (cos theta n_i + sin theta b_i)        (eq. 9)

with ``eta_i = eta_0`` (fixed ratio) or, for the adaptive ratio (eq. 10),
``eta_i = eta_f + (eta_0 - eta_f) exp(-gamma u_{i-1})`` for ``i >= 1`` where
``u`` is the arc length along the directrix in [m] (so ``eta_1 = eta_0``).

Two correspondences between the start and the skill (``correspondence``):
``"polar"`` is the paper's, above; ``"demos"`` (an extension, the default for the
``paper`` profile) keeps the start's relation to the demonstrations themselves:
its barycentric weights among their starts, carried along the skill
(:mod:`tlgc.correspondence`).

Start off the first section's plane (``paper`` profile): the reproduction starts
exactly there and joins the skill smoothly (:mod:`tlgc.approach`), within the
demonstrations' start depths (the cylinder's lead-in), drawn in where the join
would leave the cylinder (:func:`tlgc.approach.join_inside`). Start outside the
first section (or, for ``"demos"``, outside both it and the demonstrations'
start hull), or beyond the start depths: an error, unless ``outside="clamp"``
moves it onto the nearest boundary (``eta_0 = 1`` for ``"polar"``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from tlgc import _checks, reference
from tlgc._inputs import as_point_batch
from tlgc.approach import check_depths
from tlgc.corrections import (
    Correction,
    apply_corrections,
    apply_orientation_corrections,
    as_corrections,
)
from tlgc.correspondence import (
    CORRESPONDENCES,
    Correspondence,
    default_correspondence,
    joined_paths,
)
from tlgc.cylinder import GeneralizedCylinder
from tlgc.exceptions import InvalidInput
from tlgc.obstacles import AVOIDANCE, Avoidance, avoid, check_clear
from tlgc.polar import (
    OUTSIDE,
    STRATEGIES,
    Outside,
    Strategy,
)
from tlgc.poses import Poses, reproduce_orientations, tube_of
from tlgc.quaternions import as_quaternions
from tlgc.spheres import Sphere, as_spheres

__all__ = [
    "CORRESPONDENCES",
    "OUTSIDE",
    "STRATEGIES",
    "Correspondence",
    "Outside",
    "Poses",
    "Strategy",
    "reproduce",
    "reproduce_unobstructed",
]

FloatArray = npt.NDArray[np.float64]


def reproduce(
    model: GeneralizedCylinder,
    start: npt.ArrayLike,
    *,
    strategy: Strategy = "fixed",
    eta_f: float | None = None,
    gamma: float | None = None,
    outside: Outside = "raise",
    obstacles: Sequence[Sphere] = (),
    avoidance: Avoidance = "ratio",
    clearance: float = 0.0,
    corrections: Sequence[Correction] = (),
    correspondence: Correspondence | None = None,
    start_orientation: npt.ArrayLike | None = None,
) -> FloatArray | Poses:
    """Reproduce the skill from one start point or a batch of them.

    A skill learnt with orientations gives :class:`~tlgc.poses.Poses` (positions
    and orientations); one without gives the positions array.

    Parameters
    ----------
    model : GeneralizedCylinder
        The encoded skill.
    start : array-like, shape (..., 3)
        Start point(s), [m], inside the first cross-section: one ``(3,)``,
        rows ``(k, 3)`` or any leading batch axes.
    strategy : {"fixed", "adaptive", "convergent", "divergent"}
        How the ratio evolves along the skill (paper §4.2).
    eta_f : float, optional
        Final ratio for ``"adaptive"``, in [0, 1].
    gamma : float, optional
        Decay constant, [1/m]; ``gamma = 0`` gives the fixed ratio.
    outside : {"raise", "clamp"}
        What to do with a start outside the first cross-section.
    obstacles : sequence of Sphere
        Obstacles unknown at learning time (paper §7.2); every point of the
        result keeps ``clearance`` from each. A start whose path already keeps
        it is reproduced exactly as without obstacles.
    avoidance : {"ratio", "deform"}
        ``"ratio"``: Method I, the adaptive ratio with ``eta_f`` and ``gamma_c``
        computed from the spheres (it replaces ``strategy`` for a start whose
        path would collide); ``"deform"``: Method II, the cylinder deformed by
        LTE around the spheres (see :mod:`tlgc.obstacles`).
    clearance : float
        Smallest distance kept from every sphere's surface, [m], ``>= 0``.
    corrections : sequence of Correction
        Constraint-based refinements (paper §6.2), applied last; see
        :func:`tlgc.corrections.apply_corrections`.
    correspondence : {"demos", "polar"}, optional
        ``"demos"``: blend the demonstrations with the start's barycentric
        weights among their starts (:mod:`tlgc.correspondence`; the
        strategies move the weights); ``"polar"``: the paper's, the start's
        polar coordinates in the first section (the strategies move the
        ratio). Default: ``"demos"``, or ``"polar"`` for the ``reference``
        profile, which has only that one
        (:func:`tlgc.correspondence.default_correspondence`).
    start_orientation : array-like, shape (..., 4) or (..., 3, 3), optional
        The tool's orientation at the start (``world_R_tool``), for a skill with
        orientations: unit quaternions, scalar-last ``(x, y, z, w)``, or
        rotation matrices; one for every start or one per start (the start's
        leading axes). Default: the mean orientation. Its offset from the mean,
        relative to the demonstrated spread, follows ``strategy`` as the
        position's ratio does (:mod:`tlgc.poses`); outside the spread it is
        refused, or turned onto its edge with ``outside="clamp"``.

    Returns
    -------
    array, shape (..., n_points, 3), or Poses
        One reproduction per start, under the start's leading axes
        (``(n_points, 3)`` for one start); the first point is the start
        (``paper`` profile; moved onto the boundary with ``outside="clamp"``).
        For a skill with orientations, ``Poses(positions, orientations)`` with
        orientations of shape ``(..., n_points, 4)`` (``x, y, z, w``), the first
        one the start orientation.

    Raises
    ------
    InvalidInput
        On a malformed start, obstacle or correction, an unknown option, or a
        start outside the first section with ``outside="raise"``.
    NoFeasibleReproduction
        An obstacle swallows the start or the end of the skill, fills the
        section along the start's ray, cannot be avoided, or the corrections
        move the path into an obstacle or contradict each other.
    """
    outside = _checks.check_option(outside, "outside", OUTSIDE)  # type: ignore[assignment]
    if correspondence is None:
        correspondence = default_correspondence(model)
    correspondence = _checks.check_option(
        correspondence, "correspondence", CORRESPONDENCES
    )  # type: ignore[assignment]
    avoidance = _checks.check_option(avoidance, "avoidance", AVOIDANCE)  # type: ignore[assignment]
    clearance = _checks.check_scalar(clearance, "clearance", low=0.0)
    spheres = as_spheres(obstacles)
    fixes = as_corrections(corrections)
    starts, lead = as_point_batch(start, "start")
    turn = None
    if start_orientation is not None:
        tube_of(model, "start_orientation")
        turn = _start_orientations(start_orientation, lead)
    if model.profile == "reference":
        if spheres:
            raise InvalidInput(
                "obstacles need a model of profile 'paper', got profile 'reference'"
            )
        if correspondence != "polar":
            raise InvalidInput(
                "the reference profile reproduces only correspondence='polar', got "
                f"{correspondence!r}"
            )
        out = reference.reproduce_reference(model, starts, strategy, eta_f, gamma)
    elif spheres:
        out = avoid(
            model,
            starts,
            spheres,
            avoidance=avoidance,
            clearance=clearance,
            strategy=strategy,
            eta_f=eta_f,
            gamma=gamma,
            outside=outside,
            correspondence=correspondence,
        )
    else:
        out = reproduce_unobstructed(
            model, starts, strategy, eta_f, gamma, outside, correspondence
        )
    if fixes:
        out = apply_corrections(out, fixes)
        if spheres:
            check_clear(out, spheres, clearance)
    positions = out.reshape(*lead, *out.shape[1:])
    if model.orientations is None:
        return positions
    turns = reproduce_orientations(
        model, turn, len(starts), strategy, eta_f, gamma, outside
    )
    if fixes:
        turns = apply_orientation_corrections(turns, fixes)
    return Poses(positions, turns.reshape(*lead, *turns.shape[1:]))


def _start_orientations(value: npt.ArrayLike, lead: tuple[int, ...]) -> FloatArray:
    """Return start orientations as rows (k, 4): one for all, or one per start."""
    q = as_quaternions(value, "start_orientation")
    k = int(np.prod(lead, dtype=np.int64))
    if q.shape == (4,):
        return np.repeat(q[None], k, axis=0)
    if q.shape[:-1] != lead:
        raise InvalidInput(
            f"start_orientation must be one orientation, or one per start "
            f"(leading shape {lead}), got leading shape {q.shape[:-1]}"
        )
    return q.reshape(k, 4)


def reproduce_unobstructed(
    model: GeneralizedCylinder,
    starts: FloatArray,
    strategy: Strategy = "fixed",
    eta_f: float | None = None,
    gamma: float | None = None,
    outside: Outside = "raise",
    correspondence: Correspondence = "polar",
) -> FloatArray:
    """Reproduce from validated starts (k, 3) of a ``paper`` model, no obstacles.

    Returns
    -------
    array, shape (k, n_points, 3)
        Each path starts at its start (moved by ``outside="clamp"`` if it had to).
    """
    starts = check_depths(model, starts, outside)
    paths, _ = joined_paths(
        model, starts, strategy, eta_f, gamma, outside, correspondence
    )
    return paths
