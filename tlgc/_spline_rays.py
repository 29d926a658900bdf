"""Where rays from the origin cross closed cubic-spline loops, for many rays at once.

Notation (as :mod:`tlgc.spline_sections`): piece ``k`` of loop ``i`` is the cubic
``y(s)``, ``s`` in ``[0, h_k]``, split into :data:`KNOTS_PER_PIECE` knots whose
polar angles relative to the loop's first break point (``start_i``) form the
knot table. A ray's angle above the start, ``rel``, picks the knot step that
brackets its crossing (by division when the breaks lie on equally spaced rays,
else by a sorted search); ``g(s) = d x y(s)``, ``d = (cos theta, sin theta)``,
vanishes at the crossing, which a fixed number of Newton steps from the
bracket's linear guess reach to round-off; ``rho = d . y(s)``.

Every element's arithmetic is the same whatever the layout or blocking, so all
entry points give the same numbers to the bit.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

#: Tabulated knots per spline piece (the Newton bracket is 1/8 of a piece).
KNOTS_PER_PIECE = 4
_TWO_PI = 2.0 * np.pi
_ROW_OFFSET = 8.0  # > 2 pi
# Elements per block of the solve: it makes ~100 passes over its arrays, so a
# block must fit in the cache, and be long enough that each pass pays for its
# Python overhead (about 2 us a call).
_CHUNK = 16384
# Rays up to which one at a time in Python floats beats the ~100 numpy calls
# of a block (about 2 us each, whatever its size).
_FEW = 12
# Newton converges quadratically from the tabulated guess; four steps reach
# round-off on every section of the paper's datasets (tests check the residual).
_NEWTON_STEPS = 4
# Float buffers of a workspace: 27 for the solve, then rel, cos and sin.
_RAYS = 27
# Shapes whose views a workspace keeps.
_MAX_VIEWS = 64
# dg/ds of the cubic: 2 g2 and 3 g3.
_SLOPE_FACTORS = np.array([2.0, 3.0])


@dataclass(frozen=True)
class RayTables:
    """The loops' lookup arrays, laid out for the solve.

    Attributes
    ----------
    table : array, shape (n * width,)
        The knot table, flat; ``width = m_max * KNOTS_PER_PIECE + 1``.
    inner_knots : list of array, shape (n * m_max,)
        Angles of knots 1, 2, 3 of every piece (empty unless ``uniform_pieces``).
    lengths : array, shape (n * m_max,)
        ``h`` of every piece.
    packed_coefs : array, shape (8, n * m_max)
        Rows ``x_0..x_3`` then ``y_0..y_3`` of every piece.
    search_keys : array, shape (n * width,)
        The table with row ``i`` offset by ``8 i`` (one sorted search for all);
        empty if ``uniform_pieces`` (which finds the knots without it).
    start_angle : array, shape (n,)
        [rad].
    n_pieces : array of int, shape (n,)
    width, m_max : int
    uniform_pieces : int
        Pieces per loop if every loop's breaks lie on equally spaced rays, else 0.
    """

    table: FloatArray
    inner_knots: list[FloatArray]
    lengths: FloatArray
    packed_coefs: FloatArray
    search_keys: FloatArray
    start_angle: FloatArray
    n_pieces: IntArray
    width: int
    m_max: int
    uniform_pieces: int

    @property
    def n_sections(self) -> int:
        """Number of loops."""
        return len(self.n_pieces)

    @classmethod
    def of(
        cls,
        breaks: FloatArray,
        coefs: FloatArray,
        n_pieces: IntArray,
        knot_angles: FloatArray,
        start_angle: FloatArray,
    ) -> RayTables:
        """Build the lookup arrays of loops (see :class:`SplineSections`)."""
        n_sections, m_max = coefs.shape[:2]
        width = knot_angles.shape[1]
        flat = coefs.reshape(-1, 8)  # (piece, (d, axis))
        m = int(n_pieces[0])
        uniform = 0
        if np.all(n_pieces == m) and width == m * KNOTS_PER_PIECE + 1:
            starts = knot_angles[:, : m * KNOTS_PER_PIECE : KNOTS_PER_PIECE]
            expected = np.arange(m) * (_TWO_PI / m)
            # The first row decides most tables, cheaply.
            if np.allclose(starts[:1], expected, rtol=0.0, atol=1e-9) and np.allclose(
                starts, expected, rtol=0.0, atol=1e-9
            ):
                uniform = m
        inner: list[FloatArray] = []
        keys = np.empty(0)
        if uniform:
            knots = knot_angles[:, :-1].reshape(n_sections * m_max, KNOTS_PER_PIECE)
            inner = [
                np.ascontiguousarray(knots[:, j]) for j in range(1, KNOTS_PER_PIECE)
            ]
        else:
            offsets = _ROW_OFFSET * np.arange(n_sections)[:, None]
            keys = np.asarray((knot_angles + offsets).ravel(), dtype=np.float64)
        return cls(
            table=np.ascontiguousarray(knot_angles).ravel(),
            inner_knots=inner,
            lengths=np.asarray(np.diff(breaks, axis=1).ravel(), dtype=np.float64),
            packed_coefs=np.ascontiguousarray(
                np.concatenate((flat[:, 0::2].T, flat[:, 1::2].T))
            ),
            search_keys=keys,
            start_angle=start_angle,
            n_pieces=n_pieces,
            width=width,
            m_max=m_max,
            uniform_pieces=uniform,
        )

    def scaled(self, factor: FloatArray) -> RayTables:
        """Return the tables of the loops scaled by ``factor`` (n,) about their origins.

        The same arrays as :meth:`of` on the scaled pieces (each coefficient is
        multiplied by its loop's factor once either way); the rest is shared.
        """
        per_piece = np.repeat(np.asarray(factor, dtype=np.float64), self.m_max)
        return replace(self, packed_coefs=self.packed_coefs * per_piece)

    def rows(self, lo: int, hi: int) -> RayTables | None:
        """Return the tables of loops ``lo .. hi - 1`` (views), as :meth:`of` has them.

        None for a table off equally spaced rays, whose search keys :meth:`of`
        offsets by the loops' new positions.
        """
        if not self.uniform_pieces:
            return None
        w, m = self.width, self.m_max
        return replace(
            self,
            table=self.table[lo * w : hi * w],
            inner_knots=[knots[lo * m : hi * m] for knots in self.inner_knots],
            lengths=self.lengths[lo * m : hi * m],
            packed_coefs=self.packed_coefs[:, lo * m : hi * m],
            start_angle=self.start_angle[lo:hi],
            n_pieces=self.n_pieces[lo:hi],
        )


class Workspace:
    """Reusable buffers for blocks of up to ``size`` elements, any shape."""

    def __init__(self, size: int) -> None:
        self._float = np.empty((_RAYS + 3, size))
        self._int = np.empty((4, size), dtype=np.intp)
        self._flag = np.empty(size, dtype=bool)
        self._views: dict[
            tuple[int, ...], tuple[FloatArray, IntArray, npt.NDArray[np.bool_]]
        ] = {}

    def views(
        self, shape: tuple[int, ...]
    ) -> tuple[FloatArray, IntArray, npt.NDArray[np.bool_]]:
        """Float and int buffers (count, *shape) and a bool one (made once a shape)."""
        if shape not in self._views:
            if len(self._views) >= _MAX_VIEWS:
                self._views.clear()
            n = math.prod(shape)
            self._views[shape] = (
                self._float[:, :n].reshape(-1, *shape),
                self._int[:, :n].reshape(-1, *shape),
                self._flag[:n].reshape(shape),
            )
        return self._views[shape]


_LOCAL = threading.local()


def _workspace(size: int) -> Workspace:
    """Return a workspace for blocks of ``size`` elements (this thread's if enough).

    Each thread keeps one of :data:`_CHUNK` elements between calls: a fresh one
    is megabytes that fault in page by page.
    """
    if size > _CHUNK:
        return Workspace(size)
    work: Workspace | None = getattr(_LOCAL, "work", None)
    if work is None:
        work = _LOCAL.work = Workspace(_CHUNK)
    return work


def solve(
    tables: RayTables,
    index: IntArray,
    rel: FloatArray,
    cos: FloatArray,
    sin: FloatArray,
) -> FloatArray:
    """Distances to the loops along rays given as arrays of one shape.

    Parameters
    ----------
    tables : RayTables
    index : array of int
        Loop of each ray. A 2-D index constant along its rows (a broadcast
        ``(rows, 1)``) is solved in transposed blocks of rows.
    rel : array
        Angle of each ray above its loop's start angle, in [0, 2 pi), [rad].
    cos, sin : array
        Direction of each ray.

    Returns
    -------
    rho : array, same shape as ``rel``
        [m]; the same numbers whatever the layout or blocking.
    """
    out = np.empty(rel.shape)
    if rel.ndim == 2 and index.strides[1] == 0 and rel.shape[1] > 1:
        # One section a row (e.g. samples of each section): solve blocks of
        # rows transposed, so that every loop runs along the sections.
        rows, m = rel.shape
        block = max(1, _CHUNK // m)
        work = _workspace(min(rows, block) * m)
        for lo in range(0, rows, block):
            hi = min(lo + block, rows)
            floats = work.views((m, hi - lo))[0]
            r, c, s = floats[_RAYS:]
            np.copyto(r, rel[lo:hi].T)
            np.copyto(c, cos[lo:hi].T)
            np.copyto(s, sin[lo:hi].T)
            out[lo:hi] = _solve(tables, index[lo:hi, 0][None, :], r, c, s, work).T
        return out
    flat = out.reshape(-1)
    i, r, c, s = index.ravel(), rel.ravel(), cos.ravel(), sin.ravel()
    if len(flat) <= _FEW and np.isfinite(r).all():
        flat[:] = [
            _solve_one(tables, *ray)
            for ray in zip(i.tolist(), r.tolist(), c.tolist(), s.tolist(), strict=True)
        ]
        return out
    work = _workspace(min(len(flat), _CHUNK))
    for lo in range(0, len(flat), _CHUNK):
        hi = lo + _CHUNK
        flat[lo:hi] = _solve(tables, i[lo:hi], r[lo:hi], c[lo:hi], s[lo:hi], work)
    return out


def solve_grid(tables: RayTables, theta: FloatArray) -> FloatArray:
    """``rho_i(theta_j)`` for every angle and loop, shape (k, n_sections).

    The same numbers as :func:`solve` on the broadcast grid; the cosine and
    sine are taken once per angle, and the loops are solved in blocks (loops
    along axis 0, angles along axis 1) whose pieces stay in the cache.
    """
    theta = np.asarray(theta, dtype=np.float64)
    n_sections = tables.n_sections
    out = np.empty((len(theta), n_sections))
    if out.size == 0:
        return out
    # |theta - start| < 2 pi: the remainder is one conditional add.
    reach = np.abs(theta).max() + np.abs(tables.start_angle).max()
    one_turn = bool(reach < _TWO_PI)
    rows = min(len(theta), _CHUNK)
    block = max(1, _CHUNK // rows)
    work = _workspace(min(out.size, rows * block))
    for r0 in range(0, len(theta), rows):
        th = theta[None, r0 : r0 + rows]
        cos, sin = np.cos(th), np.sin(th)
        for lo in range(0, n_sections, block):
            index = np.arange(lo, min(lo + block, n_sections))[:, None]
            shape = (len(index), th.shape[1])
            floats, _, negative = work.views(shape)
            rel, turn = floats[_RAYS : _RAYS + 2]
            np.subtract(th, tables.start_angle[index], out=rel)
            if one_turn:
                np.less(rel, 0.0, out=negative)
                np.multiply(negative, _TWO_PI, out=turn)
                np.add(rel, turn, out=rel)
            else:
                np.mod(rel, _TWO_PI, out=rel)
            out[r0 : r0 + rows, lo : lo + block] = _solve(
                tables, index, rel, cos, sin, work
            ).T
    return out


def _solve(
    tables: RayTables,
    index: IntArray,
    rel: FloatArray,
    cos: FloatArray,
    sin: FloatArray,
    work: Workspace,
) -> FloatArray:
    """Ray crossings for angles ``rel`` above the start angle (module notes).

    ``index``, ``cos`` and ``sin`` broadcast against ``rel`` (one block).
    Every intermediate lives in ``work`` (fresh arrays would cost more than
    the arithmetic); the result is a view into it, valid until the next
    call.
    """
    shape = rel.shape
    table = tables.table
    width = tables.width
    m_max = tables.m_max
    floats, ints, mask = work.views(shape)
    a0, a1, frac, length, s, g, dg, step, tmp = floats[:9]
    coefs, terms, scratch, slopes = (
        floats[9:17],
        floats[17:21],
        floats[21:25],
        floats[25:27],
    )
    piece, flat, sub, at = ints
    pieces = tables.uniform_pieces
    if pieces:
        # Breaks on equally spaced rays: the piece is a division away, and
        # the knot within it a few comparisons.
        np.multiply(rel, pieces / _TWO_PI, out=tmp)
        np.copyto(piece, tmp, casting="unsafe")  # truncation, as astype
        np.minimum(piece, pieces - 1, out=piece)
        np.add(piece, m_max * index, out=at)  # the piece's row
        sub.fill(0)
        for knots in tables.inner_knots:
            knots.take(at, out=tmp, mode="wrap")
            np.greater_equal(rel, tmp, out=mask)
            np.add(sub, mask, out=sub)
        np.multiply(piece, KNOTS_PER_PIECE, out=flat)
        np.add(flat, width * index, out=flat)
        np.add(flat, sub, out=flat)
    else:
        found = np.searchsorted(tables.search_keys, rel + _ROW_OFFSET * index, "right")
        column = np.clip(
            found - 1 - width * index, 0, tables.n_pieces[index] * KNOTS_PER_PIECE - 1
        )
        np.divmod(column, KNOTS_PER_PIECE, out=(piece, sub))
        np.add(column, width * index, out=flat)
        np.add(piece, m_max * index, out=at)  # the piece's row
    table.take(flat, out=a0, mode="wrap")
    np.add(flat, 1, out=piece)  # the piece is known by its row from here on
    table.take(piece, out=a1, mode="wrap")
    np.subtract(rel, a0, out=frac)
    np.subtract(a1, a0, out=a1)
    np.divide(frac, a1, out=frac)
    np.maximum(frac, 0.0, out=frac)  # np.clip, without its Python overhead
    np.minimum(frac, 1.0, out=frac)
    tables.lengths.take(at, out=length, mode="wrap")
    np.add(sub, frac, out=s)
    np.divide(s, KNOTS_PER_PIECE, out=s)
    np.multiply(s, length, out=s)
    # Coefficients d = 0..3 of x, then of y, of each element's piece.
    tables.packed_coefs.take(at, axis=1, out=coefs, mode="wrap")
    cx, cy = coefs[:4], coefs[4:]
    # g(s) = d x y(s) vanishes where the ray's direction d crosses the curve;
    # it rises through the bracket because the loop is star-shaped.
    np.multiply(cos, cy, out=terms)
    np.multiply(sin, cx, out=scratch)
    np.subtract(terms, scratch, out=terms)
    g0, g1, g2, g3 = terms
    np.multiply(terms[2:], _SLOPE_FACTORS.reshape((2,) + (1,) * len(shape)), out=slopes)
    h2, h3 = slopes
    # In the order of ((g3 s + g2) s + g1) s + g0 and (3 g3 s + 2 g2) s + g1,
    # so that every result is the same to the bit whatever the blocks.
    for _ in range(_NEWTON_STEPS):
        np.multiply(g3, s, out=g)
        np.add(g, g2, out=g)
        np.multiply(g, s, out=g)
        np.add(g, g1, out=g)
        np.multiply(g, s, out=g)
        np.add(g, g0, out=g)
        np.multiply(h3, s, out=dg)
        np.add(dg, h2, out=dg)
        np.multiply(dg, s, out=dg)
        np.add(dg, g1, out=dg)
        if dg.min() > 0.0:
            np.divide(g, dg, out=step)
        else:
            np.greater(dg, 0.0, out=mask)
            step.fill(0.0)
            np.divide(g, dg, out=step, where=mask)
        np.subtract(s, step, out=s)
        np.maximum(s, 0.0, out=s)
        np.minimum(s, length, out=s)
    # rho = d . y(s), in the same order: ((r3 s + r2) s + r1) s + r0.
    np.multiply(cos, cx, out=terms)
    np.multiply(sin, cy, out=scratch)
    np.add(terms, scratch, out=terms)
    r0, r1, r2, r = terms
    np.multiply(r, s, out=r)
    np.add(r, r2, out=r)
    np.multiply(r, s, out=r)
    np.add(r, r1, out=r)
    np.multiply(r, s, out=r)
    np.add(r, r0, out=r)
    return r


def _solve_one(
    tables: RayTables, index: int, rel: float, cos: float, sin: float
) -> float:
    """:func:`_solve` of one ray, in Python floats: the same operations in order.

    Python's float arithmetic is the same IEEE double arithmetic as numpy's
    (no fused operations), so the result is the same to the bit; the clip and
    the division follow numpy's rules for equal operands, zeros and
    not-a-numbers. ``rel`` is finite.
    """
    width, m_max = tables.width, tables.m_max
    pieces = tables.uniform_pieces
    if pieces:
        piece = min(int(rel * (pieces / _TWO_PI)), pieces - 1)
        at = piece + m_max * index
        sub = sum(rel >= float(knots[at]) for knots in tables.inner_knots)
        flat = piece * KNOTS_PER_PIECE + width * index + sub
    else:
        found = int(
            np.searchsorted(tables.search_keys, rel + _ROW_OFFSET * index, "right")
        )
        top = int(tables.n_pieces[index]) * KNOTS_PER_PIECE - 1
        column = min(max(found - 1 - width * index, 0), top)
        sub = column % KNOTS_PER_PIECE
        at = column // KNOTS_PER_PIECE + m_max * index
        flat = column + width * index
    a0 = float(tables.table[flat])
    frac = _clip(_divide(rel - a0, float(tables.table[flat + 1]) - a0), 0.0, 1.0)
    length = float(tables.lengths[at])
    s = (sub + frac) / KNOTS_PER_PIECE * length
    cx0, cx1, cx2, cx3, cy0, cy1, cy2, cy3 = tables.packed_coefs[:, at].tolist()
    g0, g1 = cos * cy0 - sin * cx0, cos * cy1 - sin * cx1
    g2, g3 = cos * cy2 - sin * cx2, cos * cy3 - sin * cx3
    h2, h3 = g2 * 2.0, g3 * 3.0
    for _ in range(_NEWTON_STEPS):
        g = ((g3 * s + g2) * s + g1) * s + g0
        dg = (h3 * s + h2) * s + g1
        s = _clip(s - (g / dg if dg > 0.0 else 0.0), 0.0, length)
    r0, r1 = cos * cx0 + sin * cy0, cos * cx1 + sin * cy1
    r2, r3 = cos * cx2 + sin * cy2, cos * cx3 + sin * cy3
    return ((r3 * s + r2) * s + r1) * s + r0


def _clip(x: float, lo: float, hi: float) -> float:
    """``np.minimum(np.maximum(x, lo), hi)`` of floats.

    As numpy's: the second operand where they are equal (so ``-0.0`` against
    ``0.0`` gives ``0.0``), and a not-a-number stays.
    """
    x = x if x > lo or x != x else lo
    return x if x < hi or x != x else hi


def _divide(a: float, b: float) -> float:
    """Return ``a / b`` as numpy divides floats (a zero divisor: infinity or nan)."""
    if b != 0.0:
        return a / b
    if a != a or a == 0.0:
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)
