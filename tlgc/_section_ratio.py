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
    """``axis_j . x - dot_j`` for rows ``x`` (3, m) and pairs ``j`` (m,)."""
    return x[0] * axis[0, j] + x[1] * axis[1, j] + x[2] * axis[2, j] - dot[j]


def walk(p: Planes, x: FloatArray, j: IntArray) -> IntArray:
    """Pair (m,) whose planes hold rows ``x`` (3, m), from the hint ``j``.

    Where the walk does not settle between two planes the pair it ends on is
    returned (the callers check it).
    """
    j = np.clip(j, 0, p.top)
    todo = np.arange(x.shape[1])
    before = j.copy()
    for _ in range(_JUMPS):
        jt = j[todo]
        f = _along(p.t, p.ct, x[:, todo], jt)
        target = np.searchsorted(p.u, p.u[jt] + f) - 1
        nxt = np.clip(target, 0, p.top)
        j[todo] = nxt
        # Settled, or bouncing between two pairs (the unit steps decide).
        go = (nxt != jt) & (nxt != before[todo])
        before[todo] = jt
        todo = todo[go]
        if len(todo) == 0:
            break
    todo = np.arange(x.shape[1])
    before = j.copy()
    for _ in range(_STEPS):
        jt = j[todo]
        xt = x[:, todo]
        f0 = _along(p.t, p.ct, xt, jt)
        f1 = _along(p.t, p.ct, xt, jt + 1)
        move = (f1 > 0.0).astype(np.intp) - (f0 < 0.0).astype(np.intp)
        move[f0 * f1 <= 0.0] = 0
        nxt = np.clip(jt + move, 0, p.top)
        go = (nxt != jt) & (nxt != before[todo])
        j[todo] = np.where(nxt == before[todo], jt, nxt)
        before[todo] = jt
        todo = todo[go]
        if len(todo) == 0:
            break
    return j


def pair_ratio(
    model: GeneralizedCylinder, p: Planes, x: FloatArray, j: IntArray
) -> FloatArray:
    """Ratio (m,) of rows ``x`` (3, m) in pairs ``j``; ``inf`` where not between."""
    f0 = _along(p.t, p.ct, x, j)
    f1 = _along(p.t, p.ct, x, j + 1)
    denom = f0 - f1
    s = np.divide(f0, denom, out=np.zeros_like(f0), where=denom != 0.0)
    lx = (1.0 - s) * _along(p.n, p.cn, x, j) + s * _along(p.n, p.cn, x, j + 1)
    ly = (1.0 - s) * _along(p.b, p.cb, x, j) + s * _along(p.b, p.cb, x, j + 1)
    theta = np.arctan2(ly, lx)
    sections = model.sections
    rho = (1.0 - s) * sections.radius_at(j, theta)
    rho += s * sections.radius_at(j + 1, theta)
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
    j = walk(p, x, np.asarray(hint, dtype=np.intp).copy())
    best = pair_ratio(model, p, x, j)
    todo = np.flatnonzero(best > 1.0)
    for shift in range(-AROUND, AROUND + 1):
        if shift == 0 or len(todo) == 0:
            continue
        jj = np.clip(j[todo] + shift, 0, p.top)
        xt = x[:, todo]
        f0 = _along(p.t, p.ct, xt, jj)
        f1 = _along(p.t, p.ct, xt, jj + 1)
        hit = np.flatnonzero(f0 * f1 <= 0.0)
        if len(hit):
            rows = todo[hit]
            r = pair_ratio(model, p, x[:, rows], jj[hit])
            best[rows] = np.minimum(best[rows], r)
    todo = np.flatnonzero(best > 1.0)
    if len(todo):
        best[todo] = np.minimum(best[todo], _lead_ratio(model, points[todo]))
    todo = np.flatnonzero(~np.isfinite(best))
    if len(todo):
        best[todo] = _any_pair_ratio(model, p, points[todo])
    return best, j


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
    r = pair_ratio(model, p, x, j)
    np.minimum.at(out, owner, r)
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
