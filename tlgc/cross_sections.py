"""Cross-sections of a generalized cylinder, one per directrix sample.

Notation: section ``i`` lies in the plane through the directrix point ``c_i``
spanned by the frame's normal ``n_i`` and binormal ``b_i``. A point of that plane
has local coordinates ``(x, y)`` with ``p = c_i + x n_i + y b_i``; the angle
``theta = atan2(y, x)``. Every section is star-shaped about its origin ``c_i``, so
the ray from ``c_i`` at angle ``theta`` leaves it exactly once, at the distance
``rho_i(theta)`` that :meth:`CrossSections.radius_at` answers for many rays at
once.

Three kinds (paper §3.2, §4.1.2):

* :class:`CircleSections` (a canal surface): ``rho_i(theta) = R_i``.
* :class:`EllipseSections`: semi-axes ``a_i >= b_i`` and the angle ``phi_i`` of the
  major axis; ``rho = 1 / sqrt((cos(theta - phi)/a)^2 + (sin(theta - phi)/b)^2)``.
* :class:`SplineSections`: a closed C2 cubic spline through the vertices of the
  convex hull of the effective points, with centripetal breaks (paper eq. 7);
  see :mod:`tlgc.spline_sections`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, Literal, Protocol, TypeAlias

import numpy as np
import numpy.typing as npt

from tlgc.spline_sections import KNOTS_PER_PIECE, SplineSections, direction

__all__ = [
    "KNOTS_PER_PIECE",
    "SECTION_KINDS",
    "SECTION_TYPES",
    "CircleSections",
    "CrossSections",
    "EllipseSections",
    "SectionKind",
    "SplineSections",
    "boundary_points",
    "radius",
    "sections_from_arrays",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
SectionKind: TypeAlias = Literal["circle", "ellipse", "spline"]
SECTION_KINDS: tuple[SectionKind, ...] = ("circle", "ellipse", "spline")

_TWO_PI = 2.0 * np.pi


class CrossSections(Protocol):
    """What every kind of cross-section answers."""

    kind: ClassVar[str]

    @property
    def n_sections(self) -> int:
        """Number of sections (one per directrix sample)."""
        ...

    def radius_at(self, index: IntArray, theta: FloatArray) -> FloatArray:
        """Distance from ``c_i`` to the boundary along angle ``theta``.

        Parameters
        ----------
        index : array of int, shape (...)
            Section indices.
        theta : array, shape (...)
            Angles in the (n, b) plane, [rad].

        Returns
        -------
        rho : array, shape (...)
            Boundary distance, [m].
        """
        ...

    def radius_toward(
        self, index: IntArray, x: FloatArray, y: FloatArray
    ) -> FloatArray:
        """Distance from ``c_i`` to the boundary along the direction of ``(x, y)``.

        :meth:`radius_at` at ``arctan2(y, x)`` to round-off, without the angle
        (a zero vector: angle 0). ``index``, ``x`` and ``y`` broadcast; the
        result has their broadcast shape, [m].
        """
        ...

    def radius_grid(self, theta: FloatArray) -> FloatArray:
        """``rho_i(theta_j)`` for every angle and every section.

        The same numbers as :meth:`radius_at` on the broadcast grid (to the
        bit), computed without gathering per-element indices.

        Parameters
        ----------
        theta : array, shape (k,)
            Angles in the (n, b) plane, [rad].

        Returns
        -------
        rho : array, shape (k, n_sections)
            Boundary distance, [m].
        """
        ...

    def max_radius(self) -> FloatArray:
        """Largest boundary distance of each section, shape (n_sections,), [m]."""
        ...

    def select(self, rows: slice | IntArray) -> CrossSections:
        """Return the sections at ``rows`` (used to trim a model)."""
        ...

    def scaled(self, factor: FloatArray) -> CrossSections:
        """Return the sections scaled about their origins by ``factor`` (n,)."""
        ...

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Return the arrays that define the sections (for the file format)."""
        ...


def radius(sections: CrossSections, theta: FloatArray) -> FloatArray:
    """Return ``rho_i(theta)`` for angles of shape (n_sections, ...)."""
    index = np.broadcast_to(
        np.arange(sections.n_sections).reshape((-1,) + (1,) * (theta.ndim - 1)),
        theta.shape,
    )
    return sections.radius_at(index, theta)


def boundary_points(sections: CrossSections, n_samples: int = 64) -> FloatArray:
    """Local boundary points at ``n_samples`` equally spaced angles.

    Returns
    -------
    array, shape (n_sections, n_samples, 2)
        ``(x, y)`` in each section's (n, b) plane, [m].
    """
    theta = np.linspace(0.0, _TWO_PI, n_samples, endpoint=False)
    th = np.broadcast_to(theta, (sections.n_sections, n_samples))
    rho = radius(sections, th)
    return np.stack((rho * np.cos(th), rho * np.sin(th)), axis=-1)


# Elements per block of a grid evaluation (a few arrays that fit in the cache).
_CHUNK = 16384


def _frozen(*arrays: np.ndarray) -> None:
    for arr in arrays:
        arr.setflags(write=False)


