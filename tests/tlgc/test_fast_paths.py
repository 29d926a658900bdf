"""The fast encode paths against the slow ones they replaced, kept here.

``crossings`` (the nearest-section walk and the crossing search) must give the
same bits as its former implementation (the walk from any start, also where
:func:`tlgc.nearest_sections._fine_walk` proves an answer without the whole
first window), ``frames`` the same arc lengths and
tangents to the bit and the same frames to round-off (the normal is now carried
as an angle; the former code chains rotations). The former code is copied
below unchanged, apart from names.
"""

from __future__ import annotations

import numpy as np
import pytest

import tlgc
from tlgc import crossings, frames, nearest_sections
from tlgc._tps import ThinPlateSpline, thin_plate_spline

FloatArray = np.ndarray
IntArray = np.ndarray
_TINY = 1e-12
_WALK = 8
_STRIDE = 16
_BAND = 2

HAVE_DATA = tlgc.data.paper_data_dir() is not None
needs_data = pytest.mark.skipif(
    not HAVE_DATA, reason="the paper's datasets (../shared/data/tlgc-demos) are absent"
)


# --- the former frames ----------------------------------------------------------


def arc_length(points: FloatArray) -> FloatArray:
    """Return the cumulative chord length along ``points``."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate(([0.0], np.cumsum(steps)))


def tangents(points: FloatArray) -> FloatArray:
    """Return unit tangents that stay defined where the curve almost stops."""
    u = arc_length(points)
    n = len(points)
    # A window of a mean step each way, its edge within round-off included.
    h = u[-1] / (n - 1) * (1.0 - 1e-9)
    ahead = np.minimum(np.searchsorted(u, u + h, side="left"), n - 1)
    behind = np.maximum(np.searchsorted(u, u - h, side="right") - 1, 0)
    chords = points[ahead] - points[behind]
    norms = np.linalg.norm(chords, axis=1)
    ok = norms > _TINY * max(u[-1], 1.0)
    if not ok.all():
        good = np.flatnonzero(ok)
        nearest = good[np.clip(np.searchsorted(good, np.arange(n)), 0, len(good) - 1)]
        chords = chords[nearest]
        norms = norms[nearest]
    return chords / norms[:, None]


def _any_perpendicular(v: FloatArray) -> FloatArray:
    """Return unit vectors perpendicular to each row of ``v`` (shape (m, 3))."""
    axis = np.zeros_like(v)
    axis[np.arange(len(v)), np.argmin(np.abs(v), axis=1)] = 1.0
    w = np.cross(v, axis)
    return w / np.linalg.norm(w, axis=1, keepdims=True)


def _reflection(v: FloatArray) -> FloatArray:
    """Householder reflections ``I - 2 v v^T / v^T v`` for rows of ``v``."""
    vv = np.einsum("ij,ij->i", v, v)
    return np.eye(3) - 2.0 * np.einsum("ij,ik->ijk", v, v) / vv[:, None, None]


def _minimal_rotation(a: FloatArray, b: FloatArray) -> FloatArray:
    """Rotations taking unit vectors ``a`` to ``b`` about ``a x b`` (pi if opposite)."""
    # Two reflections: across the plane normal to a, then across the plane normal
    # to a + b. For opposite vectors a + b = 0, so reflect across a plane
    # containing a instead, which gives a half turn about a perpendicular axis.
    s = a + b
    opposite = np.einsum("ij,ij->i", s, s) < _TINY
    s[opposite] = _any_perpendicular(a[opposite])
    first = np.where(opposite[:, None, None], _reflection(s), _reflection(a))
    second = np.where(opposite[:, None, None], _reflection(a), _reflection(s))
    # For opposite vectors this composes reflect(a) after reflect(perp): a half turn.
    return np.asarray(second @ first, dtype=np.float64)


def _step_rotations(points: FloatArray, t: FloatArray) -> FloatArray:
    """Rotations ``R_i`` with ``frame_{i+1} = R_i frame_i``, (n - 1, 3, 3)."""
    chords = np.diff(points, axis=0)
    scale = max(float(np.abs(points).max()), 1.0)
    c1 = np.einsum("ij,ij->i", chords, chords)
    degenerate = c1 < (_TINY * scale) ** 2
    safe_chords = np.where(degenerate[:, None], t[:-1], chords)
    h1 = _reflection(safe_chords)
    t_reflected = np.einsum("ijk,ik->ij", h1, t[:-1])
    v2 = t[1:] - t_reflected
    c2 = np.einsum("ij,ij->i", v2, v2)
    degenerate |= c2 < _TINY
    h2 = _reflection(np.where(degenerate[:, None], t[1:], v2))
    rotations = np.asarray(h2 @ h1, dtype=np.float64)
    if degenerate.any():
        rotations[degenerate] = _minimal_rotation(t[:-1][degenerate], t[1:][degenerate])
    return rotations


def _quaternions_from_rotations(r: FloatArray) -> FloatArray:
    """Return unit quaternions ``(w, x, y, z)`` of rotations ``r`` (m, 3, 3).

    Shepperd's method: the largest of the four candidate squares picks the
    numerically safe formula for each matrix.
    """
    trace = np.einsum("ijj->i", r)
    squares = np.stack(
        (
            1.0 + trace,
            1.0 + 2.0 * r[:, 0, 0] - trace,
            1.0 + 2.0 * r[:, 1, 1] - trace,
            1.0 + 2.0 * r[:, 2, 2] - trace,
        ),
        axis=1,
    )
    pick = squares.argmax(axis=1)
    big = 0.5 * np.sqrt(squares[np.arange(len(r)), pick])
    q = np.empty((len(r), 4))
    sums = {
        (0, 1): r[:, 2, 1] - r[:, 1, 2],
        (0, 2): r[:, 0, 2] - r[:, 2, 0],
        (0, 3): r[:, 1, 0] - r[:, 0, 1],
        (1, 2): r[:, 0, 1] + r[:, 1, 0],
        (1, 3): r[:, 0, 2] + r[:, 2, 0],
        (2, 3): r[:, 1, 2] + r[:, 2, 1],
    }
    for k in range(4):
        rows = pick == k
        q[rows, k] = big[rows]
        for j in range(4):
            if j != k:
                q[rows, j] = sums[(min(j, k), max(j, k))][rows] / (4.0 * big[rows])
    return q


def _quaternion_products(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton products ``a b`` of quaternion columns ``(w, x, y, z)``, (4, m)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    out = np.empty(a.shape)
    out[0] = aw * bw - ax * bx - ay * by - az * bz
    out[1] = aw * bx + ax * bw + ay * bz - az * by
    out[2] = aw * by - ax * bz + ay * bw + az * bx
    out[3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def _rotate(q: FloatArray, v: FloatArray) -> FloatArray:
    """Rotate vector ``v`` (3,) by each unit quaternion row of ``q`` (m, 4)."""
    w, u = q[:, :1], q[:, 1:]
    uv = np.cross(u, v)
    return np.asarray(v + 2.0 * (w * uv + np.cross(u, uv)), dtype=np.float64)


def _cumulative_products(rotations: FloatArray) -> FloatArray:
    """Return ``P_i = R_{i-1} ... R_0`` for ``i = 0..m`` as quaternions, (m + 1, 4).

    A Hillis-Steele scan over quaternions: ``log2(m)`` elementwise products
    instead of ``m`` sequential matrix products.
    """
    # Components as rows (4, m): every product runs along the whole scan.
    acc = np.ascontiguousarray(_quaternions_from_rotations(rotations).T)
    shift = 1
    while shift < acc.shape[1]:
        acc[:, shift:] = _quaternion_products(acc[:, shift:], acc[:, :-shift])
        shift *= 2
    # The norm as np.linalg.norm sums it: ((w^2 + x^2) + y^2) + z^2.
    acc /= np.sqrt(acc[0] ** 2 + acc[1] ** 2 + acc[2] ** 2 + acc[3] ** 2)
    return np.concatenate((np.array([[1.0, 0.0, 0.0, 0.0]]), acc.T))


def rotation_minimizing_frames(
    points: FloatArray, normal0: FloatArray | None = None
) -> FloatArray:
    """Return rotation-minimising frames along a polyline.

    Parameters
    ----------
    points : array, shape (n_points, 3)
        The directrix, in [m]. It must move (positive length).
    normal0 : array, shape (3,), optional
        Initial normal; its component along the first tangent is removed. By
        default the unit vector perpendicular to the first tangent built from the
        world axis least aligned with it.

    Returns
    -------
    world_R_frame : array, shape (n_points, 3, 3)
        Columns ``(t, n, b)``; orthonormal with det +1.
    """
    t = tangents(points)
    if normal0 is None:
        n0 = _any_perpendicular(t[:1])[0]
    else:
        n0 = normal0 - np.dot(normal0, t[0]) * t[0]
        n0 = n0 / np.linalg.norm(n0)
    products = _cumulative_products(_step_rotations(points, t))
    normals = _rotate(products, n0)
    # Remove the round-off that the chained products accumulate.
    normals -= np.einsum("ij,ij->i", normals, t)[:, None] * t
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    binormals = np.cross(t, normals)
    return np.stack((t, normals, binormals), axis=2)


# --- the former crossing search ---------------------------------------------------


def section_points(
    demos: FloatArray, directrix: FloatArray, t: FloatArray
) -> FloatArray:
    """Return every local crossing of every demonstration with each section plane.

    A sample's *local* section is the nearest directrix sample found by walking
    from its own time index (the demonstrations are time-aligned), so a loop's
    other pass never captures it. Each segment of a demonstration is tested
    against the planes of its end samples' local sections (and
    :data:`_BAND` more on either side). A demonstration that wiggles across a
    plane crosses it several times, and a section must enclose all of them for
    the demonstration to lie inside. A demonstration that does not cross a plane
    at all (it starts after the first section or ends before the last)
    contributes its sample nearest that section, projected onto the plane along
    ``t_i``. Cost is linear in ``n_points`` and ``n_demos``.

    Parameters
    ----------
    demos : array, shape (n_demos, n_points, 3)
    directrix : array, shape (n_points, 3)
    t : array, shape (n_points, 3)

    Returns
    -------
    array, shape (n_points, m, 3)
        ``m >= n_demos`` crossing points per section, [m]; rows are padded by
        repeating their first point.
    """
    n_points = len(directrix)
    _, section, points = _all_crossings(demos, directrix, t)
    order = np.argsort(section, kind="stable")
    section, points = section[order], points[order]
    counts = np.bincount(section, minlength=n_points)
    starts = np.cumsum(counts) - counts
    rank = np.arange(len(section)) - starts[section]
    out = np.repeat(points[starts][:, None, :], counts.max(), axis=1)
    out[section, rank] = points
    return out


def effective_points(
    demos: FloatArray, directrix: FloatArray, t: FloatArray
) -> FloatArray:
    """Return where each demonstration crosses each section plane (nearest ``c_i``)."""
    n_demos, n_points, _ = demos.shape
    demo, section, points = _all_crossings(demos, directrix, t)
    dist = np.linalg.norm(points - directrix[section], axis=1)
    key = demo * n_points + section
    order = np.lexsort((dist, key))
    first = order[np.unique(key[order], return_index=True)[1]]
    out = np.empty((n_points, n_demos, 3))
    out[section[first], demo[first]] = points[first]
    return out


def local_sections(demos: FloatArray, directrix: FloatArray) -> IntArray:
    """Return each sample's nearest directrix index on its own pass of the skill.

    Every :data:`_STRIDE`-th sample (an anchor) starts at its time index; a
    window of :data:`_WALK` sections on either side is searched and re-centred
    (and widened) on its best index until that index is not on the window's
    edge: a local minimum of the distance, reached by continuity from the time
    alignment. The other samples then walk the same way from the index
    interpolated between their anchors, which is usually a step or two away.

    Parameters
    ----------
    demos : array, shape (n_demos, n_points, 3)
    directrix : array, shape (n_points, 3)

    Returns
    -------
    array of int, shape (n_demos, n_points)
    """
    n_demos, n_points, _ = demos.shape
    columns = [np.ascontiguousarray(directrix[:, k]) for k in range(3)]
    anchors = np.unique(np.r_[np.arange(0, n_points, _STRIDE), n_points - 1])
    coarse = _walk(columns, demos[:, anchors].reshape(-1, 3), np.tile(anchors, n_demos))
    coarse = coarse.reshape(n_demos, len(anchors))
    samples = np.arange(n_points)
    start = np.stack([np.interp(samples, anchors, row) for row in coarse])
    fine = _walk(columns, demos.reshape(-1, 3), np.rint(start).astype(np.intp).ravel())
    return fine.reshape(n_demos, n_points)


def _walk(columns: list[FloatArray], x: FloatArray, centre: IntArray) -> IntArray:
    """Walk each point of ``x`` (m, 3) from ``centre`` to a local nearest index."""
    n_points = len(columns[0])
    centre = centre.copy()
    coords = [np.ascontiguousarray(x[:, k]) for k in range(3)]
    # Edge-padded columns: window entry j of a point is the clipped index
    # clip(centre + j - half, 0, n - 1), at centre + j - half + n here.
    padded = [np.pad(col, n_points, mode="edge") for col in columns]
    todo = np.arange(len(x))
    half = _WALK
    size = 0
    while len(todo):
        # Candidates along axis 0 and points along axis 1, so that every numpy
        # loop runs along the (long) points; the buffers are reused (fresh
        # arrays of this size would each cost page faults).
        shape = (2 * half + 1, len(todo))
        if shape[0] * shape[1] > size:
            size = shape[0] * shape[1]
            index_buf = np.empty(size, dtype=np.intp)
            dist_buf, term_buf = np.empty((2, size))
        window = index_buf[: shape[0] * shape[1]].reshape(shape)
        dist = dist_buf[: window.size].reshape(shape)
        term = term_buf[: window.size].reshape(shape)
        at = centre[todo]
        np.add(at, np.arange(n_points - half, n_points + half + 1)[:, None], out=window)
        dist.fill(0.0)
        for col, xk in zip(padded, coords, strict=True):
            col.take(window, out=term, mode="wrap")
            np.subtract(term, xk[todo], out=term)
            np.square(term, out=term)
            np.add(dist, term, out=dist)
        best = np.clip(at - half + np.argmin(dist, axis=0), 0, n_points - 1)
        on_edge = (np.abs(best - at) == half) & (best != at)
        centre[todo] = best
        todo = todo[on_edge]
        # Points still walking are far from where they started: widen the window.
        half = min(2 * half, n_points)
    return centre


def _all_crossings(
    demos: FloatArray, directrix: FloatArray, t: FloatArray
) -> tuple[IntArray, IntArray, FloatArray]:
    """All local crossings: (demo index, section index, crossing point (m, 3))."""
    n_demos, n_points, _ = demos.shape
    nearest = local_sections(demos, directrix)
    lo = np.maximum(np.minimum(nearest[:, :-1], nearest[:, 1:]) - _BAND, 0).ravel()
    hi = np.minimum(
        np.maximum(nearest[:, :-1], nearest[:, 1:]) + _BAND, n_points - 1
    ).ravel()
    counts = hi - lo + 1
    # Segment g joins samples g and g + 1 of the flattened demos; segments that
    # would join two demonstrations are not formed.
    seg_index = (
        np.arange(n_demos)[:, None] * n_points + np.arange(n_points - 1)
    ).ravel()
    owner = np.repeat(np.arange(len(lo)), counts)
    segment = seg_index[owner]
    section = (
        lo[owner]
        + np.arange(counts.sum())
        - np.repeat(np.cumsum(counts) - counts, counts)
    )
    # One coordinate at a time (a trailing axis of 3 makes numpy's loops short);
    # the dot products are summed in einsum's order, (0 + 2) + 1.
    x = [np.ascontiguousarray(demos[..., k]).ravel() for k in range(3)]
    cs = [np.ascontiguousarray(directrix[:, k])[section] for k in range(3)]
    ts = [np.ascontiguousarray(t[:, k])[section] for k in range(3)]
    x0 = [xk[segment] for xk in x]
    x1 = [xk[segment + 1] for xk in x]
    f0, f1 = (
        (p[0] - cs[0]) * ts[0] + (p[2] - cs[2]) * ts[2] + (p[1] - cs[1]) * ts[1]
        for p in (x0, x1)
    )
    # A segment ending on the plane and the next one starting there would count
    # the same crossing twice; the half-open test counts it once.
    crosses = np.flatnonzero(((f0 <= 0.0) & (f1 > 0.0)) | ((f0 >= 0.0) & (f1 < 0.0)))
    segment, section = segment[crosses], section[crosses]
    f0, f1 = f0[crosses], f1[crosses]
    frac = f0 / (f0 - f1)
    points = np.empty((len(crosses), 3))
    for k in range(3):
        a, b = x0[k][crosses], x1[k][crosses]
        points[:, k] = a + frac * (b - a)
    demo = segment // n_points
    crossed = np.zeros((n_demos, n_points), dtype=bool)
    crossed[demo, section] = True
    miss_demo, missing = np.nonzero(~crossed)
    if len(missing):
        # The sample of that demo whose local section is nearest the missing one
        # (first of equals), by a sorted search per demonstration.
        pick = np.empty(len(missing), dtype=np.intp)
        for j in np.unique(miss_demo):
            rows = np.flatnonzero(miss_demo == j)
            order = np.argsort(nearest[j], kind="stable")
            ranked = nearest[j][order]
            right = np.clip(np.searchsorted(ranked, missing[rows]), 0, n_points - 1)
            left = np.clip(right - 1, 0, n_points - 1)
            left = order[np.searchsorted(ranked, ranked[left])]
            right = order[np.searchsorted(ranked, ranked[right])]
            d_left = np.abs(nearest[j][left] - missing[rows])
            d_right = np.abs(nearest[j][right] - missing[rows])
            tie = d_left == d_right
            pick[rows] = np.where(
                d_left < d_right, left, np.where(tie, np.minimum(left, right), right)
            )
        q = demos[miss_demo, pick]
        f = np.einsum("ij,ij->i", q - directrix[missing], t[missing])
        demo = np.concatenate((demo, miss_demo))
        section = np.concatenate((section, missing))
        points = np.concatenate((points, q - f[:, None] * t[missing]))
    return demo, section, points


# --- the former TPS section map ---------------------------------------------------


def in_planes(
    self: ThinPlateSpline,
    origin: FloatArray,
    axes: FloatArray,
    x: FloatArray,
    y: FloatArray,
    centre: FloatArray,
    new_axes: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Map points given in planes and project them onto other planes.

    For plane ``i`` and sample ``j``: ``w = z(o_i + x_ij e1_i + y_ij e2_i) -
    c_i`` and ``(u_ij, v_ij) = (w . f1_i, w . f2_i)``, as :meth:`__call__`
    computes them (to round-off), without forming the points: the affine
    part of ``z`` is folded into a 2-D affine map per plane, and each kernel
    distance is summed coordinate by coordinate.

    Parameters
    ----------
    origin : array, shape (r, 3)
        ``o_i``, [m].
    axes : array, shape (r, 3, 2)
        Columns ``e1_i, e2_i`` (orthonormal).
    x, y : array, shape (r, m)
        Coordinates along them, [m].
    centre : array, shape (r, 3)
        ``c_i``, [m].
    new_axes : array, shape (r, 3, 2)
        Columns ``f1_i, f2_i``.

    Returns
    -------
    u, v : array, shape (r, m)
        [m].
    """
    sim = self.similarity
    # z(p) = p L + shift - sum_n w_n |(p - centre) / spread - p_n| (row vectors).
    a = self.affine[1:] / self.spread
    lin = sim.scale * sim.rotation.T + a
    shift = sim.translation + self.affine[0] - self.centre @ a
    base = origin @ lin + shift - centre
    # Samples along axis 0 and planes along axis 1: every numpy loop runs
    # along the (many) planes.
    xt, yt = np.ascontiguousarray(x.T), np.ascontiguousarray(y.T)
    out = []
    for k in range(2):
        f = new_axes[:, :, k]
        g = f @ lin.T
        plane = (axes[:, :, 0] * g).sum(axis=1) * xt
        plane += (axes[:, :, 1] * g).sum(axis=1) * yt
        plane += (base * f).sum(axis=1)
        out.append(plane)
    u, v = out
    wu = new_axes[:, :, 0] @ self.weights.T  # (r, L)
    wv = new_axes[:, :, 1] @ self.weights.T
    q = (origin - self.centre) / self.spread
    a1 = axes[:, :, 0] / self.spread
    a2 = axes[:, :, 1] / self.spread
    t = np.empty_like(xt)
    d2 = np.empty_like(xt)
    for n, p in enumerate(self.source):
        d2.fill(0.0)
        for k in range(3):
            np.multiply(xt, a1[:, k], out=t)
            t += yt * a2[:, k]
            t += q[:, k] - p[k]
            t *= t
            d2 += t
        dist = np.sqrt(d2)
        u -= wu[:, n] * dist
        v -= wv[:, n] * dist
    return np.ascontiguousarray(u.T), np.ascontiguousarray(v.T)


