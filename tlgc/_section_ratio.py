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

Every signed distance is evaluated as ``((x_0 t_0 + x_1 t_1) + x_2 t_2) - t . c``
elementwise, whatever the layout, so the walk and the pairs' ratios do not
depend on how the points are grouped: they run in blocks of :data:`CHUNK`
points (temporaries that stay in the cache), the few points still jumping or
stepping are carried compacted, and the unit steps of a point are decided
from the signs of its distances to the planes beyond (:func:`_steps`). The
lead-in's ratios (a matrix product) and the search over every pair in reach
run once for all the points that need them.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from tlgc._section_planes import (
    SLACK,
    Planes,
    along,
    clip,
    dot_rows,
    pair_reach,
    plane_distances,
    planes,
    position,
    round_off,
)
from tlgc.cylinder import GeneralizedCylinder

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

#: Pairs tried on either side of the one the walk finds.
AROUND = 3
# Offsets of the pairs :func:`held` tries after the one it is given.
_NEAR_PAIRS = (-1, -2, -3, -4, -5, -6, 1, 2)
_JUMPS = 6
_STEPS = 16
# The steps of the points still stepping are decided all at once where that
# evaluates at most _STEP_BLOCK planes, else _FIRST_STEPS at a time (which
# settle most of them).
_STEP_BLOCK = 32768
_FIRST_STEPS = 2
#: Points walked at once.
CHUNK = 32768
_FAR_BLOCK = 128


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
    j = _jumps(p, x, clip(np.array(j, dtype=np.intp), p.top))
    return _steps(p, x, j)