@dataclass(frozen=True)
class CircleSections:
    """Circular sections: a canal surface.

    Attributes
    ----------
    radii : array, shape (n_sections,)
        Radius ``R_i`` of each section, [m].
    """

    kind: ClassVar[str] = "circle"
    radii: FloatArray

    def __post_init__(self) -> None:
        _frozen(self.radii)

    @property
    def n_sections(self) -> int:
        """Number of sections."""
        return len(self.radii)

    def radius_at(self, index: IntArray, theta: FloatArray) -> FloatArray:
        """Distance to the boundary: ``R_i`` whatever the angle."""
        return np.asarray(self.radii[index], dtype=np.float64)

    def radius_toward(
        self, index: IntArray, x: FloatArray, y: FloatArray
    ) -> FloatArray:
        """``R_i`` whatever the direction (the broadcast shape)."""
        rho = self.radii[index]
        shape = np.broadcast_shapes(rho.shape, np.shape(x), np.shape(y))
        return rho if rho.shape == shape else np.broadcast_to(rho, shape).copy()

    def radius_grid(self, theta: FloatArray) -> FloatArray:
        """``R_i`` for every angle, shape (k, n_sections)."""
        return np.tile(self.radii, (len(theta), 1))

    def max_radius(self) -> FloatArray:
        """Radius of each section."""
        return self.radii

    def select(self, rows: slice | IntArray) -> CircleSections:
        """Return the sections at ``rows``."""
        return CircleSections(self.radii[rows].copy())

    def scaled(self, factor: FloatArray) -> CircleSections:
        """Return the sections scaled by ``factor``."""
        return CircleSections(self.radii * factor)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Return the defining arrays."""
        return {"radii": self.radii}


@dataclass(frozen=True)
class EllipseSections:
    """Elliptical sections centred on the directrix.

    Attributes
    ----------
    semi_axes : array, shape (n_sections, 2)
        Semi-major and semi-minor axis ``(a_i, b_i)``, ``a_i >= b_i > 0``, [m].
    angle : array, shape (n_sections,)
        Angle of the major axis in the (n, b) plane, [rad].
    """

    kind: ClassVar[str] = "ellipse"
    semi_axes: FloatArray
    angle: FloatArray

    def __post_init__(self) -> None:
        _frozen(self.semi_axes, self.angle)

    @property
    def n_sections(self) -> int:
        """Number of sections."""
        return len(self.angle)

    def radius_at(self, index: IntArray, theta: FloatArray) -> FloatArray:
        """Distance to the ellipse along ``theta``, in closed form."""
        delta = theta - self.angle[index]
        a = self.semi_axes[index, 0]
        b = self.semi_axes[index, 1]
        return np.asarray(
            1.0 / np.sqrt((np.cos(delta) / a) ** 2 + (np.sin(delta) / b) ** 2),
            dtype=np.float64,
        )

    def radius_toward(
        self, index: IntArray, x: FloatArray, y: FloatArray
    ) -> FloatArray:
        """Distance to the ellipse along the direction of ``(x, y)``, without angles.

        ``rho = |l| / sqrt((u / a)^2 + (v / b)^2)`` for ``l = (x, y)`` and its
        coordinates ``(u, v)`` along the axes: :meth:`radius_at` at
        ``arctan2(y, x)`` to round-off, with no arctangent, cosine or sine.
        """
        x, y, length = direction(np.asarray(x, dtype=np.float64), np.asarray(y))
        ca, sa, cb, sb = (row[index] for row in self._axis_rows)
        u = x * ca
        u += y * sa
        v = y * cb
        v -= x * sb
        u *= u
        v *= v
        u += v
        return np.asarray(length / np.sqrt(u), dtype=np.float64)

    @cached_property
    def _axis_rows(self) -> FloatArray:
        """Rows ``cos/a, sin/a, cos/b, sin/b`` of the major axis' angle, (4, n)."""
        c, s = np.cos(self.angle), np.sin(self.angle)
        a, b = self.semi_axes[:, 0], self.semi_axes[:, 1]
        rows = np.stack((c / a, s / a, c / b, s / b))
        rows.setflags(write=False)
        return rows

    def radius_grid(self, theta: FloatArray) -> FloatArray:
        """Distance to every ellipse along each angle, shape (k, n_sections)."""
        theta = np.asarray(theta, dtype=np.float64)
        out = np.empty((len(theta), self.n_sections))
        a, b = self.semi_axes[:, 0], self.semi_axes[:, 1]
        rows = max(1, _CHUNK // max(self.n_sections, 1))
        for lo in range(0, len(theta), rows):
            delta = theta[lo : lo + rows, None] - self.angle
            out[lo : lo + rows] = 1.0 / np.sqrt(
                (np.cos(delta) / a) ** 2 + (np.sin(delta) / b) ** 2
            )
        return out

    def max_radius(self) -> FloatArray:
        """Semi-major axis of each section."""
        return np.asarray(self.semi_axes[:, 0], dtype=np.float64)

    def select(self, rows: slice | IntArray) -> EllipseSections:
        """Return the sections at ``rows``."""
        return EllipseSections(self.semi_axes[rows].copy(), self.angle[rows].copy())

    def scaled(self, factor: FloatArray) -> EllipseSections:
        """Return the sections scaled by ``factor``."""
        return EllipseSections(self.semi_axes * factor[:, None], self.angle.copy())

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Return the defining arrays."""
        return {"semi_axes": self.semi_axes, "angle": self.angle}


SECTION_TYPES: dict[
    str, type[CircleSections] | type[EllipseSections] | type[SplineSections]
] = {
    "circle": CircleSections,
    "ellipse": EllipseSections,
    "spline": SplineSections,
}


def sections_from_arrays(kind: str, arrays: dict[str, np.ndarray]) -> CrossSections:
    """Rebuild sections of ``kind`` from :meth:`CrossSections.to_arrays` output."""
    cls = SECTION_TYPES[kind]
    return cls(**{k: np.array(v) for k, v in arrays.items()})  # type: ignore[arg-type]
