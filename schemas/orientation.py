"""Orientations on the wire: unit quaternions, scalar-last ``(x, y, z, w)``.

The order is ROS's (``geometry_msgs/Quaternion``), Foxglove's and scipy's
(``Rotation.as_quat()``). One orientation travels as a named
:class:`Quaternion` (``{"x": 0, "y": 0, "z": 0, "w": 1}``), so that no client
has to guess the order; a sequence of them (a demonstration's, a
reproduction's) travels as :data:`Quaternions`, an ``(n, 4)`` float
:class:`~schemas.base.Array` whose columns are ``x, y, z, w``, as positions
travel as ``(n, 3)``. ``q`` and ``-q`` are the same rotation; neither form
fixes the sign.

A quaternion is unit when its norm is within :data:`NORM_TOLERANCE` of 1 (the
float32 rounding of a normalised quaternion is about 1e-7).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any, Final

from pydantic import AfterValidator, Field, model_validator

from schemas.base import Array, Model, shaped

__all__ = ["NORM_TOLERANCE", "Quaternion", "Quaternions"]

NORM_TOLERANCE: Final = 1e-6


class Quaternion(Model):
    """A unit quaternion, scalar-last ``(x, y, z, w)``, as ROS, Foxglove and scipy.

    On the wire a map ``{"x", "y", "z", "w"}``; a bare list of four numbers is
    refused, because its order is the ambiguity the names remove.

    Attributes
    ----------
    x, y, z : float
        The vector part, ``sin(angle / 2) * axis``.
    w : float
        The scalar part, ``cos(angle / 2)``.
    """

    x: float
    y: float
    z: float
    w: float

    @model_validator(mode="before")
    @classmethod
    def _named(cls, data: Any) -> Any:
        if isinstance(data, list | tuple):
            raise ValueError(
                f"a quaternion is a map {{x, y, z, w}} (scalar-last), got a list of "
                f"{len(data)} numbers, whose order is ambiguous"
            )
        return data

    @model_validator(mode="after")
    def _check_unit(self) -> Quaternion:
        norm = math.sqrt(self.x**2 + self.y**2 + self.z**2 + self.w**2)
        if abs(norm - 1.0) > NORM_TOLERANCE:
            raise ValueError(
                f"quaternion (x, y, z, w) must have norm 1, got {norm:.9g}"
            )
        return self

    @classmethod
    def identity(cls) -> Quaternion:
        """Return the identity rotation ``(0, 0, 0, 1)``."""
        return cls(x=0.0, y=0.0, z=0.0, w=1.0)

    @classmethod
    def from_xyzw(cls, xyzw: Sequence[float]) -> Quaternion:
        """Return the quaternion of four numbers in scalar-last order.

        Parameters
        ----------
        xyzw : sequence of 4 float
            ``(x, y, z, w)``, unit norm (as ``Rotation.as_quat()`` gives).

        Returns
        -------
        Quaternion

        Raises
        ------
        ValueError
            If there are not four numbers (a :class:`pydantic.ValidationError`
            when they are not finite or not unit).
        """
        if len(xyzw) != 4:
            raise ValueError(
                f"a quaternion needs 4 numbers (x, y, z, w), got {len(xyzw)}"
            )
        x, y, z, w = (float(c) for c in xyzw)
        return cls(x=x, y=y, z=z, w=w)

    @property
    def xyzw(self) -> tuple[float, float, float, float]:
        """The four numbers in scalar-last order ``(x, y, z, w)``."""
        return (self.x, self.y, self.z, self.w)


def _unit_rows(value: Array) -> Array:
    import numpy as np

    if value.shape[0] == 0:
        return value
    norms = np.linalg.norm(value.to_numpy().astype(np.float64), axis=-1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > NORM_TOLERANCE)
    if bad.size:
        raise ValueError(
            f"quaternion {int(bad[0])} (x, y, z, w) must have norm 1, got "
            f"{norms[bad[0]]:.9g} ({bad.size} of {norms.size} are not unit)"
        )
    return value


Quaternions = Annotated[
    Array,
    shaped((None, 4)),
    AfterValidator(_unit_rows),
    Field(
        description="float array, shape (n, 4): unit quaternions, scalar-last "
        "(x, y, z, w) as ROS, Foxglove and scipy"
    ),
]
"""A float :class:`~schemas.base.Array` ``(n, 4)``: unit quaternions ``x, y, z, w``."""
