"""Quintic smoothing of a Cartesian path, and distances from a polyline (or poses).

The first stage of the reproduction service's path parameterization
(:class:`services.reproduction.planner.Planner`): the Cartesian reproduction is
replaced by a quintic least-squares spline (knots every few centimetres, the
widest spacing that stays within ``max_deviation`` of the reproduction), sampled
every few millimetres, before inverse kinematics and
:func:`sim_robot.path_timing.time_joint_path`. A reproduction of the paper's
method can hold offset-curve swallowtails at tight turns of the directrix (a
10-20 mm excursion within one sample) that no arm can follow; their third
derivative would also dictate the pace of the whole skill.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt
from scipy.interpolate import make_lsq_spline
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation, Slerp

from sim_robot.exceptions import InvalidTimingInput

__all__ = [
    "DEFAULT_MAX_DEVIATION",
    "DEFAULT_STEP",
    "KNOT_SPACINGS",
    "SmoothedPath",
    "orientation_errors",
    "path_distances",
    "smooth_path",
]

FloatArray = npt.NDArray[np.float64]

DEFAULT_MAX_DEVIATION: Final = 2.5e-3  # [m]
DEFAULT_STEP: Final = 7.5e-3  # [m] between the samples given to IK
KNOT_SPACINGS: Final = (0.04, 0.025, 0.015, 0.01, 0.006)  # [m], widest first
_SPLINE_DEGREE: Final = 5  # continuous third derivative
_END_WEIGHT: Final = 1e3  # pins the smoothed ends to the reproduction's ends
_DENSIFY: Final = 4  # polyline points per reproduction segment for distances


@dataclass(frozen=True, eq=False)
class SmoothedPath:
    """A reproduction replaced by a smooth curve through it.

    Attributes
    ----------
    points : ndarray, shape (m, 3)
        Samples of the smooth curve, about ``step`` apart, first and last at the
        reproduction's ends, [m].
    params : ndarray, shape (m,)
        Arc length of the reproduction at each sample, [m] (increasing).
    arc_length : ndarray, shape (K,)
        Arc length of the reproduction at each of its points, [m].
    knot_spacing : float
        [m]; 0 when the reproduction was used as it is (too short to smooth).
    deviation : float
        Largest distance of the curve from the reproduction's polyline, [m].
    """

    points: FloatArray
    params: FloatArray
    arc_length: FloatArray
    knot_spacing: float
    deviation: float


def _polyline_distance(tree: Any, curve: FloatArray) -> float:
    dist, _ = tree.query(curve)
    return float(np.max(dist))


def smooth_path(
    points: npt.ArrayLike,
    *,
    max_deviation: float = DEFAULT_MAX_DEVIATION,
    step: float = DEFAULT_STEP,
    spacings: tuple[float, ...] = KNOT_SPACINGS,
) -> SmoothedPath:
    """Fit the smoothest curve within ``max_deviation`` of a Cartesian path.

    Parameters
    ----------
    points : array-like, shape (K, 3)
        The reproduction, [m], ``K >= 2``.
    max_deviation : float
        [m], > 0.
    step : float
        Spacing of the returned samples, [m], > 0.
    spacings : tuple of float
        Knot spacings to try, widest first, [m]; the last one is used if none
        meets ``max_deviation``.

    Returns
    -------
    SmoothedPath

    Raises
    ------
    InvalidTimingInput
        On a malformed path or a bad setting.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
        raise InvalidTimingInput(f"points must have shape (K >= 2, 3), got {pts.shape}")
    if not np.isfinite(pts).all():
        raise InvalidTimingInput("points must be finite")
    if not (max_deviation > 0.0 and step > 0.0 and spacings):
        raise InvalidTimingInput("max_deviation, step and spacings must be positive")
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    arc = np.concatenate(([0.0], np.cumsum(seg)))
    length = float(arc[-1])
    if length <= 0.0:
        raise InvalidTimingInput("points have zero length: all of them are equal")
    keep = np.concatenate(([True], seg > 1e-12))
    u, data = arc[keep], pts[keep]
    n_samples = max(math.ceil(length / step), 2) + 1
    params = np.linspace(0.0, length, n_samples)
    k = _SPLINE_DEGREE
    if u.size < 2 * (k + 1):
        # Too few points for a quintic fit: use the polyline itself.
        curve = np.stack([np.interp(params, u, data[:, i]) for i in range(3)], axis=1)
        return SmoothedPath(curve, params, arc, 0.0, 0.0)
    dense = _densify(pts)
    tree = cKDTree(dense)
    weights = np.ones(u.size)
    weights[[0, -1]] = _END_WEIGHT
    best: tuple[float, FloatArray, float] | None = None
    for spacing in spacings:
        n_inner = int(length / spacing)
        # Schoenberg-Whitney: fewer knot intervals than data points.
        n_inner = min(n_inner, max(u.size - k - 2, 0))
        inner = np.linspace(0.0, length, n_inner + 2)[1:-1]
        knots = np.concatenate((np.zeros(k + 1), inner, np.full(k + 1, length)))
        try:
            spline = make_lsq_spline(u, data, knots, k=k, w=weights)
        except (ValueError, np.linalg.LinAlgError):
            continue
        curve = np.asarray(spline(params), dtype=np.float64)
        curve[0], curve[-1] = pts[0], pts[-1]
        deviation = _polyline_distance(tree, curve)
        best = (spacing, curve, deviation)
        if deviation <= max_deviation:
            break
    if best is None:  # every fit failed: the polyline
        curve = np.stack([np.interp(params, u, data[:, i]) for i in range(3)], axis=1)
        return SmoothedPath(curve, params, arc, 0.0, 0.0)
    spacing, curve, deviation = best
    return SmoothedPath(curve, params, arc, spacing, deviation)


