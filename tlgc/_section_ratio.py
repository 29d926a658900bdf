"""The membership ratio of :func:`tlgc.contains`, fast for points near known sections.

:func:`tlgc.contains` puts a point ``x`` between the planes of sections ``j``
and ``j + 1`` when its signed distances ``f_j = t_j . (x - c_j)`` and
``f_{j+1}`` differ in sign, and holds it when ``|l| <= rho`` there, ``l`` its
local coordinates interpolated by ``s = f_j / (f_j - f_{j+1})``. Its *ratio*
here is ``|l| / rho`` (``rho`` interpolated as there), or ``|l| / rho`` of the
first (last) section in the lead-in (lead-out): a point of ratio ``<= 1`` is
inside.

The pair is found by walking from a hint: jumps along the directrix's arc
length by the signed distance, then unit steps towards the side the point is
on. Where the pair found gives more than 1, the pairs within :data:`AROUND`
of it are tried too (where the sections fold over each other, another pair
may hold the point); where no pair near it holds the point, every pair whose
centre is within reach (as :func:`tlgc.contains` chooses them). Coordinates
run as separate rows (3, m): long contiguous loops.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from tlgc.cylinder import GeneralizedCylinder

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

#: Pairs tried on either side of the one the walk finds.
AROUND = 3
_JUMPS = 6
_STEPS = 16
# Planes evaluated at once for the points still stepping (the first few
# settle most of them).
_STEP_BLOCKS = (2, _STEPS)
# Relative slack of the boundary (as tlgc.contains).
_SLACK = 1e-9


@dataclass(frozen=True)
class Planes:
    """The sections' planes and frames by coordinate rows, for the walk.

    Attributes
    ----------
    t, n, b : array, shape (3, n_sections)
        Tangents, normals and binormals.
    ct, cn, cb : array, shape (n_sections,)
        ``t_j . c_j``, ``n_j . c_j``, ``b_j . c_j``, [m].
    u : array, shape (n_sections,)
        Arc length of each section's centre, [m].
    centres : array, shape (n_sections, 3)
    """

    t: FloatArray
    n: FloatArray
    b: FloatArray
    ct: FloatArray
    cn: FloatArray
    cb: FloatArray
    u: FloatArray
    centres: FloatArray

    @property
    def top(self) -> int:
        """The last pair's index."""
        return len(self.ct) - 2


def planes(model: GeneralizedCylinder) -> Planes:
    """Return the :class:`Planes` of ``model`` (cached on it)."""
    cached = model._cache.get("planes")
    if isinstance(cached, Planes):
        return cached
    n_sec = model.sections.n_sections
    c = np.ascontiguousarray(model.directrix[:n_sec])
    frames = model.frames[:n_sec]
    rows = [np.ascontiguousarray(frames[:, :, a].T) for a in range(3)]
    dots = [np.einsum("ij,ij->i", c, frames[:, :, a]) for a in range(3)]
    out = Planes(
        rows[0],
        rows[1],
        rows[2],
        dots[0],
        dots[1],
        dots[2],
        np.asarray(model.arc_length[:n_sec]),
        c,
    )
    model._cache["planes"] = out
    return out


def _reach(model: GeneralizedCylinder, p: Planes) -> FloatArray:
    """Pair ``j``'s larger largest radius plus its step (s - 1,), [m] (cached)."""
    cached = model._cache.get("pair_reach")
    if isinstance(cached, np.ndarray):
        return cached
    sections = model.sections
    vertices = getattr(sections, "coefs", None)
    if sections.kind == "spline" and vertices is not None:
        # Twice the farthest loop vertex (a piece's first point): sampling every
        # loop finely costs more than all the searches. A pair beyond a reach
        # too short would only be missed: a point it holds counts as outside.
        rho_max = 2.0 * np.linalg.norm(vertices[:, :, 0, :], axis=-1).max(axis=1)
    else:
        rho_max = sections.max_radius()
    steps = np.linalg.norm(np.diff(p.centres, axis=0), axis=1)
    reach = (np.maximum(rho_max[:-1], rho_max[1:]) + steps) * (1.0 + _SLACK)
    model._cache["pair_reach"] = reach
    return np.asarray(reach, dtype=np.float64)


