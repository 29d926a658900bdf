"""Input validators of :mod:`sim_robot`: the only place inputs are converted.

Each validator converts its argument and returns a new float64 array (or float),
or raises naming the argument, what was expected and what came. Internal code
trusts its inputs. The robot modules (models, dynamics, IK) raise
:class:`~sim_robot.exceptions.InvalidRobotInput`, the timing modules (limits,
trajectories, moves, path timing) :class:`~sim_robot.exceptions.InvalidTimingInput`;
both are ``ValueError``, and the shared validators take the class as ``error``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from sim_robot.exceptions import InvalidRobotInput, InvalidTimingInput

FloatArray = npt.NDArray[np.float64]
InputError = type[InvalidRobotInput] | type[InvalidTimingInput]

# Allowed deviation of a quaternion's norm from 1: float32 round-off on the wire,
# far below any rotation that matters.
UNIT_TOLERANCE = 1e-6


def readonly(arr: FloatArray) -> FloatArray:
    """Mark ``arr`` read-only in place and return it (for frozen values)."""
    arr.setflags(write=False)
    return arr


def check_finite(
    arr: FloatArray, name: str, *, error: InputError = InvalidRobotInput
) -> None:
    """Raise if ``arr`` holds NaN or inf, naming the first bad index.

    Parameters
    ----------
    arr : ndarray
        Array to check.
    name : str
        Argument name used in the message.
    error : type
        The exception class to raise.

    Raises
    ------
    InvalidRobotInput or InvalidTimingInput
        If any entry is NaN or infinite.
    """
    bad = ~np.isfinite(arr)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise error(f"{name} must be finite, got {arr[first]} at index {first}")


def as_array(x: Any, name: str, *, error: InputError = InvalidRobotInput) -> FloatArray:
    """Return ``x`` as a new finite float64 array of any shape.

    Raises
    ------
    InvalidRobotInput or InvalidTimingInput
        (``error``) on values that are not numbers or not finite.
    """
    try:
        arr = np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be an array of numbers, got {x!r:.80}") from exc
    check_finite(arr, name, error=error)
    return arr


def as_vector(
    x: npt.ArrayLike, size: int, name: str, *, error: InputError = InvalidRobotInput
) -> FloatArray:
    """Return ``x`` as a finite float64 vector of shape ``(size,)``.

    Parameters
    ----------
    x : array-like, shape (size,)
        Values to convert.
    size : int
        Expected length.
    name : str
        Argument name used in messages.
    error : type
        The exception class to raise.

    Returns
    -------
    ndarray, shape (size,)
        A new float64 array.

    Raises
    ------
    InvalidRobotInput or InvalidTimingInput
        On a wrong shape or a non-finite value.
    """
    arr = as_array(x, name, error=error)
    if arr.shape != (size,):
        raise error(f"{name} must have shape ({size},), got {arr.shape}")
    return arr


def as_row(x: npt.ArrayLike, size: int, name: str) -> FloatArray:
    """Return a finite ``(size,)`` vector as one row, shape (1, size).

    A cheap check for the simulator's per-step API; on failure :func:`as_vector`
    raises with its message.

    Raises
    ------
    InvalidRobotInput
        On a wrong shape or a non-finite value.
    """
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        arr = as_vector(x, size, name)
    # A NaN or inf anywhere makes the sum non-finite (an overflow only costs
    # the full check).
    if arr.shape != (size,) or not math.isfinite(sum(arr.tolist())):
        arr = as_vector(x, size, name)
    return arr[None]


def as_rows(x: npt.ArrayLike, n: int | None, size: int, name: str) -> FloatArray:
    """Return ``x`` as a finite ``(n, size)`` float64 array (any ``n >= 1`` if None).

    Raises
    ------
    InvalidRobotInput
        On a wrong shape or a non-finite value.
    """
    arr = as_array(x, name)
    rows = "n_steps" if n is None else str(n)
    wrong = arr.ndim != 2 or arr.shape[1] != size or arr.shape[0] < 1
    if wrong or (n is not None and arr.shape[0] != n):
        raise InvalidRobotInput(
            f"{name} must have shape ({rows}, {size}), got {arr.shape}"
        )
    return arr


def _transposed_hint(shape: tuple[int, ...], width: int, name: str) -> str:
    """Return a hint for a ``(width, n)`` array given where rows were expected."""
    if len(shape) == 2 and shape[0] == width and shape[1] != width:
        return f" (it looks transposed: points are rows, pass {name}.T)"
    return ""


def as_points(x: npt.ArrayLike, name: str) -> FloatArray:
    """Return ``x`` as a finite float64 array of shape ``(n_points, 3)``.

    Parameters
    ----------
    x : array-like, shape (n_points, 3)
        Points as rows, world frame [m]; ``n_points >= 1``.
    name : str
        Argument name used in messages.

    Returns
    -------
    ndarray, shape (n_points, 3)
        A new float64 array.

    Raises
    ------
    InvalidRobotInput
        On a wrong shape (a transposed ``(3, n)`` array is named as such), no
        points, or a non-finite value.
    """
    arr = as_array(x, name)
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1:
        raise InvalidRobotInput(
            f"{name} must have shape (n_points, 3) with n_points >= 1, "
            f"got {arr.shape}{_transposed_hint(arr.shape, 3, 'x')}"
        )
    return arr


def as_quaternions(x: npt.ArrayLike, n: int | None, name: str) -> FloatArray:
    """Return unit quaternions ``(x, y, z, w)`` (scalar last) as ``(n, 4)`` float64.

    Parameters
    ----------
    x : array-like, shape (n, 4)
        Quaternions as rows, scalar last; each of norm 1 within
        :data:`UNIT_TOLERANCE` (they are renormalised exactly).
    n : int or None
        Expected number of rows (any ``n >= 1`` if None).
    name : str
        Argument name used in messages.

    Returns
    -------
    ndarray, shape (n, 4)
        A new float64 array of unit quaternions.

    Raises
    ------
    InvalidRobotInput
        On a wrong shape, a non-finite value or a quaternion that is not unit
        (naming its row and norm).
    """
    arr = as_array(x, name)
    rows = "n" if n is None else str(n)
    wrong = arr.ndim != 2 or arr.shape[1] != 4 or arr.shape[0] < 1
    if wrong or (n is not None and arr.shape[0] != n):
        raise InvalidRobotInput(
            f"{name} must have shape ({rows}, 4) (quaternions x, y, z, w), "
            f"got {arr.shape}{_transposed_hint(arr.shape, 4, name)}"
        )
    norms = np.linalg.norm(arr, axis=1)
    bad = np.abs(norms - 1.0) > UNIT_TOLERANCE
    if bad.any():
        i = int(np.argmax(bad))
        raise InvalidRobotInput(
            f"{name}[{i}] must be a unit quaternion (x, y, z, w), got norm "
            f"{norms[i]:.6g}"
        )
    out: FloatArray = arr / norms[:, None]
    return out


def as_quaternion(x: npt.ArrayLike, name: str) -> FloatArray:
    """Return one unit quaternion ``(x, y, z, w)`` (scalar last) as ``(4,)`` float64.

    Raises
    ------
    InvalidRobotInput
        On a wrong shape, a non-finite value or a norm farther from 1 than
        :data:`UNIT_TOLERANCE`, naming ``name``.
    """
    arr = as_vector(x, 4, name)
    norm = float(np.linalg.norm(arr))
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        raise InvalidRobotInput(
            f"{name} must be a unit quaternion (x, y, z, w), got norm {norm:.6g}"
        )
    out: FloatArray = arr / norm
    return out


def as_joint_path(path: npt.ArrayLike, ndof: int) -> FloatArray:
    """Return a joint path as a finite float array of shape (n_points >= 2, ndof).

    Raises
    ------
    InvalidTimingInput
        On non-numbers, a non-finite value or a wrong shape (with a hint when
        the path looks transposed).
    """
    q = as_array(path, "path", error=InvalidTimingInput)
    if q.ndim != 2 or q.shape[0] < 2 or q.shape[1] != ndof:
        raise InvalidTimingInput(
            f"path must have shape (n_points >= 2, {ndof}), got {q.shape}"
            f"{_transposed_hint(q.shape, ndof, 'path')}"
        )
    return q


def check_within(
    q: FloatArray, lower: FloatArray, upper: FloatArray, name: str, tol: float = 1e-9
) -> None:
    """Raise if ``q`` lies outside ``[lower, upper]`` by more than ``tol``.

    Parameters
    ----------
    q, lower, upper : ndarray, shape (n,)
        Values and bounds, same units.
    name : str
        Argument name used in the message.
    tol : float
        Allowed excess, same units as ``q``.

    Raises
    ------
    InvalidRobotInput
        Naming the first joint outside its limits.
    """
    bad = (q < lower - tol) | (q > upper + tol)
    if bad.any():
        j = int(np.argmax(bad))
        raise InvalidRobotInput(
            f"{name}[{j}] = {q[j]:.6g} is outside the joint limits "
            f"[{lower[j]:.6g}, {upper[j]:.6g}]"
        )


def as_sample_period(sample_period: float) -> float:
    """Return ``sample_period`` [s] as a float; raise unless it is finite and > 0.

    Raises
    ------
    InvalidTimingInput
        Naming ``sample_period``.
    """
    try:
        period = float(sample_period)
    except (TypeError, ValueError) as exc:
        raise InvalidTimingInput(
            f"sample_period must be a number, got {sample_period!r:.80}"
        ) from exc
    if not (math.isfinite(period) and period > 0.0):
        raise InvalidTimingInput(
            f"sample_period must be finite and > 0 s, got {sample_period}"
        )
    return period