def _jumps(p: Planes, x: FloatArray, j: IntArray) -> IntArray:
    """Jump each of ``j`` (in place) along the arc length by its signed distance.

    Each point's jumps end where they settle or bounce between two pairs, or
    after :data:`_JUMPS`; the points still jumping are carried compacted. The
    pair a jump lands on, ``u_j + f`` sorted into ``u`` less one and clipped to
    the pairs, is its sorted position in ``u[1:-1]``.
    """
    rows: IntArray | None = None  # of the points still jumping; None: all
    xt, jt = x, j.copy()
    before = jt
    for _ in range(_JUMPS):
        g = p.tangent.take(jt, axis=1)
        f = dot_rows(g, xt, 1)
        f += g[4]
        nxt = position(p, f)
        if rows is None:
            j[:] = nxt
        else:
            j[rows] = nxt
        # Settled, or bouncing between two pairs (the unit steps decide).
        go = np.flatnonzero((nxt != jt) & (nxt != before))
        if len(go) == 0:
            break
        rows = go if rows is None else rows.take(go)
        xt, before, jt = xt.take(go, axis=1), jt.take(go), nxt.take(go)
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
    decided a block of planes at a time. Returns the pairs, and the signed
    distances to their two planes.
    """
    top = p.top
    f0, f1 = along(p, x, np.stack((j, j + 1)))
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
    xt = x.take(rows, axis=1)
    done = 1
    while True:
        size = _STEPS + 1 - done
        if len(rows) * size > _STEP_BLOCK:
            size = min(size, _FIRST_STEPS)
        offsets = np.arange(size)[:, None] * sign
        at = k + offsets  # the pair before each further step
        # Its plane beyond: k + 1 + i (up), k - i (down).
        g = along(p, xt, clip(at + rising, top + 1))
        ok = ~(np.concatenate((shared[None], g[:-1])) * g <= 0.0)
        ok &= sign * g > 0.0
        ok &= np.where(rising, at < top, at > 0)
        ok[size - 1] &= done + size <= _STEPS
        # Steps taken in the block: up to the first row that fails.
        taken = np.where(ok.all(axis=0), size, np.argmin(ok, axis=0))
        stop = np.flatnonzero(taken < size)
        t = taken[stop]
        here = np.where(t > 0, g[np.maximum(t - 1, 0), stop], shared[stop])
        beyond = g[t, stop]
        fin = rows[stop]
        j[fin] = k[stop] + sign[stop] * t
        f0[fin] = np.where(rising[stop], here, beyond)
        f1[fin] = np.where(rising[stop], beyond, here)
        go = np.flatnonzero(taken == size)
        if len(go) == 0:
            return j, f0, f1
        done += size
        rows, rising, sign = rows.take(go), rising.take(go), sign.take(go)
        xt = xt.take(go, axis=1)
        k = k[go] + sign * size
        shared = g[size - 1, go]


def held(
    model: GeneralizedCylinder, points: FloatArray, pairs: IntArray
) -> npt.NDArray[np.bool_]:
    """Whether a pair near ``pairs`` (m,) holds each point (m, 3).

    Pair ``pairs`` first, then those within :data:`_NEAR_PAIRS` of it, then the
    lead-in or lead-out: where one holds a point, :func:`ratios` is at most 1
    there (a pair that holds a point is one its search accepts). A point none of
    them holds may still be inside.
    """
    p = planes(model)
    x = np.ascontiguousarray(points.T)
    j = clip(np.array(pairs, dtype=np.intp), p.top)
    out = _holds_or_next(model, p, x, j)
    rest = np.flatnonzero(~out)
    if len(rest):
        shift = np.array(_NEAR_PAIRS, dtype=np.intp)[:, None]
        near = clip((j[rest] + shift).ravel(), p.top)
        xs = np.tile(x.take(rest, axis=1), len(_NEAR_PAIRS))
        out[rest] = _holds(model, p, xs, near).reshape(len(shift), -1).any(axis=0)
        rest = rest[~out[rest]]
    if len(rest):
        out[rest] = lead_ratio(model, points[rest]) <= 1.0
    return np.asarray(out)


def _holds_or_next(
    model: GeneralizedCylinder, p: Planes, x: FloatArray, j: IntArray
) -> npt.NDArray[np.bool_]:
    """Whether pair ``j`` (m,), or ``j + 1`` where ``j`` does not bracket, holds ``x``.

    Rows ``x`` (3, m). One gather of the three planes: a guessed pair is most
    often the right one or one short (a point just past its second plane).
    """
    top = p.top
    f = along(p, x, np.stack((j, j + 1, np.minimum(j + 2, top + 1))))
    past = (f[0] * f[1] > 0.0) & (j < top)
    if past.any():
        j = j + past
        f[0, past], f[1, past] = f[1, past], f[2, past]
    return _holds_between(model, p, x, j, f[0], f[1])


def _holds(
    model: GeneralizedCylinder, p: Planes, x: FloatArray, j: IntArray
) -> npt.NDArray[np.bool_]:
    """Whether pair ``j`` (m,) holds rows ``x`` (3, m): ratio only where between."""
    f0, f1 = along(p, x, np.stack((j, j + 1)))
    return _holds_between(model, p, x, j, f0, f1)


def _holds_between(
    model: GeneralizedCylinder,
    p: Planes,
    x: FloatArray,
    j: IntArray,
    f0: FloatArray,
    f1: FloatArray,
) -> npt.NDArray[np.bool_]:
    """:func:`_holds` given the signed distances (m,) to the pairs' two planes."""
    out = np.zeros(len(j), dtype=bool)
    hit = np.flatnonzero(f0 * f1 <= 0.0)
    if len(hit):
        f = (f0.take(hit), f1.take(hit))
        out[hit] = pair_ratio(model, p, x.take(hit, axis=1), j.take(hit), f) <= 1.0
    return out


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
    both = np.stack((j, j + 1))
    f0, f1 = f if f is not None else along(p, x, both)
    denom = f0 - f1
    s = np.divide(f0, denom, out=np.zeros_like(f0), where=denom != 0.0)
    # Local coordinates on both planes: rows (n, b), columns (j, j + 1).
    g = p.frame.take(both, axis=1)
    terms = g[:6].reshape(3, 2, 2, -1)
    terms *= x[:, None, None, :]
    local = terms[0]
    local += terms[1]
    local += terms[2]
    local -= g[6:]
    lx = (1.0 - s) * local[0, 0] + s * local[0, 1]
    ly = (1.0 - s) * local[1, 0] + s * local[1, 1]
    rho_ends = model.sections.radius_toward(both, lx, ly)
    rho = (1.0 - s) * rho_ends[0]
    rho += s * rho_ends[1]
    r = np.sqrt(lx * lx + ly * ly) / (rho * (1.0 + SLACK))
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
    hint = np.asarray(hint)
    best = np.empty(len(points))
    j = np.empty(len(points), dtype=np.intp)
    # Blocks whose temporaries stay in the cache; the rest for all points at
    # once (the lead-in's product is not the same to the bit for any length).
    for lo in range(0, len(points), CHUNK):
        hi = lo + CHUNK
        best[lo:hi], j[lo:hi] = _near_ratio(model, p, points[lo:hi], hint[lo:hi])
    todo = np.flatnonzero(best > 1.0)
    if len(todo):
        best[todo] = np.minimum(best[todo], lead_ratio(model, points[todo]))
    todo = np.flatnonzero(~np.isfinite(best))
    if len(todo):
        best[todo] = _any_pair_ratio(model, p, points[todo])
    return best, j


