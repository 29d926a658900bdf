"""Start coordinates, ratios and the point formula: the bottom of reproduction.

Notation (paper §4.2): a start ``p_0`` has local coordinates
``(r cos theta, r sin theta)`` in the first section's (n, b) plane and the ratio
``eta_0 = r / rho_0(theta)`` (eq. 8). Every point of a reproduction is

    p_i = c_i + eta_i rho_i(theta) (cos theta n_i + sin theta b_i)        (eq. 9)

written once here (:func:`section_offsets`, :func:`points_from_radii`), with
``eta_i`` from :func:`ratios` (fixed, or the adaptive eq. 10). The stages above
(:mod:`tlgc.reproduce`, :mod:`tlgc.obstacles`, :mod:`tlgc.reference`) build on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, TypeAlias

import numpy as np
import numpy.typing as npt

from tlgc import _checks
from tlgc.cylinder import GeneralizedCylinder
from tlgc.exceptions import InvalidInput

FloatArray = npt.NDArray[np.float64]
Strategy: TypeAlias = Literal["fixed", "adaptive", "convergent", "divergent"]
STRATEGIES: tuple[Strategy, ...] = ("fixed", "adaptive", "convergent", "divergent")
Outside: TypeAlias = Literal["raise", "clamp"]
OUTSIDE: tuple[Outside, ...] = ("raise", "clamp")

# A start this close to the boundary (relative) still counts as inside.
_INSIDE_TOLERANCE = 1e-9
# Default decay for the convergent and divergent presets: eta reaches within 1 %
# of eta_f at the end of the directrix.
_DEFAULT_DECAY = np.log(100.0)
# Elements per block of the point assembly (its arrays stay in the cache).
_BLOCK = 16384


def section_offsets(frame: FloatArray, theta: FloatArray, r: FloatArray) -> FloatArray:
    """Return ``r (cos theta n + sin theta b)`` in one section's plane, shape (k, 3).

    Parameters
    ----------
    frame : array, shape (3, 3)
        ``world_R_frame`` of the section; columns (t, n, b).
    theta : array, shape (k,)
        Angles in the (n, b) plane, [rad].
    r : array, shape (k,)
        Distances from the directrix, [m].
    """
    return r[:, None] * (
        np.cos(theta)[:, None] * frame[:, 1] + np.sin(theta)[:, None] * frame[:, 2]
    )


@dataclass(frozen=True)
class StartCoordinates:
    """A batch of start points in the first section's polar coordinates.

    Attributes
    ----------
    points : array, shape (k, 3)
        The starts projected onto the first section's plane, [m].
    theta : array, shape (k,)
        Angle in the (n, b) plane, [rad].
    eta0 : array, shape (k,)
        Ratio of the start's distance to the boundary distance (eq. 8), in [0, 1].
    rho : array, shape (k, n_sections)
        Boundary distance ``rho_i(theta)`` of every section along each start's
        ray, [m] (eq. 9 needs all of them; eq. 8 the first).
    """

    points: FloatArray
    theta: FloatArray
    eta0: FloatArray
    rho: FloatArray


def start_coordinates(
    model: GeneralizedCylinder, starts: FloatArray, outside: Outside = "raise"
) -> StartCoordinates:
    """Return the polar coordinates of validated starts of shape (k, 3)."""
    c0 = model.directrix[0]
    frame = model.frames[0]
    local = (starts - c0) @ frame
    x, y = local[:, 1], local[:, 2]
    theta = np.arctan2(y, x)
    r = np.hypot(x, y)
    along = model.sections.radius_grid(theta)
    rho = along[:, 0]
    eta0 = r / rho
    outside_mask = eta0 > 1.0 + _INSIDE_TOLERANCE
    if outside_mask.any() and outside == "raise":
        i = int(np.argmax(outside_mask))
        raise InvalidInput(
            f"start {starts[i].tolist()} must lie inside the first cross-section: its "
            f"distance from the directrix is {r[i]:.6g} m where the boundary is at "
            f"{rho[i]:.6g} m (ratio {eta0[i]:.4g} > 1); pass outside='clamp' to "
            "move it onto the boundary"
        )
    eta0 = np.minimum(eta0, 1.0)
    projected = c0 + section_offsets(frame, theta, eta0 * rho)
    return StartCoordinates(projected, theta, eta0, along)


def ratios(
    model: GeneralizedCylinder,
    eta0: FloatArray,
    strategy: Strategy = "fixed",
    eta_f: float | FloatArray | None = None,
    gamma: float | FloatArray | None = None,
) -> FloatArray:
    """Return ``eta_i`` for each start and directrix sample, shape (k, n_points).

    Parameters
    ----------
    model : GeneralizedCylinder
    eta0 : array, shape (k,)
        Ratios of the starts.
    strategy : {"fixed", "adaptive", "convergent", "divergent"}
    eta_f : float or array (k,), optional
        Final ratio of the adaptive strategy, in [0, 1] (0 for convergent, 1 for
        divergent).
    gamma : float or array (k,), optional
        Decay constant, [1/m], ``>= 0``. Default for the presets: ``ln(100) / L``.
    """
    plan = schedule(model, len(eta0), strategy, eta_f, gamma)
    if plan is None:
        return np.repeat(eta0[:, None], model.n_points, axis=1)
    final, factor = plan
    # eq. 10 as a blend of its ends: eta0 exactly where the factor is 1 (an
    # adaptive strategy that does not decay is the fixed one, to the bit).
    eta = eta0[:, None] * factor + final[:, None] * (1.0 - factor)
    eta[:, 0] = eta0
    return np.asarray(eta, dtype=np.float64)


def schedule(
    model: GeneralizedCylinder,
    k: int,
    strategy: Strategy = "fixed",
    eta_f: float | FloatArray | None = None,
    gamma: float | FloatArray | None = None,
) -> tuple[FloatArray, FloatArray] | None:
    """Return eq. 10's ``(eta_f, exp(-gamma u_{i-1}))`` for ``k`` starts, or None.

    ``None`` for the fixed strategy; otherwise the final values, shape (k,), and
    the decay factor, shape (k, n_points), whose column 0 is 1 (``u_{-1} = 0``).
    Validates ``strategy``, ``eta_f`` and ``gamma`` as :func:`ratios` documents.
    """
    strategy = _checks.check_option(strategy, "strategy", STRATEGIES)  # type: ignore[assignment]
    if strategy == "fixed":
        if eta_f is not None or gamma is not None:
            raise InvalidInput(
                "strategy 'fixed' takes no eta_f or gamma; use strategy='adaptive'"
            )
        return None
    if strategy == "adaptive":
        if eta_f is None or gamma is None:
            raise InvalidInput("strategy 'adaptive' needs both eta_f and gamma")
    else:
        preset = 0.0 if strategy == "convergent" else 1.0
        if eta_f is not None and np.any(np.asarray(eta_f) != preset):
            raise InvalidInput(
                f"strategy {strategy!r} fixes eta_f = {preset}, got eta_f={eta_f!r}"
            )
        eta_f = preset
        if gamma is None:
            gamma = _DEFAULT_DECAY / max(model.length, np.finfo(float).tiny)
    final = _ratio_array(eta_f, "eta_f", k, low=0.0, high=1.0)
    decay = _ratio_array(gamma, "gamma", k, low=0.0, high=None)
    u_prev = np.concatenate(([0.0], model.arc_length[:-1]))
    factor = np.exp(-decay[:, None] * u_prev[None])
    return final, np.asarray(factor, dtype=np.float64)


def _ratio_array(
    value: float | FloatArray, name: str, k: int, low: float, high: float | None
) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        return np.full(k, _checks.check_scalar(float(arr), name, low=low, high=high))
    if arr.shape != (k,):
        raise InvalidInput(
            f"{name} must be a number or have shape ({k},), got {arr.shape}"
        )
    for v in arr:
        _checks.check_scalar(v, name, low=low, high=high)
    return arr


def section_radii(model: GeneralizedCylinder, theta: FloatArray, n: int) -> FloatArray:
    """Return ``rho_i(theta)`` of the first ``n`` sections, shape (k, n), [m].

    Parameters
    ----------
    model : GeneralizedCylinder
    theta : array, shape (k,)
    n : int
    """
    rho = model.sections.radius_grid(theta)
    return rho if rho.shape[1] == n else np.ascontiguousarray(rho[:, :n])


def points_from_ratios(
    model: GeneralizedCylinder, theta: FloatArray, eta: FloatArray
) -> FloatArray:
    """Return ``c_i + eta_i rho_i(theta) (cos theta n_i + sin theta b_i)``.

    Parameters
    ----------
    model : GeneralizedCylinder
    theta : array, shape (k,)
    eta : array, shape (k, n_points)

    Returns
    -------
    array, shape (k, n_points, 3)
    """
    return points_from_radii(
        model, theta, eta, section_radii(model, theta, eta.shape[1])
    )


def points_from_radii(
    model: GeneralizedCylinder, theta: FloatArray, eta: FloatArray, rho: FloatArray
) -> FloatArray:
    """:func:`points_from_ratios` with the radii ``rho`` (k, n) already known.

    ``eta`` has shape (k, n) or (k, 1).
    """
    k, n = rho.shape
    cos, sin = np.cos(theta)[:, None], np.sin(theta)[:, None]
    # One coordinate at a time over blocks of rows: long contiguous rows, and
    # the arrays of a block stay in the cache (a trailing axis of 3 would make
    # every numpy loop three elements long).
    c, normal, binormal = (a[:, :n] for a in model._columns)
    out = np.empty((k, n, 3))
    rows = max(1, _BLOCK // max(n, 1))
    work = np.empty((4, min(rows, k), n))
    for lo in range(0, k, rows):
        block = slice(lo, min(lo + rows, k))
        scale, along_n, along_b, coord = work[:, : block.stop - lo]
        np.multiply(eta[block], rho[block], out=scale)
        np.multiply(scale, cos[block], out=along_n)
        np.multiply(scale, sin[block], out=along_b)
        for j in range(3):
            # The order of c + (s cos) n + (s sin) b, so the sums are bit-stable.
            np.multiply(along_n, normal[j], out=coord)
            np.add(coord, c[j], out=coord)
            np.multiply(along_b, binormal[j], out=scale)
            np.add(coord, scale, out=coord)
            out[block, :, j] = coord
    return out
