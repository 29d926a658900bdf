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

import itertools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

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
# Relative slack of the boundary (as tlgc.contains).
_SLACK = 1e-9
#: Points walked at once.
CHUNK = 32768
# Buckets of the lookup table per section (_position), and the fewest keys
# worth it.
_BUCKETS = 8
_LOOKUP = 2048


@dataclass(frozen=True)
class Planes:
    """The sections' planes and frames as table rows, for the walk.

    Attributes
    ----------
    tangent : array, shape (5, n_sections)
        Rows ``t_x, t_y, t_z, t . c, u``: each section's tangent, the dot of
        its centre on it, [m], and the arc length of its centre, [m].
    frame : array, shape (8, n_sections)
        Rows ``n_x, b_x, n_y, b_y, n_z, b_z, n . c, b . c`` (normals and
        binormals, the dots of the centres on them, [m]).
    u : array, shape (n_sections,)
        Arc length of each section's centre, [m].
    centres : array, shape (n_sections, 3)
    inner_u : array, shape (n_sections - 2,)
        ``u[1:-1]``: its sorted position is the pair of a jump, clipped.
    bounds : array, shape (n_sections,)
        ``inner_u`` between ``-inf`` and ``inf``.
    guess : array of int, shape (n_buckets + 1,)
        Sorted position in ``bounds`` of the start of each of the
        ``n_buckets`` equal steps of ``inner_u``'s span (:func:`_position`).
    lowest, per_bucket : float
        The span's start, [m], and buckets per metre.
    """

    tangent: FloatArray
    frame: FloatArray
    u: FloatArray
    centres: FloatArray
    inner_u: FloatArray
    bounds: FloatArray
    guess: IntArray
    lowest: float
    per_bucket: float

    @property
    def top(self) -> int:
        """The last pair's index."""
        return len(self.u) - 2


def planes(model: GeneralizedCylinder) -> Planes:
    """Return the :class:`Planes` of ``model`` (cached on it)."""
    cached = model._cache.get("planes")
    if isinstance(cached, Planes):
        return cached
    n_sec = model.sections.n_sections
    c = np.ascontiguousarray(model.directrix[:n_sec])
    frames = model.frames[:n_sec]
    u = np.ascontiguousarray(model.arc_length[:n_sec], dtype=np.float64)
    dots = [np.einsum("ij,ij->i", c, frames[:, :, a]) for a in range(3)]
    tangent = np.vstack((frames[:, :, 0].T, dots[0], u))
    frame = np.vstack(
        [frames[:, a, b] for a in range(3) for b in (1, 2)] + [dots[1], dots[2]]
    )
    out = Planes(
        np.ascontiguousarray(tangent),
        np.ascontiguousarray(frame),
        u,
        c,
        *lookup(np.ascontiguousarray(u[1:-1])),
    )
    model._cache["planes"] = out
    return out


def lookup(
    inner_u: FloatArray,
) -> tuple[FloatArray, FloatArray, IntArray, float, float]:
    """Return the fields ``inner_u`` to ``per_bucket`` of :class:`Planes`."""
    n_buckets = _BUCKETS * max(len(inner_u), 1)
    lowest = float(inner_u[0]) if len(inner_u) else 0.0
    span = float(inner_u[-1]) - lowest if len(inner_u) else 0.0
    per_bucket = n_buckets / span if span > 0.0 else 0.0
    edges = lowest + np.arange(n_buckets + 1) * (span / n_buckets)
    bounds = np.concatenate(([-np.inf], inner_u, [np.inf]))
    guess = np.searchsorted(inner_u, edges) + 1
    return inner_u, bounds, guess, lowest, per_bucket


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


def _along(p: Planes, x: FloatArray, j: IntArray) -> FloatArray:
    """``t_j . x - t_j . c_j`` for rows ``x`` (3, m) and pairs ``j`` (m,) or (r, m).

    Evaluated as ``((x_0 t_0 + x_1 t_1) + x_2 t_2) - t . c`` (the same numbers
    for every layout of ``j``), in place on one gather of the table.
    """
    g = p.tangent[:4].take(j, axis=1)
    return _dot_rows(g, x, j.ndim)


