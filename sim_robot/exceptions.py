"""Exceptions raised by :mod:`sim_robot`.

Every failure the package raises on purpose derives from :class:`SimRobotError`, so
a caller can catch the simulator's errors without catching programming errors.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


class SimRobotError(Exception):
    """Base class of every error raised by :mod:`sim_robot`."""


class InvalidRobotInput(SimRobotError, ValueError):
    """An argument has the wrong shape, type, value or name.

    The message names the argument, what was expected and what came (and the valid
    options when a name lookup fails).
    """


class UnreachableError(SimRobotError):
    """Inverse kinematics found no configuration that reaches a point.

    Parameters
    ----------
    message : str
        Human-readable description naming the point and the residual.
    index : int or None
        Index of the first unreachable point in the path, ``None`` for a single
        point.
    point : array-like, shape (3,)
        The unreachable point, world frame [m].
    residual : float
        Distance from the best end-effector position found to ``point`` [m].
    """

    def __init__(
        self,
        message: str,
        *,
        index: int | None,
        point: npt.ArrayLike,
        residual: float,
    ) -> None:
        super().__init__(message)
        self.index = index
        self.point = np.array(point, dtype=np.float64)
        self.residual = float(residual)


class UnreachablePoseError(UnreachableError):
    """Inverse kinematics found no configuration that reaches a pose.

    The position part is that of :class:`UnreachableError` (``point``,
    ``residual`` [m]); the orientation adds the two attributes below.

    Parameters
    ----------
    message : str
        Human-readable description naming the pose and both residuals.
    index : int or None
        Index of the first unreachable pose in the path, ``None`` for one pose.
    point : array-like, shape (3,)
        The pose's position, world frame [m].
    residual : float
        Position residual of the best configuration found [m].
    orientation : array-like, shape (4,)
        The pose's orientation, unit quaternion ``(x, y, z, w)`` (scalar last).
    orientation_residual : float
        Rotation angle from the best orientation found to ``orientation`` [rad].
    """

    def __init__(
        self,
        message: str,
        *,
        index: int | None,
        point: npt.ArrayLike,
        residual: float,
        orientation: npt.ArrayLike,
        orientation_residual: float,
    ) -> None:
        super().__init__(message, index=index, point=point, residual=residual)
        self.orientation = np.array(orientation, dtype=np.float64)
        self.orientation_residual = float(orientation_residual)


class TimingError(SimRobotError):
    """A trajectory could not be timed within the limits (or a solver failed)."""


class InvalidTimingInput(TimingError, ValueError):
    """An argument has the wrong shape, type or value; the message names it."""