def _along(axis: FloatArray, dot: FloatArray, x: FloatArray, j: IntArray) -> FloatArray:
    """``axis_j . x - dot_j`` for rows ``x`` (3, m) and pairs ``j`` (m,) or (r, m).

    Evaluated as ``((x_0 a_0 + x_1 a_1) + x_2 a_2) - dot`` (the same numbers
    for every layout of ``j``), in place on the gathered rows.
    """
    out = axis[0].take(j)
    out *= x[0]
    term = axis[1].take(j)
    term *= x[1]
    out += term
    term = axis[2].take(j, out=term)
    term *= x[2]
    out += term
    out -= dot.take(j, out=term)
    return out


def _clip(j: IntArray, top: int) -> IntArray:
    """``j`` clipped to ``[0, top]``, in place."""
    np.maximum(j, 0, out=j)
    np.minimum(j, top, out=j)
    return j


def walk(p: Planes, x: FloatArray, j: IntArray) -> IntArray:
    """Pair (m,) whose planes hold rows ``x`` (3, m), from the hint ``j``.

    Where the walk does not settle between two planes the pair it ends on is
    returned (the callers check it).
    """
    return _walk(p, x, j)[0]


def _walk(
    p: Planes, x: FloatArray, j: IntArray
) -> tuple[IntArray, FloatArray, FloatArray]:
    """:func:`walk`, and the signed distances (m,) to the pair's two planes."""
    j = _jumps(p, x, _clip(np.array(j, dtype=np.intp), p.top))
    return _steps(p, x, j)


def _jumps(p: Planes, x: FloatArray, j: IntArray) -> IntArray:
    """Jump each of ``j`` (in place) along the arc length by its signed distance.

    Each point's jumps end where they settle or bounce between two pairs, or
    after :data:`_JUMPS`; the points still jumping are carried compacted.
    """
    top = p.top
    rows: IntArray | None = None  # of the points still jumping; None: all
    xt, jt = x, j.copy()
    before = jt
    for _ in range(_JUMPS):
        f = _along(p.t, p.ct, xt, jt)
        f += p.u.take(jt)
        nxt = _clip(np.searchsorted(p.u, f) - 1, top)
        if rows is None:
            j[:] = nxt
        else:
            j[rows] = nxt
        # Settled, or bouncing between two pairs (the unit steps decide).
        go = np.flatnonzero((nxt != jt) & (nxt != before))
        if len(go) == 0:
            break
        rows = go if rows is None else rows[go]
        xt, before, jt = xt[:, go], jt[go], nxt[go]
    return j