def _dot_rows(g: FloatArray, x: FloatArray, ndim: int) -> FloatArray:
    """``((g_0 x_0 + g_1 x_1) + g_2 x_2) - g_3`` of gathered rows ``g``, in place."""
    xs = x.reshape((3,) + (1,) * (ndim - 1) + x.shape[1:])
    g[:3] *= xs
    out = g[0]
    out += g[1]
    out += g[2]
    out -= g[3]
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
    after :data:`_JUMPS`; the points still jumping are carried compacted. The
    pair a jump lands on, ``u_j + f`` sorted into ``u`` less one and clipped to
    the pairs, is its sorted position in ``u[1:-1]``.
    """
    rows: IntArray | None = None  # of the points still jumping; None: all
    xt, jt = x, j.copy()
    before = jt
    for _ in range(_JUMPS):
        g = p.tangent.take(jt, axis=1)
        f = _dot_rows(g, xt, 1)
        f += g[4]
        nxt = _position(p, f)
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


def _position(p: Planes, key: FloatArray) -> IntArray:
    """``np.searchsorted(p.inner_u, key)``, by a table's guess for many keys.

    The guess, the position of the start of the key's bucket, is moved up
    once; where that does not put the key between its neighbours in
    ``bounds`` (``inner_u`` is not spread evenly enough there, or the key is
    not a number) it is searched for.
    """
    if len(key) < _LOOKUP:
        return np.searchsorted(p.inner_u, key)
    b = key - p.lowest
    b *= p.per_bucket
    np.fmax(b, 0.0, out=b)
    np.fmin(b, len(p.guess) - 1, out=b)
    e = p.guess.take(b.astype(np.intp))
    e += p.bounds.take(e) < key
    ok = p.bounds.take(e) >= key
    ok &= p.bounds.take(e - 1) < key
    e -= 1
    if not ok.all():
        bad = np.flatnonzero(~ok)
        e[bad] = np.searchsorted(p.inner_u, key[bad])
    return e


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
    f0, f1 = _along(p, x, np.stack((j, j + 1)))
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
        g = _along(p, xt, _clip(at + rising, top + 1))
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
    j = _clip(np.array(pairs, dtype=np.intp), p.top)
    out = pair_ratio(model, p, x, j) <= 1.0
    rest = np.flatnonzero(~out)
    if len(rest):
        shift = np.array(_NEAR_PAIRS, dtype=np.intp)[:, None]
        near = _clip((j[rest] + shift).ravel(), p.top)
        xs = np.tile(x.take(rest, axis=1), len(_NEAR_PAIRS))
        ok = (pair_ratio(model, p, xs, near) <= 1.0).reshape(len(shift), -1)
        out[rest] = ok.any(axis=0)
        rest = rest[~out[rest]]
    if len(rest):
        out[rest] = lead_ratio(model, points[rest]) <= 1.0
    return np.asarray(out)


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
    f0, f1 = f if f is not None else _along(p, x, both)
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
    sections = model.sections
    if sections.kind == "circle":
        rho_ends = sections.radius_at(both, s)  # whatever the angle
    else:
        rho_ends = sections.radius_at(both, np.arctan2(ly, lx))
    rho = (1.0 - s) * rho_ends[0]
    rho += s * rho_ends[1]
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
    jj = _clip(j + shifts[:, None], p.top)
    f0, f1 = _along(p, x, np.stack((jj, jj + 1)))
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
    """Smallest ratio (m,) over every pair within reach of each point (few points)."""
    reach = _reach(model, p)
    tree = model._cache.get("pair_tree")
    if not isinstance(tree, cKDTree):
        tree = model._cache["pair_tree"] = cKDTree(p.centres[:-1])
    found = tree.query_ball_point(points, r=float(reach.max()))
    counts = np.fromiter(map(len, found), dtype=np.intp, count=len(found))
    out = np.full(len(points), np.inf)
    total = int(counts.sum())
    if total == 0:
        return out
    owner = np.repeat(np.arange(len(points)), counts)
    j = np.fromiter(itertools.chain.from_iterable(found), dtype=np.intp, count=total)
    # Only pairs whose planes hold the point have a finite ratio; test those
    # first (the same pairs as the distance test first).
    x = points.T.take(owner, axis=1)
    f0, f1 = _along(p, x, np.stack((j, j + 1)))
    hit = np.flatnonzero(f0 * f1 <= 0.0)
    owner, j, f0, f1 = owner[hit], j[hit], f0[hit], f1[hit]
    close = np.flatnonzero(
        np.linalg.norm(points[owner] - p.centres[j], axis=1) <= reach[j]
    )
    if len(close):
        x = points.T.take(owner[close], axis=1)
        r = pair_ratio(model, p, x, j[close], (f0[close], f1[close]))
        np.minimum.at(out, owner[close], r)
    return out


def lead_ratio(model: GeneralizedCylinder, x: FloatArray) -> FloatArray:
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
