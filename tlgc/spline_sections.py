"""Closed cubic-spline cross-sections, star-shaped about the directrix (paper eq. 7).

Notation: piece ``k`` of section ``i`` is ``y(s) = sum_d coefs[i, k, d] s^d`` for
``s`` in ``[0, h_k]``, ``h_k = breaks[i, k+1] - breaks[i, k]``, in the section's
(n, b) plane, [m]; the loop runs counter-clockwise. Each piece is split into
:data:`KNOTS_PER_PIECE` equal parameter steps (the *knots*), whose polar angles
relative to the first break point form the *knot table*. The ray at angle
``theta`` crosses the loop where ``g(s) = d x y(s)`` vanishes, ``d = (cos theta,
sin theta)``; the table brackets the crossing within one knot step, and a few
Newton steps on the piece's cubic reach round-off. ``rho(theta) = d . y(s)``
(:mod:`tlgc._spline_rays` solves many rays at once).
"""

from __future__ import annotations

from functools import cached_property
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from tlgc import _spline, _spline_rays
from tlgc._spline_rays import KNOTS_PER_PIECE

__all__ = ["KNOTS_PER_PIECE", "SplineSections"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

_TWO_PI = 2.0 * np.pi
# A 2x2 map this close (relative) to a rotation and a scale is one.
_SIMILAR = 1e-12
# Loops per block of the knot table.
_TABLE_BLOCK = 256


def direction(
    x: FloatArray, y: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``x, y`` and their length ``|(x, y)|``, a zero vector taken as ``(1, 0)``.

    As ``arctan2(0, 0) = 0``: a section's radius toward a zero vector is its
    radius at angle 0, a finite number.
    """
    length = np.sqrt(x * x + y * y)  # hypot is ten times slower
    zero = length == 0.0
    if zero.any():
        x = np.where(zero, 1.0, x)
        length = np.where(zero, 1.0, length)
    return x, y, length


def _wrap(angle: FloatArray) -> FloatArray:
    """``np.mod(angle, 2 pi)`` to the bit for angles in [-2 pi, 2 pi], cheaply."""
    out = angle + (angle < 0.0) * _TWO_PI
    top = angle >= _TWO_PI
    return np.where(top, angle - _TWO_PI, out) if top.any() else out


def _knot_table(
    breaks: FloatArray, coefs: FloatArray, counts: IntArray
) -> tuple[FloatArray, FloatArray]:
    """Knot table (n, m_max * KNOTS_PER_PIECE + 1) and start angles (n,) of loops.

    In blocks of :data:`_TABLE_BLOCK` loops, whose temporaries stay in the cache
    and are recycled by the allocator (fresh megabytes would fault in page by
    page); every loop's numbers are the same whatever the blocks.
    """
    n_sections, m_max = coefs.shape[:2]
    table = np.empty((n_sections, m_max * KNOTS_PER_PIECE + 1))
    start = np.empty(n_sections)
    for lo in range(0, n_sections, _TABLE_BLOCK):
        part = slice(lo, lo + _TABLE_BLOCK)
        table[part], start[part] = _knot_block(breaks[part], coefs[part], counts[part])
    return table, start


def _knot_block(
    breaks: FloatArray, coefs: FloatArray, counts: IntArray
) -> tuple[FloatArray, FloatArray]:
    """:func:`_knot_table` of one block of loops."""
    n_sections, m_max = coefs.shape[:2]
    start = np.arctan2(coefs[:, 0, 0, 1], coefs[:, 0, 0, 0])
    frac = np.arange(KNOTS_PER_PIECE) / KNOTS_PER_PIECE
    length = np.diff(breaks, axis=1)
    by_axis = [[coefs[:, :, d, axis] for d in range(4)] for axis in (0, 1)]
    angles = np.empty((n_sections, m_max, KNOTS_PER_PIECE))
    # Knot 0 of a piece is its first break point, the constant coefficients.
    angles[:, :, 0] = np.arctan2(by_axis[1][0], by_axis[0][0])
    for j in range(1, KNOTS_PER_PIECE):
        s = length * frac[j]
        x, y = (a0 + s * (a1 + s * (a2 + s * a3)) for a0, a1, a2, a3 in by_axis)
        angles[:, :, j] = np.arctan2(y, x)
    flat = angles.reshape(n_sections, -1)
    flat -= start[:, None]
    rel = _wrap(flat)
    rel[:, 0] = 0.0
    table = np.empty((n_sections, m_max * KNOTS_PER_PIECE + 1))
    table[:, -1] = _TWO_PI
    if counts.min(initial=m_max) == m_max:
        table[:, :-1] = rel
    else:
        used = np.arange(m_max * KNOTS_PER_PIECE) < (counts * KNOTS_PER_PIECE)[:, None]
        table[:, :-1] = np.where(used, rel, _TWO_PI)
    return table, start


class SplineSections:
    """Closed cubic-spline sections, star-shaped about the directrix.

    See the module notes for the pieces and the knot table. Frozen: the
    attributes cannot be rebound and their arrays are read-only.

    Attributes
    ----------
    breaks : array, shape (n_sections, m_max + 1)
        Break parameters of each loop, padded with its last break.
    coefs : array, shape (n_sections, m_max, 4, 2)
        Local power-basis coefficients of each piece, [m].
    n_pieces : array of int, shape (n_sections,)
        Pieces (= vertices) of each loop, at least 3.
    knot_angles : array, shape (n_sections, m_max * KNOTS_PER_PIECE + 1)
        Polar angle of each knot relative to the first break point, increasing
        from 0 to 2 pi, padded with 2 pi. Sections made by :meth:`transformed`
        build it on first use (a generalization that is not reproduced from
        never needs it).
    start_angle : array, shape (n_sections,)
        Polar angle of the first break point, [rad].
    """

    kind: ClassVar[str] = "spline"
    breaks: FloatArray
    coefs: FloatArray
    n_pieces: IntArray
    start_angle: FloatArray
    _pending: tuple[FloatArray | None, IntArray] | None

    def __init__(
        self,
        breaks: FloatArray,
        coefs: FloatArray,
        n_pieces: IntArray,
        knot_angles: FloatArray,
        start_angle: FloatArray,
    ) -> None:
        self._set(breaks, coefs, n_pieces, start_angle)
        knot_angles.setflags(write=False)
        self.__dict__["knot_angles"] = knot_angles

    def _set(
        self,
        breaks: FloatArray,
        coefs: FloatArray,
        n_pieces: IntArray,
        start_angle: FloatArray,
        pending: tuple[FloatArray | None, IntArray] | None = None,
    ) -> None:
        for arr in (breaks, coefs, n_pieces, start_angle):
            arr.setflags(write=False)
        self.__dict__.update(
            breaks=breaks,
            coefs=coefs,
            n_pieces=n_pieces,
            start_angle=start_angle,
            _pending=pending,
        )

    @classmethod
    def _table_pending(
        cls,
        breaks: FloatArray,
        coefs: FloatArray,
        n_pieces: IntArray,
        start_angle: FloatArray,
        pending: tuple[FloatArray | None, IntArray],
    ) -> SplineSections:
        """Sections whose knot table is built on first use.

        ``pending`` is ``(table, rows)``: the table is ``table`` with ``rows``
        rebuilt from the pieces (``table`` is ``None`` when every row is).
        """
        out = cls.__new__(cls)
        out._set(breaks, coefs, n_pieces, start_angle, pending)
        return out

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"SplineSections is frozen: cannot assign {name!r}")

    def __repr__(self) -> str:
        return (
            f"SplineSections(n_sections={self.n_sections}, m_max={self.coefs.shape[1]})"
        )

    @cached_property
    def knot_angles(self) -> FloatArray:
        """The knot table (see the class notes), built on first use if pending."""
        assert self._pending is not None  # else the table was given
        base, rows = self._pending
        if base is None:
            table = _knot_table(self.breaks, self.coefs, self.n_pieces)[0]
        else:
            table = base.copy()
            table[rows] = _knot_table(
                self.breaks[rows], self.coefs[rows], self.n_pieces[rows]
            )[0]
        table.setflags(write=False)
        return table

    @classmethod
    def from_loops(cls, vertices: FloatArray, counts: IntArray) -> SplineSections:
        """Fit sections through counter-clockwise vertex loops sorted by polar angle.

        Parameters
        ----------
        vertices : array, shape (n_sections, m_max, 2)
            Loop vertices; the first ``counts[i]`` of row ``i`` are used.
        counts : array of int, shape (n_sections,)
            Vertices per loop, at least 3.
        """
        breaks, coefs = _spline.periodic_splines(vertices, counts)
        table, start = _knot_table(breaks, coefs, counts)
        return cls(breaks, coefs, counts.astype(np.intp), table, start)

    def transformed(
        self, linear: FloatArray, factor: FloatArray | None = None
    ) -> SplineSections:
        """Return the image of each loop under its own linear map, exactly.

        The pieces are mapped coefficient by coefficient (same breaks). A knot
        keeps its parameter, so under a rotation and a scale (a similarity, the
        common case) the knot table stays as it is and the start angle turns;
        under any other map the table is that of the mapped knots, built on
        first use.

        Parameters
        ----------
        linear : array, shape (n_sections, 2, 2)
            Map ``A_i`` of section ``i``'s (n, b) plane, ``det A_i > 0``.
        factor : array, shape (n_sections,), optional
            Then scaled by ``factor`` as :meth:`scaled` does (the same pieces).

        Returns
        -------
        SplineSections
            ``y'(s) = A_i y(s)`` for every piece of section ``i``.
        """
        a, b = linear[:, 0, 0, None, None], linear[:, 0, 1, None, None]
        c, d = linear[:, 1, 0, None, None], linear[:, 1, 1, None, None]
        cx, cy = self.coefs[..., 0], self.coefs[..., 1]
        coefs = np.empty_like(self.coefs)
        term = np.empty(cx.shape)
        for axis, (p, q) in enumerate(((a, b), (c, d))):
            # p x + q y, summed in that order.
            out = coefs[..., axis]
            np.multiply(p, cx, out=out)
            np.multiply(q, cy, out=term)
            out += term
        a, b, c, d = a[:, 0, 0], b[:, 0, 0], c[:, 0, 0], d[:, 0, 0]
        start = np.mod(self.start_angle + np.arctan2(c - b, a + d) + np.pi, _TWO_PI)
        start -= np.pi
        size = np.abs(linear).sum(axis=(1, 2))
        skew = np.flatnonzero(np.abs(a - d) + np.abs(b + c) > _SIMILAR * size)
        if factor is not None:
            coefs *= factor[:, None, None, None]
        if len(skew) == 0:
            return SplineSections(
                self.breaks, coefs, self.n_pieces, self.knot_angles, start
            )
        # The table's start angle: the first break point's (as the table's).
        base: FloatArray | None = None
        if len(skew) == self.n_sections:
            start = np.arctan2(coefs[:, 0, 0, 1], coefs[:, 0, 0, 0])
        else:
            base = self.knot_angles
            first = coefs[skew, 0, 0]
            start[skew] = np.arctan2(first[:, 1], first[:, 0])
        return SplineSections._table_pending(
            self.breaks, coefs, self.n_pieces, start, (base, skew)
        )

    @property
    def n_sections(self) -> int:
        """Number of sections."""
        return len(self.n_pieces)

    def radius_at(self, index: IntArray, theta: FloatArray) -> FloatArray:
        """Distance to the spline along ``theta``, by Newton steps from the table."""
        index, theta = np.broadcast_arrays(
            np.asarray(index, dtype=np.intp), np.asarray(theta, dtype=np.float64)
        )
        rel = np.mod(theta - self.start_angle[index], _TWO_PI)
        return _spline_rays.solve(
            self._tables, index, rel, np.cos(theta), np.sin(theta)
        )

    def radius_toward(
        self, index: IntArray, x: FloatArray, y: FloatArray
    ) -> FloatArray:
        """Distance to the spline along the direction of ``(x, y)``.

        :meth:`radius_at` at ``arctan2(y, x)`` to round-off, without the cosine
        and sine: the direction is ``(x, y) / |(x, y)|`` (:func:`direction`).
        """
        index, x, y = np.broadcast_arrays(
            np.asarray(index, dtype=np.intp),
            np.asarray(x, dtype=np.float64),
            np.asarray(y, dtype=np.float64),
        )
        x, y, length = direction(x, y)
        rel = np.arctan2(y, x) - self.start_angle[index]
        # Both angles in [-pi, pi] (as every fit and map makes them): their
        # difference is within a turn either way.
        rel = _wrap(rel) if self._starts_within_half_turn else np.mod(rel, _TWO_PI)
        return _spline_rays.solve(self._tables, index, rel, x / length, y / length)

    def radius_grid(self, theta: FloatArray) -> FloatArray:
        """``rho_i(theta_j)`` for every angle and section, shape (k, n_sections).

        The same numbers as :meth:`radius_at` on the broadcast grid; the cosine
        and sine are taken once per angle, and the sections are solved in
        blocks whose pieces stay in the cache.
        """
        return _spline_rays.solve_grid(self._tables, theta)

    @cached_property
    def _starts_within_half_turn(self) -> bool:
        return bool(np.abs(self.start_angle).max(initial=0.0) <= np.pi)

    @cached_property
    def _tables(self) -> _spline_rays.RayTables:
        return _spline_rays.RayTables.of(
            self.breaks, self.coefs, self.n_pieces, self.knot_angles, self.start_angle
        )

    def max_radius(self) -> FloatArray:
        """Largest distance of each loop from its origin (sampled finely)."""
        s = np.linspace(0.0, 1.0, 9)
        length = np.diff(self.breaks, axis=1)
        pts = _spline.evaluate(
            self.coefs[:, :, None], length[:, :, None] * s[None, None, :]
        )
        return np.asarray(
            np.linalg.norm(pts, axis=-1).max(axis=(1, 2)), dtype=np.float64
        )

    def select(self, rows: slice | IntArray) -> SplineSections:
        """Return the sections at ``rows``.

        A range of rows shares the (read-only) arrays and keeps the ray tables
        already built for these sections (their rows, as a fresh build would
        make them).
        """
        out = SplineSections(
            self.breaks[rows],
            self.coefs[rows],
            self.n_pieces[rows],
            self.knot_angles[rows],
            self.start_angle[rows],
        )
        if "_tables" in self.__dict__ and isinstance(rows, slice):
            lo, hi, step = rows.indices(self.n_sections)
            tables = self._tables.rows(lo, max(hi, lo)) if step == 1 else None
            if tables is not None:
                out.__dict__["_tables"] = tables
        return out

    def scaled(self, factor: FloatArray) -> SplineSections:
        """Return the sections scaled by ``factor`` (n_sections,) about the origins."""
        # Scaling y(s) by f keeps the parameters and the angles (the read-only
        # arrays are shared); every coefficient scales by f.
        coefs = self.coefs * factor[:, None, None, None]
        if self._pending is not None and "knot_angles" not in self.__dict__:
            return SplineSections._table_pending(
                self.breaks, coefs, self.n_pieces, self.start_angle, self._pending
            )
        out = SplineSections(
            self.breaks, coefs, self.n_pieces, self.knot_angles, self.start_angle
        )
        if "_tables" in self.__dict__:
            out.__dict__["_tables"] = self._tables.scaled(factor)
        return out

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Return the defining arrays."""
        return {
            "breaks": self.breaks,
            "coefs": self.coefs,
            "n_pieces": self.n_pieces,
            "knot_angles": self.knot_angles,
            "start_angle": self.start_angle,
        }