def _steps(
    p: Planes, x: FloatArray, j: IntArray
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Step each of ``j`` (in place) towards the side its point is on.

    At pair ``k`` a point with ``f_k f_{k+1} > 0`` steps up if ``f_{k+1} > 0``
    and not ``f_k < 0``, down if ``f_k < 0`` and not ``f_{k+1} > 0`` (never
    past the end pairs), at most :data:`_STEPS` times. A step up leaves
    ``f > 0`` on the plane it shares with the next pair, a step down ``f < 0``,
    so a point never turns back, and its next step needs only the sign of
    ``f`` on the one plane beyond: the steps of the few points that move are
    decided a block of planes at a time (:data:`_STEP_BLOCKS`). Returns the
    pairs, and the signed distances to their two planes.
    """
    top = p.top
    f0 = _along(p.t, p.ct, x, j)
    f1 = _along(p.t, p.ct, x, j + 1)
    moving = ~(f0 * f1 <= 0.0)
    up = moving & (f1 > 0.0) & ~(f0 < 0.0) & (j < top)
    down = moving & ~(f1 > 0.0) & (f0 < 0.0) & (j > 0)
    rows = np.flatnonzero(up | down)
    if len(rows) == 0:
        return j, f0, f1
    rising = up[rows]
    sign = np.where(rising, 1, -1)
    # After the first step: pair k, and the distance to the plane it shares
    # with the pair before (k's upper plane after a step down, its lower one
    # after a step up).
    k = j[rows] + sign
    shared = np.where(rising, f1[rows], f0[rows])
    xt = x[:, rows]
    done = 1
    for block in _STEP_BLOCKS:
        size = min(block, _STEPS + 1 - done)
        offsets = np.arange(size)[:, None] * sign
        at = k + offsets  # the pair before each further step
        # Its plane beyond: k + 1 + i (up), k - i (down).
        g = _along(p.t, p.ct, xt, _clip(at + rising, top + 1))
        ok = ~(np.concatenate((shared[None], g[:-1])) * g <= 0.0)
        ok &= sign * g > 0.0
        ok &= np.where(rising, at < top, at > 0)
        ok[size - 1] &= done + size <= _STEPS
        # Steps taken in the block: up to the first row that fails.
        taken = np.where(ok.all(axis=0), size, np.argmin(ok, axis=0))
        stop = np.flatnonzero(taken < size)
        cols = np.arange(len(k))[stop]
        t = taken[stop]
        here = np.where(t > 0, g[np.maximum(t - 1, 0), cols], shared[stop])
        beyond = g[t, cols]
        fin = rows[stop]
        j[fin] = k[stop] + sign[stop] * t
        f0[fin] = np.where(rising[stop], here, beyond)
        f1[fin] = np.where(rising[stop], beyond, here)
        go = np.flatnonzero(taken == size)
        if len(go) == 0:
            break
        done += size
        rows, rising, sign, xt = rows[go], rising[go], sign[go], xt[:, go]
        k = k[go] + sign * size
        shared = g[size - 1, go]
    return j, f0, f1


def pair_ratio(
    model: GeneralizedCylinder,
    p: Planes,
    x: FloatArray,
    j: IntArray,
    f: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """Ratio (m,) of rows ``x`` (3, m) in pairs ``j``; ``inf`` where not between.

    ``f``: the signed distances to the pairs' planes, if known.
    """
    f0, f1 = (
        f
        if f is not None
        else (
            _along(p.t, p.ct, x, j),
            _along(p.t, p.ct, x, j + 1),
        )
    )
    denom = f0 - f1
    s = np.divide(f0, denom, out=np.zeros_like(f0), where=denom != 0.0)
    lx = (1.0 - s) * _along(p.n, p.cn, x, j) + s * _along(p.n, p.cn, x, j + 1)
    ly = (1.0 - s) * _along(p.b, p.cb, x, j) + s * _along(p.b, p.cb, x, j + 1)
    sections = model.sections
    if sections.kind == "circle":
        # Whatever the angle.
        rho = (1.0 - s) * sections.radius_at(j, s)
        rho += s * sections.radius_at(j + 1, s)
    else:
        theta = np.arctan2(ly, lx)
        both = sections.radius_at(np.stack((j, j + 1)), theta)
        rho = (1.0 - s) * both[0]
        rho += s * both[1]
    r = np.sqrt(lx * lx + ly * ly) / (rho * (1.0 + _SLACK))
    return np.where(f0 * f1 <= 0.0, r, np.inf)


def ratios(
    model: GeneralizedCylinder, points: FloatArray, hint: IntArray
) -> FloatArray:
    """Ratio (m,) of points (m, 3) near sections ``hint`` (m,) (module notes)."""
    return ratios_and_pairs(model, points, hint)[0]


def ratios_and_pairs(
    model: GeneralizedCylinder, points: FloatArray, hint: IntArray
) -> tuple[FloatArray, IntArray]:
    """:func:`ratios`, and the pair (m,) the walk settled on (a hint for later)."""
    p = planes(model)
    x = np.ascontiguousarray(points.T)
    j, f0, f1 = _walk(p, x, hint)
    best = pair_ratio(model, p, x, j, (f0, f1))
    todo = np.flatnonzero(best > 1.0)
    if len(todo):
        best[todo] = np.minimum(best[todo], _around(model, p, x[:, todo], j[todo]))
        todo = todo[best[todo] > 1.0]
    if len(todo):
        best[todo] = np.minimum(best[todo], _lead_ratio(model, points[todo]))
    todo = np.flatnonzero(~np.isfinite(best))
    if len(todo):
        best[todo] = _any_pair_ratio(model, p, points[todo])
    return best, j


def _around(
    model: GeneralizedCylinder, p: Planes, x: FloatArray, j: IntArray
) -> FloatArray:
    """Smallest ratio (m,) of rows ``x`` (3, m) in the pairs within AROUND of ``j``."""
    shifts = np.array([s for s in range(-AROUND, AROUND + 1) if s != 0])
    jj = _clip(j + shifts[:, None], p.top)
    f0 = _along(p.t, p.ct, x, jj)
    f1 = _along(p.t, p.ct, x, jj + 1)
    out = np.full(jj.shape, np.inf)
    hit = np.flatnonzero(f0 * f1 <= 0.0)
    if len(hit):
        cols = hit % x.shape[1]
        jh = jj.ravel()[hit]
        r = pair_ratio(model, p, x[:, cols], jh, (f0.ravel()[hit], f1.ravel()[hit]))
        out.ravel()[hit] = r
    return np.asarray(out.min(axis=0), dtype=np.float64)


def _any_pair_ratio(
    model: GeneralizedCylinder, p: Planes, points: FloatArray
) -> FloatArray:
    """Smallest ratio (m,) over every pair within reach of each point (few points)."""
    reach = _reach(model, p)
    tree = cKDTree(p.centres[:-1])
    found = tree.query_ball_point(points, r=float(reach.max()))
    counts = np.array([len(f) for f in found], dtype=np.intp)
    out = np.full(len(points), np.inf)
    if counts.sum() == 0:
        return out
    owner = np.repeat(np.arange(len(points)), counts)
    j = np.concatenate([np.asarray(f, dtype=np.intp) for f in found])
    close = np.linalg.norm(points[owner] - p.centres[j], axis=1) <= reach[j]
    owner, j = owner[close], j[close]
    x = np.ascontiguousarray(points[owner].T)
    # Only the pairs whose planes hold a point have a finite ratio.
    f0 = _along(p.t, p.ct, x, j)
    f1 = _along(p.t, p.ct, x, j + 1)
    hit = np.flatnonzero(f0 * f1 <= 0.0)
    if len(hit):
        r = pair_ratio(model, p, x[:, hit], j[hit], (f0[hit], f1[hit]))
        np.minimum.at(out, owner[hit], r)
    return out


def _lead_ratio(model: GeneralizedCylinder, x: FloatArray) -> FloatArray:
    """Ratio (m,) of points (m, 3) in the lead-in or lead-out, ``inf`` outside both."""
    out = np.full(len(x), np.inf)
    last = model.sections.n_sections - 1
    for index, depth, sign in ((0, model.lead[0], -1.0), (last, model.lead[1], 1.0)):
        local = (x - model.directrix[index]) @ model.frames[index]
        along = sign * local[:, 0]
        band = (along >= 0.0) & (along <= depth * (1.0 + _SLACK))
        if not band.any():
            continue
        lx, ly = local[band, 1], local[band, 2]
        rho = model.sections.radius_at(
            np.full(len(lx), index, dtype=np.intp), np.arctan2(ly, lx)
        )
        out[band] = np.minimum(out[band], np.hypot(lx, ly) / rho)
    return out