# --- tests ------------------------------------------------------------------------


def _synthetic_sets() -> list[np.ndarray]:
    rng = np.random.default_rng(4)
    sets = [
        np.array(tlgc.data.synthetic_demos(kind, n_demos=n, n_points=p, rng=rng))
        for kind, n, p in [
            ("reach", 4, 300),
            ("helix", 5, 400),
            ("arc", 3, 250),
            ("lines", 2, 120),
            ("helix", 3, 40),
        ]
    ]
    # Demos that start after the first plane and end before the last (missing
    # crossings), and one that wiggles across planes.
    s = np.linspace(0.0, 1.0, 200)
    late = np.stack((s, 0.05 * np.sin(7 * s), 0.02 * s), axis=1)
    shifted = [
        late + np.array([dx, 0.03 * j, 0.0]) for j, dx in enumerate((0, 0.2, -0.1))
    ]
    sets.append(np.stack(shifted))
    wiggle = np.stack((s + 0.05 * np.sin(60 * s), 0.1 * s, 0 * s), axis=1)
    sets.append(
        np.stack((wiggle, wiggle + np.array([0, 0.05, 0]), wiggle - [0, 0.05, 0.02]))
    )
    return sets


@pytest.mark.parametrize("case", range(7))
def test_crossings_are_the_former_ones_to_the_bit(case):
    demos = _synthetic_sets()[case]
    directrix = demos.mean(axis=0)
    t = frames.rotation_minimizing_frames(directrix)[:, :, 0]
    np.testing.assert_array_equal(
        crossings.local_sections(demos, directrix), local_sections(demos, directrix)
    )
    got = crossings.section_points(demos, directrix, t)
    np.testing.assert_array_equal(got, section_points(demos, directrix, t))
    np.testing.assert_array_equal(
        crossings.effective_points(demos, directrix, t),
        effective_points(demos, directrix, t),
    )
    if case == 5:  # demos that start after the first plane or end before the last
        f = (
            np.einsum("jkd,id->jik", demos, t)
            - np.einsum("id,id->i", directrix, t)[:, None]
        )
        crosses = (np.diff(np.sign(f), axis=2) != 0).any(axis=2)
        assert not crosses.all()
    if case == 6:  # back and forth across planes: several crossings per demo
        assert got.shape[1] > demos.shape[0]