def _near_ratio(
    model: GeneralizedCylinder, p: Planes, points: FloatArray, hint: IntArray
) -> tuple[FloatArray, IntArray]:
    """Smallest ratio (m,) in the pair walked to and the pairs around it; the pair."""
    x = np.ascontiguousarray(points.T)
    j, f0, f1 = _walk(p, x, hint)
    best = pair_ratio(model, p, x, j, (f0, f1))
    todo = np.flatnonzero(best > 1.0)
    if len(todo):
        best[todo] = np.minimum(
            best[todo], _around(model, p, x.take(todo, axis=1), j[todo])
        )
    return best, j


def _around(
    model: GeneralizedCylinder, p: Planes, x: FloatArray, j: IntArray
) -> FloatArray:
    """Smallest ratio (m,) of rows ``x`` (3, m) in the pairs within AROUND of ``j``."""
    shifts = np.array([s for s in range(-AROUND, AROUND + 1) if s != 0])
    jj = clip(j + shifts[:, None], p.top)
    f0, f1 = along(p, x, np.stack((jj, jj + 1)))
    out = np.full(jj.shape, np.inf)
    hit = np.flatnonzero(f0 * f1 <= 0.0)
    if len(hit):
        cols = hit % x.shape[1]
        jh = jj.ravel()[hit]
        r = pair_ratio(
            model, p, x.take(cols, axis=1), jh, (f0.ravel()[hit], f1.ravel()[hit])
        )
        out.ravel()[hit] = r
    return np.asarray(out.min(axis=0), dtype=np.float64)


def _any_pair_ratio(
    model: GeneralizedCylinder, p: Planes, points: FloatArray
) -> FloatArray:
    """Smallest ratio (m,) over every pair within reach of each point (few points).

    The pairs :func:`tlgc.contains` chooses: their planes hold the point, and
    the point is within the pair's reach of its first centre. The signed
    distances to every plane are taken for a block of :data:`_FAR_BLOCK`
    points at a time (:func:`tlgc._section_planes.plane_distances`).
    """
    reach = pair_reach(model, p)
    out = np.full(len(points), np.inf)
    for lo in range(0, len(points), _FAR_BLOCK):
        block = points[lo : lo + _FAR_BLOCK]
        x = block.T
        f = plane_distances(p, x)
        # Only pairs whose planes hold the point have a finite ratio.
        j, owner = np.nonzero(f[:-1] * f[1:] <= 0.0)
        close = np.flatnonzero(
            np.linalg.norm(block[owner] - p.centres[j], axis=1) <= reach[j]
        )
        if len(close) == 0:
            continue
        j, owner = j[close], owner[close]
        r = pair_ratio(
            model, p, x.take(owner, axis=1), j, (f[j, owner], f[j + 1, owner])
        )
        np.minimum.at(out[lo : lo + _FAR_BLOCK], owner, r)
    return out


def lead_ratio(model: GeneralizedCylinder, x: FloatArray) -> FloatArray:
    """Ratio (m,) of points (m, 3) in the lead-in or lead-out, ``inf`` outside both.

    As :func:`tlgc.contains`, a point within :func:`round_off` of the end
    planes is on them: without a lead-in, a point on the first plane that
    round-off puts just behind it (where no pair holds it) has its ratio there.
    """
    out = np.full(len(x), np.inf)
    last = model.sections.n_sections - 1
    tol = round_off(model)
    for index, depth, sign in ((0, model.lead[0], -1.0), (last, model.lead[1], 1.0)):
        local = (x - model.directrix[index]) @ model.frames[index]
        along = sign * local[:, 0]
        band = (along >= -tol) & (along <= depth * (1.0 + SLACK) + tol)
        if not band.any():
            continue
        lx, ly = local[band, 1], local[band, 2]
        rho = model.sections.radius_toward(
            np.full(len(lx), index, dtype=np.intp), lx, ly
        )
        out[band] = np.minimum(out[band], np.hypot(lx, ly) / rho)
    return out
