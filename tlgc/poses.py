"""Reproduced orientations and full poses (:mod:`tlgc.orientation` has the model).

The start orientation ``q_0`` (world) has the offset ``d_0 = log(m_0^-1 F_0^-1 q_0)``
from the mean, a rotation vector in the mean tool's frame, and the ratio
``eta_0 = |d_0| / sigma_0`` to the first cone. Along the skill the offset keeps
its direction and its ratio follows the position's strategy
(:func:`tlgc.polar.ratios`: fixed keeps it, convergent brings it to the mean at
the end, divergent to the cone's edge, adaptive to ``eta_f``)::

    q_i = F_i m_i exp(eta_i sigma_i d_0 / |d_0|)

so a reproduction from inside the first cone stays inside every cone
(``eta_i <= 1``). A start at the mean (``d_0 = 0``, the default) follows the mean
whatever the strategy. Obstacles are positional and leave the orientations alone.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from tlgc import quaternions as quat
from tlgc.cylinder import GeneralizedCylinder
from tlgc.exceptions import InvalidInput
from tlgc.orientation import OrientationTube, frame_quaternions
from tlgc.polar import Outside, Strategy, ratios

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

# Relative slack on the cone's half-angle, for orientations computed on its edge.
_EDGE_SLACK = 1e-9


class Poses(NamedTuple):
    """Reproduced poses: positions and tool orientations, sample by sample.

    Attributes
    ----------
    positions : array, shape (..., n_points, 3)
        [m], as :func:`tlgc.reproduce` returns for a skill without orientations.
    orientations : array, shape (..., n_points, 4)
        ``world_R_tool`` as unit quaternions, scalar-last ``(x, y, z, w)``.
    """

    positions: FloatArray
    orientations: FloatArray


class PoseInside(NamedTuple):
    """What :func:`tlgc.contains` tells of poses: each part, inside or not.

    Attributes
    ----------
    position : array of bool, shape (...)
        Inside the cylinder.
    orientation : array of bool, shape (...)
        Inside the cone of the directrix sample nearest the position.
    """

    position: BoolArray
    orientation: BoolArray


def tube_of(model: GeneralizedCylinder, what: str) -> OrientationTube:
    """Return ``model.orientations``, or raise naming ``what`` needs it."""
    if model.orientations is None:
        raise InvalidInput(
            f"{what} needs a model learnt with orientations; this one has none "
            "(pass orientations= to tlgc.encode)"
        )
    return model.orientations


def start_offsets(
    model: GeneralizedCylinder, start: FloatArray | None, k: int, outside: Outside
) -> tuple[FloatArray, FloatArray]:
    """Return each start orientation's unit offset direction (k, 3) and ratio (k,).

    ``start`` None means the mean. A ratio above 1 (outside the first cone)
    raises, or with ``outside="clamp"`` is returned as it is, for the caller to
    clip to 1 (the nearest orientation on the cone's edge).
    """
    tube = tube_of(model, "start_orientation")
    if start is None:
        return np.zeros((k, 3)), np.zeros(k)
    # m_0^-1 F_0^-1 q_0 = (F_0 m_0)^-1 q_0.
    offset = quat.log(quat.multiply(quat.conjugate(_world_mean(model)[0]), start))
    size = np.linalg.norm(offset, axis=1)
    eta0 = size / tube.spread[0]
    far = eta0 > 1.0 + _EDGE_SLACK
    if far.any() and outside == "raise":
        j = int(np.argmax(far))
        raise InvalidInput(
            f"start_orientation must lie within the demonstrated spread, "
            f"{np.rad2deg(tube.spread[0]):.3g} deg from the mean at the start; "
            f"start {j} is {np.rad2deg(size[j]):.3g} deg from it (pass "
            "outside='clamp' to turn it onto the edge)"
        )
    direction = np.divide(
        offset, size[:, None], out=np.zeros_like(offset), where=size[:, None] > 0
    )
    return direction, eta0


def reproduce_orientations(
    model: GeneralizedCylinder,
    start: FloatArray | None,
    k: int,
    strategy: Strategy = "fixed",
    eta_f: float | None = None,
    gamma: float | None = None,
    outside: Outside = "raise",
) -> FloatArray:
    """Return the reproduced orientations (k, n_points, 4) (module notes).

    Parameters
    ----------
    model : GeneralizedCylinder
        A skill with orientations.
    start : array, shape (k, 4), or None
        Validated start orientations (world, ``x, y, z, w``); None: the mean.
    k : int
        Number of starts.
    strategy, eta_f, gamma, outside
        As for the positions (:func:`tlgc.reproduce`).
    """
    tube = tube_of(model, "an orientation")
    direction, raw = start_offsets(model, start, k, outside)
    eta0 = np.minimum(raw, 1.0)
    half = 0.5 * ratios(model, eta0, strategy, eta_f, gamma) * tube.spread
    # W exp(angle u) = cos(angle / 2) W + sin(angle / 2) W (u, 0) for a unit u,
    # and W (u, 0) is linear in u: sum_c u_c W (e_c, 0). cos(angle / 2) >= 0, so
    # the result keeps the (sign-continuous) world mean's signs.
    world, axes = _world_mean(model), _mean_axes(model)
    turned = np.tensordot(direction, axes, axes=(1, 0))  # (k, n_points, 4)
    out = np.cos(half)[..., None] * world[None] + np.sin(half)[..., None] * turned
    if start is not None:
        # The first sample is the start itself, not its round trip (with the
        # sign that keeps the sequence continuous).
        kept = raw <= 1.0 + _EDGE_SLACK
        side = np.where(np.einsum("jc,jc->j", out[:, 0], start) < 0.0, -1.0, 1.0)
        out[kept, 0] = side[kept, None] * start[kept]
    return out


def _frames(model: GeneralizedCylinder) -> FloatArray:
    """Return the section frames as quaternions (n_points, 4), computed once."""
    cached = model._cache.get("frame_quaternions")
    if cached is None:
        cached = model._cache["frame_quaternions"] = frame_quaternions(model.frames)
    return cached  # type: ignore[return-value]


def _world_mean(model: GeneralizedCylinder) -> FloatArray:
    """Return ``F_i m_i`` (n_points, 4), sign-continuous, computed once."""
    cached = model._cache.get("world_mean")
    if cached is None:
        tube = tube_of(model, "an orientation")
        mean = quat.continuous(quat.multiply(_frames(model), tube.mean), axis=0)
        mean.setflags(write=False)
        cached = model._cache["world_mean"] = mean
    return cached  # type: ignore[return-value]


def _mean_axes(model: GeneralizedCylinder) -> FloatArray:
    """Return ``W_i (e_c, 0)`` for the unit axes ``e_c``, (3, n_points, 4), once."""
    cached = model._cache.get("mean_axes")
    if cached is None:
        pure = np.zeros((3, 1, 4))
        pure[[0, 1, 2], 0, [0, 1, 2]] = 1.0
        cached = quat.multiply(_world_mean(model)[None], pure)
        cached.setflags(write=False)
        model._cache["mean_axes"] = cached
    return cached  # type: ignore[return-value]


def within_spread(
    model: GeneralizedCylinder, orientations: FloatArray, index: npt.NDArray[np.intp]
) -> BoolArray:
    """Return whether orientations ``(n, 4)`` lie in the cones of samples ``index``."""
    tube = tube_of(model, "an orientation test")
    frame = _frames(model)[index]
    local = quat.multiply(quat.conjugate(frame), orientations)
    angle = quat.angle_between(tube.mean[index], local)
    return np.asarray(angle <= tube.spread[index] * (1.0 + _EDGE_SLACK))