def _densify(pts: FloatArray) -> FloatArray:
    frac = np.arange(_DENSIFY)[:, None, None] / _DENSIFY
    seg = pts[:-1][None] + frac * np.diff(pts, axis=0)[None]
    return np.concatenate((seg.transpose(1, 0, 2).reshape(-1, 3), pts[-1:]))


def path_distances(path: npt.ArrayLike, samples: npt.ArrayLike) -> FloatArray:
    """Return the distance of each sample from the polyline ``path``.

    Parameters
    ----------
    path : array-like, shape (K, 3)
        [m].
    samples : array-like, shape (n, 3)
        [m].

    Returns
    -------
    ndarray, shape (n,)
        [m], to within ``1/8`` of the longest segment of ``path`` (the polyline
        is densified, not projected onto).
    """
    pts = np.asarray(path, dtype=np.float64)
    dense = _densify(_densify(pts)) if pts.shape[0] > 1 else pts
    dist, _ = cKDTree(dense).query(np.asarray(samples, dtype=np.float64))
    return np.asarray(dist, dtype=np.float64)


def orientation_errors(
    path: npt.ArrayLike,
    orientations: npt.ArrayLike,
    samples: npt.ArrayLike,
    sample_orientations: npt.ArrayLike,
) -> FloatArray:
    """Return each sample's angle from the orientation of the path where it is.

    The pose analogue of :func:`path_distances`: a sample is compared with the
    path's orientation at the point of the (densified) polyline nearest its
    position, slerped between the path's points, so a sample that lags along
    the path is not charged for the lag.

    Parameters
    ----------
    path : array-like, shape (K, 3)
        [m], ``K >= 2``.
    orientations : array-like, shape (K, 4)
        The path's orientations, unit quaternions scalar-last ``(x, y, z, w)``.
    samples : array-like, shape (n, 3)
        [m].
    sample_orientations : array-like, shape (n, 4)
        Unit quaternions ``(x, y, z, w)``.

    Returns
    -------
    ndarray, shape (n,)
        [rad], in [0, π].
    """
    pts = np.asarray(path, dtype=np.float64)
    n_sub = _DENSIFY * _DENSIFY
    along = np.linspace(0.0, pts.shape[0] - 1.0, (pts.shape[0] - 1) * n_sub + 1)
    dense = np.stack(
        [np.interp(along, np.arange(pts.shape[0]), pts[:, i]) for i in range(3)],
        axis=1,
    )
    _, nearest = cKDTree(dense).query(np.asarray(samples, dtype=np.float64))
    slerp = Slerp(np.arange(pts.shape[0]), Rotation.from_quat(orientations))
    turn = slerp(along[nearest]).inv() * Rotation.from_quat(sample_orientations)
    return np.asarray(turn.magnitude(), dtype=np.float64)