def _walk_cases() -> list[tuple[np.ndarray, np.ndarray]]:
    """Directrices and points to walk: smooth, jittered, tight, stopping, doubling."""
    rng = np.random.default_rng(9)
    cases = []
    for demos in _synthetic_sets():
        cases.append((demos.mean(axis=0), demos.reshape(-1, 3)))
    s = np.linspace(0.0, 6.0 * np.pi, 600)
    helix = np.stack((np.cos(s), np.sin(s), 0.05 * s), axis=1)
    # Points near and far (beyond the radius of curvature) from a tight helix.
    for scale in (0.01, 0.3, 3.0):
        cases.append((helix, helix + rng.normal(scale=scale, size=helix.shape)))
    jittered = helix + rng.normal(scale=1e-3, size=helix.shape)
    cases.append((jittered, helix + rng.normal(scale=0.05, size=helix.shape)))
    line = np.stack((s, 0 * s, 0 * s), axis=1)
    stops = np.concatenate((line[:200], np.repeat(line[200:201], 30, 0), line[200:]))
    cases.append((stops, stops + rng.normal(scale=0.5, size=stops.shape)))
    back = np.concatenate((line, line[::-1] + np.array([0.0, 1e-3, 0.0])))
    cases.append((back, back + rng.normal(scale=0.2, size=back.shape)))
    # Chords of very different lengths.
    uneven = np.stack((np.cumsum(rng.uniform(0.002, 0.04, 400)), 0 * s[:400]), axis=1)
    uneven = np.column_stack((uneven, np.sin(uneven[:, 0])))
    cases.append((uneven, uneven + rng.normal(scale=0.01, size=uneven.shape)))
    # Shorter than the first window.
    for n in (4, 12):
        cases.append((helix[:n], helix[:n] + rng.normal(scale=0.05, size=(n, 3))))
    return cases


