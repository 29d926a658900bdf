"""Unit quaternions, scalar-last ``(x, y, z, w)``, vectorised over leading axes.

The order is scipy's (``Rotation.as_quat``), ROS's (``geometry_msgs/Quaternion``)
and Foxglove's. ``q`` and ``-q`` are one rotation; the functions here accept
either and :func:`continuous` picks signs along a sequence. ``a * b`` is the
Hamilton product (apply ``b`` first, then ``a``), so a rotation expressed in a
frame ``F`` is ``conjugate(q_F) * q``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from tlgc import _checks
from tlgc.exceptions import InvalidInput

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "angle_between",
    "as_quaternions",
    "conjugate",
    "continuous",
    "exp",
    "from_matrix",
    "inverse_times",
    "log",
    "make_continuous",
    "multiply",
    "resample",
    "to_matrix",
]

#: Largest deviation from norm 1 (or from an orthonormal matrix) that counts as unit.
UNIT_TOLERANCE = 1e-6


def multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """Return the Hamilton product ``a * b`` of quaternions ``(..., 4)`` (broadcast)."""
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        (
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ),
        axis=-1,
    )


def inverse_times(a: FloatArray, b: FloatArray) -> FloatArray:
    """Return ``conjugate(a) * b`` (``b`` in the frame ``a``), ``(..., 4)`` (broadcast).

    The same numbers as :func:`multiply` of :func:`conjugate`, without the
    conjugate's copy: ``x + (-y)`` is ``x - y`` exactly.
    """
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        (
            aw * bx - ax * bw - ay * bz + az * by,
            aw * by + ax * bz - ay * bw - az * bx,
            aw * bz - ax * by + ay * bx - az * bw,
            aw * bw + ax * bx + ay * by + az * bz,
        ),
        axis=-1,
    )


_CONJUGATE = np.array([-1.0, -1.0, -1.0, 1.0])


def conjugate(q: FloatArray) -> FloatArray:
    """Return the conjugate (the inverse of a unit quaternion), ``(..., 4)``."""
    return np.asarray(np.asarray(q, dtype=np.float64) * _CONJUGATE)


def to_matrix(q: FloatArray) -> FloatArray:
    """Return the rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)``."""
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty((*q.shape[:-1], 3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - z * w)
    out[..., 0, 2] = 2 * (x * z + y * w)
    out[..., 1, 0] = 2 * (x * y + z * w)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - x * w)
    out[..., 2, 0] = 2 * (x * z - y * w)
    out[..., 2, 1] = 2 * (y * z + x * w)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def from_matrix(rotation: FloatArray) -> FloatArray:
    """Return unit quaternions ``(..., 4)`` of rotation matrices ``(..., 3, 3)``.

    Shepperd's method: each matrix uses the largest of ``w, x, y, z`` as pivot.
    """
    r = rotation.reshape(-1, 9)  # r[:, 3 * i + j] is R_ij of every matrix
    n = len(r)
    # Rows 0-3: 4 x^2 - 1, 4 y^2 - 1, 4 z^2 - 1, 4 w^2 - 1 (the largest is the
    # pivot), then 1 + them; rows 4-9: R_10 + R_01, R_02 + R_20, R_21 + R_12,
    # R_10 - R_01, R_02 - R_20, R_21 - R_12.
    k = np.empty((10, n))
    np.subtract(r[:, 0], r[:, 4], out=k[0])
    k[0] -= r[:, 8]
    np.subtract(r[:, 4], r[:, 0], out=k[1])
    k[1] -= r[:, 8]
    np.subtract(r[:, 8], r[:, 0], out=k[2])
    k[2] -= r[:, 4]
    np.add(r[:, 0], r[:, 4], out=k[3])
    k[3] += r[:, 8]
    pivot = np.argmax(k[:4], axis=0)
    k[:4] += 1.0
    for row, (a, b) in enumerate(((3, 1), (2, 6), (7, 5)), start=4):
        np.add(r[:, a], r[:, b], out=k[row])
        np.subtract(r[:, a], r[:, b], out=k[row + 3])
    # Row ``pivot`` of the symmetric matrix of those terms is 4 q_pivot q.
    flat = _PIVOT_ROWS[pivot] * n + np.arange(n)[:, None]
    quat = np.take(k.reshape(-1), flat)
    quat /= np.sqrt(np.einsum("ij,ij->i", quat, quat))[:, None]
    return quat.reshape(*rotation.shape[:-2], 4)


# Which of those ten rows make each pivot's row of the matrix.
_PIVOT_ROWS = np.array(((0, 4, 5, 9), (4, 1, 6, 8), (5, 6, 2, 7), (9, 8, 7, 3)))


def log(q: FloatArray) -> FloatArray:
    """Return the rotation vectors ``(..., 3)`` of ``q``: axis times angle (0 to pi)."""
    v = q[..., :3]
    w = q[..., 3]
    sign = np.where(w < 0.0, -1.0, 1.0)
    norm = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(norm, np.abs(w))
    # angle / sin(angle / 2), with its limit 2 at zero.
    scale = np.where(norm > 1e-12, angle / np.where(norm > 1e-12, norm, 1.0), 2.0)
    return np.asarray((sign * scale)[..., None] * v, dtype=np.float64)


def exp(rotvec: FloatArray) -> FloatArray:
    """Return the unit quaternions ``(..., 4)`` of rotation vectors ``(..., 3)``."""
    angle = np.linalg.norm(rotvec, axis=-1)
    half = 0.5 * angle
    # sin(angle / 2) / angle, with its limit 1/2 at zero.
    scale = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 0, angle, 1.0), 0.5)
    return np.concatenate((scale[..., None] * rotvec, np.cos(half)[..., None]), axis=-1)


def angle_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """Return the geodesic angle between rotations ``a`` and ``b``, [rad] (0 to pi)."""
    d = inverse_times(a, b)
    return np.asarray(
        2.0 * np.arctan2(np.linalg.norm(d[..., :3], axis=-1), np.abs(d[..., 3])),
        dtype=np.float64,
    )


def continuous(q: FloatArray, axis: int = -2) -> FloatArray:
    """Return ``q`` with signs flipped so consecutive quaternions along ``axis`` agree.

    Parameters
    ----------
    q : array, shape (..., n, ..., 4)
    axis : int
        The sequence axis (default the one before the components).
    """
    arr = np.array(q, dtype=np.float64)
    make_continuous(arr, axis)
    return arr


def make_continuous(q: FloatArray, axis: int = -2) -> None:
    """Flip signs of ``q`` in place as :func:`continuous` does (``q`` is float64)."""
    arr = np.moveaxis(q, axis, 0)
    flip = np.einsum("i...c,i...c->i...", arr[1:], arr[:-1]) < 0.0
    if flip.any():
        arr[1:] *= np.cumprod(np.where(flip, -1.0, 1.0), axis=0)[..., None]


def resample(q: FloatArray, times: FloatArray, at: FloatArray) -> FloatArray:
    """Interpolate a continuous quaternion sequence on the sphere (piecewise slerp).

    Parameters
    ----------
    q : array, shape (n, 4)
        Sign-continuous unit quaternions (:func:`continuous`) at ``times``.
    times : array, shape (n,)
        Strictly increasing.
    at : array, shape (m,)
        Where to evaluate, within ``[times[0], times[-1]]``.

    Returns
    -------
    array, shape (m, 4)
    """
    j = np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 2)
    s = (at - times[j]) / (times[j + 1] - times[j])
    if len(times) <= len(at):
        # Each segment's step once (the same numbers as per sample).
        step = log(inverse_times(q[:-1], q[1:]))[j]
    else:
        step = log(inverse_times(q[j], q[j + 1]))
    return multiply(q[j], exp(s[:, None] * step))


def as_quaternions(x: Any, name: str) -> FloatArray:
    """Return orientations as unit quaternions ``(..., 4)``, scalar-last (x, y, z, w).

    Parameters
    ----------
    x : array-like, shape (..., 4) or (..., 3, 3)
        Unit quaternions (``x, y, z, w``) or rotation matrices.
    name : str
        Argument name used in error messages.

    Raises
    ------
    InvalidInput
        On another shape, a non-finite value, a quaternion whose norm differs from
        1 by more than :data:`UNIT_TOLERANCE`, or a matrix that is not a rotation
        (not orthonormal, or a reflection); the message names the first bad index.
    """
    arr = _checks._as_float_array(x, name)
    if arr.ndim >= 2 and arr.shape[-2:] == (3, 3):
        _checks.check_finite(arr, name)
        gram = np.einsum("...ji,...jk->...ik", arr, arr) - np.eye(3)
        error = np.abs(gram).max(axis=(-2, -1))
        bad = (error > UNIT_TOLERANCE) | (np.linalg.det(arr) <= 0.0)
        if bad.any():
            where = _index(bad)
            raise InvalidInput(
                f"{name} must be rotation matrices (orthonormal, det +1), got one "
                f"at index {where} that is not (|R^T R - I| = {error[where]:.3g}, "
                f"det {np.linalg.det(arr[where]):.6g})"
            )
        return from_matrix(arr)
    if arr.ndim == 0 or arr.shape[-1] != 4:
        raise InvalidInput(
            f"{name} must have shape (..., 4) (unit quaternions, scalar-last "
            f"x, y, z, w) or (..., 3, 3) (rotation matrices), got {arr.shape}"
        )
    norm = np.linalg.norm(arr, axis=-1)
    if not np.isfinite(norm).all():  # then so is not some component
        _checks.check_finite(arr, name)
    bad = np.abs(norm - 1.0) > UNIT_TOLERANCE
    if bad.any():
        where = _index(bad)
        raise InvalidInput(
            f"{name} must be unit quaternions (x, y, z, w), got norm "
            f"{norm[where]:.9g} at index {where}"
        )
    arr /= norm[..., None]  # a new array (_as_float_array)
    return arr


def _index(mask: npt.NDArray[np.bool_]) -> Any:
    flat = int(np.argmax(mask.reshape(-1)))
    where = np.unravel_index(flat, mask.shape)
    return tuple(int(i) for i in where) if len(where) != 1 else int(where[0])