@pytest.mark.parametrize("case", range(16))
def test_walks_are_the_former_walk(case):
    directrix, x = _walk_cases()[case]
    columns = [np.ascontiguousarray(directrix[:, k]) for k in range(3)]
    n = len(directrix)
    rng = np.random.default_rng(case)
    own = np.arange(len(x)) % n
    starts = [own, np.clip(own + rng.integers(-40, 41, len(x)), 0, n - 1)]
    # Starts the fine walk gets: one or two steps from the former walk's answer.
    found = _walk(columns, x, own)
    starts.append(np.clip(found + rng.integers(-2, 3, len(x)), 0, n - 1))
    for start in starts:
        walk = nearest_sections._walk(columns, x, start)
        # The former walk wraps its window around a curve shorter than half
        # the window (it pads by n samples); the walk clips it.
        if n > _WALK:
            np.testing.assert_array_equal(walk, _walk(columns, x, start))
        np.testing.assert_array_equal(
            nearest_sections._fine_walk(columns, x, start), walk
        )


def test_certificate_proves_most_of_a_smooth_walk():
    # The fine walk's shortcut is taken (the comparison above covers its
    # answers): most points of smooth demos are proved nearest their minimum.
    demos = _synthetic_sets()[1]
    columns = [np.ascontiguousarray(demos.mean(axis=0)[:, k]) for k in range(3)]
    k1, k2, _ = nearest_sections._certificate(columns)
    assert np.isfinite(k1[8:-8]).mean() > 0.9
    assert np.isfinite(k2[8:-8]).mean() > 0.9


@pytest.mark.parametrize("noise", [0.01, 0.05])
def test_crossings_of_jittered_demos_are_the_former_ones(noise):
    # Jitter makes the local sections go back and forth, so segments hold
    # sections far from their own and some demos miss planes.
    rng = np.random.default_rng(5)
    demos = np.array(
        tlgc.data.synthetic_demos("helix", n_demos=4, n_points=300, rng=rng)
    )
    demos += rng.normal(scale=noise, size=demos.shape)
    directrix = demos.mean(axis=0)
    t = frames.rotation_minimizing_frames(directrix)[:, :, 0]
    np.testing.assert_array_equal(
        crossings.section_points(demos, directrix, t),
        section_points(demos, directrix, t),
    )


def _curves() -> list[np.ndarray]:
    out = [demos.mean(axis=0) for demos in _synthetic_sets()]
    s = np.linspace(0.0, 1.0, 50)
    line = np.stack((s, 0 * s, 0 * s), axis=1)
    out.append(line)
    # The robot stops, then turns; and a curve that comes straight back.
    out.append(
        np.concatenate(
            (line, np.repeat(line[-1:], 5, 0), line[1:] + np.array([0.0, 1.0, 0.0]))
        )
    )
    back = np.stack((1.0 - s[1:], 0 * s[1:] + 1e-13, 0 * s[1:]), axis=1)
    out.append(np.concatenate((line, back)))
    return out


@pytest.mark.parametrize("case", range(10))
def test_frames_are_the_former_ones_to_round_off(case):
    curve = _curves()[case]
    np.testing.assert_array_equal(frames.arc_length(curve), arc_length(curve))
    np.testing.assert_array_equal(frames.tangents(curve), tangents(curve))
    got = frames.rotation_minimizing_frames(curve)
    np.testing.assert_allclose(got, rotation_minimizing_frames(curve), atol=1e-13)
    normal0 = np.array([0.3, -1.0, 0.2])
    np.testing.assert_allclose(
        frames.rotation_minimizing_frames(curve, normal0),
        rotation_minimizing_frames(curve, normal0),
        atol=1e-13,
    )
    gram = np.einsum("ijk,ijl->ikl", got, got)
    np.testing.assert_allclose(gram, np.broadcast_to(np.eye(3), gram.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(got), 1.0, atol=1e-14)


@needs_data
@pytest.mark.parametrize("name", tlgc.data.PAPER_DATASETS)
def test_paper_crossings_are_the_former_ones(name):
    demos, _ = tlgc.data.load_paper_dataset(name)
    directrix = demos.mean(axis=0)
    world_R_frame = frames.rotation_minimizing_frames(directrix)
    np.testing.assert_allclose(
        world_R_frame, rotation_minimizing_frames(directrix), atol=1e-13
    )
    t = world_R_frame[:, :, 0]
    np.testing.assert_array_equal(
        crossings.section_points(demos, directrix, t),
        section_points(demos, directrix, t),
    )
    np.testing.assert_array_equal(
        crossings.effective_points(demos, directrix, t),
        effective_points(demos, directrix, t),
    )


@pytest.mark.parametrize("kind", ["circle", "ellipse", "spline"])
def test_tps_plane_map_is_the_former_one_to_round_off(kind):
    demos = _synthetic_sets()[1]
    model = tlgc.encode(demos, cross_section=kind)
    rng = np.random.default_rng(8)
    source = model.directrix[np.linspace(0, model.n_points - 1, 5).astype(int)]
    target = source + rng.normal(scale=0.05, size=source.shape)
    z = thin_plate_spline(source, target)
    new = frames.rotation_minimizing_frames(z(model.directrix))
    x, y = rng.normal(scale=0.02, size=(2, model.n_points, 24))
    args = (
        model.directrix,
        model.frames[:, :, 1:],
        x,
        y,
        z(model.directrix),
        new[:, :, 1:],
    )
    got = z.in_planes(*args)
    expected = in_planes(z, *args)
    for a, b in zip(got, expected, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-15 * np.abs(b).max())
    # And they are the 3-D map, projected.
    w = z(
        (
            args[0][:, None]
            + x[..., None] * args[1][:, None, :, 0]
            + y[..., None] * args[1][:, None, :, 1]
        ).reshape(-1, 3)
    )
    w = w.reshape(*x.shape, 3) - args[4][:, None]
    np.testing.assert_allclose(
        got[0], np.einsum("imk,ik->im", w, new[:, :, 1]), atol=1e-14
    )
