"""Moving frames along a directrix: robust tangents and rotation-minimising frames.

Notation: the directrix ``c`` has shape ``(n_points, 3)``; the frame at sample ``i``
is ``world_R_frame[i]``, a rotation whose columns are the unit tangent ``t``, the
normal ``n`` and the binormal ``b = t x n`` (right-handed, det +1).

The frames are Bishop (parallel-transport, rotation-minimising) frames computed
with the double-reflection method of Wang et al., "Computation of rotation
minimizing frames", ACM TOG 27(1), 2008. Each step's rotation depends only on the
curve, so all steps are built at once. The normal is carried as its angle from a
reference normal ``u_i`` at each sample (any unit vector perpendicular to ``t_i``):
a step adds the angle between ``u_i`` mirrored twice and ``u_{i+1}``, and a
cumulative sum chains the steps: no Python loop over samples, and no product of
rotations.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

# A chord or a tangent change this small relative to the curve's mean step is
# treated as zero (a robot standing still, or a sampled straight line).
_TINY = 1e-12
# Relative slack of the tangent's window (a mean step of arc length each way).
_WINDOW_SLACK = 1e-9


def _columns(a: FloatArray) -> list[FloatArray]:
    """Return the columns of ``a`` (m, 3) as three contiguous arrays (m,)."""
    return [np.ascontiguousarray(a[:, k]) for k in range(3)]


def _dot(a: list[FloatArray], b: list[FloatArray]) -> FloatArray:
    """Row-wise dot products of column lists, summed as ``np.linalg.norm`` sums."""
    return np.asarray(a[0] * b[0] + a[1] * b[1] + a[2] * b[2], dtype=np.float64)


def _cross(a: list[FloatArray], b: list[FloatArray]) -> list[FloatArray]:
    """Row-wise cross products of column lists."""
    return [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]


def arc_length(points: FloatArray) -> FloatArray:
    """Return the cumulative chord length along ``points``.

    Parameters
    ----------
    points : array, shape (n_points, 3)
        A polyline, in [m].

    Returns
    -------
    u : array, shape (n_points,)
        ``u[0] = 0`` and ``u[i]`` the length of the polyline up to sample ``i``, [m].
    """
    return _arc_length(_steps(_columns(points)))


def _steps(columns: list[FloatArray]) -> list[FloatArray]:
    """Chords between consecutive samples, coordinate by coordinate, each (n - 1,)."""
    return [col[1:] - col[:-1] for col in columns]


def _arc_length(steps: list[FloatArray]) -> FloatArray:
    """:func:`arc_length` of the polyline with these chords (:func:`_steps`)."""
    # Coordinate by coordinate (a reduction over a trailing axis of 3 is slow),
    # summed in the order of np.linalg.norm.
    u = np.empty(len(steps[0]) + 1)
    u[0] = 0.0
    np.cumsum(np.sqrt(_dot(steps, steps)), out=u[1:])
    return u


def tangents(points: FloatArray) -> FloatArray:
    """Return unit tangents that stay defined where the curve almost stops.

    The tangent at sample ``i`` is the chord between the samples one mean step of
    arc length before and after it (one-sided at the ends). Where the curve
    stands still the window widens until the curve has moved, so the tangent
    neither flips nor becomes NaN; on an evenly sampled curve it is the central
    difference.

    Parameters
    ----------
    points : array, shape (n_points, 3)
        A polyline that moves (its length is positive), in [m].

    Returns
    -------
    t : array, shape (n_points, 3)
        Unit tangents.
    """
    columns = _columns(points)
    t = _tangents(columns, _steps(columns))
    out = np.empty((len(points), 3))
    for k in range(3):
        out[:, k] = t[k]
    return out


def _tangents(columns: list[FloatArray], steps: list[FloatArray]) -> list[FloatArray]:
    """:func:`tangents` of the polyline ``columns`` (chords ``steps``), by column."""
    u = _arc_length(steps)
    n = len(u)
    h = u[-1] / (n - 1)
    # A sample within round-off of the window's edge is on it: on an evenly
    # sampled curve the neighbours, whatever the last bits of u (else the window
    # of one sample or two, and so the tangent, flipped with them).
    reach = h * (1.0 - _WINDOW_SLACK)
    ahead = np.minimum(np.searchsorted(u, u + reach, side="left"), n - 1)
    behind = np.maximum(np.searchsorted(u, u - reach, side="right") - 1, 0)
    chords = [col.take(ahead) - col.take(behind) for col in columns]
    norms = np.sqrt(_dot(chords, chords))
    ok = norms > _TINY * max(u[-1], 1.0)
    if not ok.all():
        # A chord of zero length despite a positive window: the curve came back to
        # where it was. Borrow the nearest valid tangent.
        good = np.flatnonzero(ok)
        nearest = good[np.clip(np.searchsorted(good, np.arange(n)), 0, len(good) - 1)]
        chords = [c[nearest] for c in chords]
        norms = norms[nearest]
    return [c / norms for c in chords]


def _any_perpendicular(v: list[FloatArray]) -> list[FloatArray]:
    """Return unit vectors perpendicular to unit rows ``v`` (columns, each (m,)).

    ``v x e_k`` normalised, with ``e_k`` the world axis least aligned with the
    row (the first of equals).
    """
    a = [np.abs(vk) for vk in v]
    pick_x = (a[0] <= a[1]) & (a[0] <= a[2])
    pick_y = ~pick_x & (a[1] <= a[2])
    zero = np.zeros_like(v[0])
    # v x e_x = (0, v_z, -v_y), v x e_y = (-v_z, 0, v_x), v x e_z = (v_y, -v_x, 0).
    w = [
        np.where(pick_x, zero, np.where(pick_y, -v[2], v[1])),
        np.where(pick_x, v[2], np.where(pick_y, zero, -v[0])),
        np.where(pick_x, -v[1], np.where(pick_y, v[0], zero)),
    ]
    length = np.sqrt(_dot(w, w))
    return [wk / length for wk in w]


def _reflect(u: list[FloatArray], v: list[FloatArray]) -> list[FloatArray]:
    """Mirror rows ``u`` across the planes normal to rows ``v`` (columns, (m,))."""
    s = 2.0 * _dot(u, v) / _dot(v, v)
    return [uk - s * vk for uk, vk in zip(u, v, strict=True)]


def _step_mirrors(
    points: FloatArray, t: list[FloatArray], chords: list[FloatArray]
) -> tuple[list[FloatArray], list[FloatArray]]:
    """Return the mirrors' normals ``v1, v2`` of each step (columns, each (n - 1,)).

    ``chords`` are the steps between samples (:func:`_steps`).

    ``frame_{i+1} = H(v2_i) H(v1_i) frame_i`` with ``H(v) = I - 2 v v^T / v^T v``.
    Double reflection (Wang et al. 2008): across the plane normal to the chord,
    then across the plane normal to the reflected tangent's gap to the next
    tangent. Where either vector vanishes, the mirrors of the minimal rotation
    between the tangents instead: ``t_i`` then ``t_i + t_{i+1}``, or, if the
    tangents are opposite, a perpendicular of ``t_i`` then ``t_i`` (a half turn).
    """
    scale = max(float(np.abs(points).max()), 1.0)
    t0 = [tk[:-1] for tk in t]
    t1 = [tk[1:] for tk in t]
    degenerate = _dot(chords, chords) < (_TINY * scale) ** 2
    v1 = [np.where(degenerate, a, c) for a, c in zip(t0, chords, strict=True)]
    along = 2.0 * _dot(v1, t0) / _dot(v1, v1)
    v2 = [b - (a - along * v) for a, b, v in zip(t0, t1, v1, strict=True)]
    degenerate |= _dot(v2, v2) < _TINY
    rows = np.flatnonzero(degenerate)
    if len(rows):
        a = [tk[rows] for tk in t0]
        s = [ak + tk[rows] for ak, tk in zip(a, t1, strict=True)]
        opposite = _dot(s, s) < _TINY
        perpendicular = _any_perpendicular(a)
        for k in range(3):
            v1[k][rows] = np.where(opposite, perpendicular[k], a[k])
            v2[k][rows] = np.where(opposite, a[k], s[k])
    return v1, v2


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
    columns = _columns(points)
    steps = _steps(columns)
    tc = _tangents(columns, steps)
    u = _any_perpendicular(tc)
    w = _cross(tc, u)
    if normal0 is None:
        angle0 = 0.0
    else:
        t0 = np.array([tk[0] for tk in tc])
        n0 = normal0 - np.dot(normal0, t0) * t0
        u0, w0 = (np.array([ak[0] for ak in a]) for a in (u, w))
        angle0 = float(np.arctan2(n0 @ w0, n0 @ u0))
    # u_i carried to sample i + 1 by the step's two mirrors, then its angle from
    # u_{i+1} about t_{i+1}: the step's change of the normal's angle.
    v1, v2 = _step_mirrors(points, tc, steps)
    carried = _reflect(_reflect([a[:-1] for a in u], v1), v2)
    step = np.arctan2(
        _dot(carried, [a[1:] for a in w]), _dot(carried, [a[1:] for a in u])
    )
    angle = np.empty(len(points))
    angle[0] = angle0
    np.cumsum(step, out=angle[1:])
    angle[1:] += angle0
    cos, sin = np.cos(angle), np.sin(angle)
    out = np.empty((len(points), 3, 3))
    for k in range(3):
        out[:, k, 0] = tc[k]
        out[:, k, 1] = cos * u[k] + sin * w[k]
        out[:, k, 2] = cos * w[k] - sin * u[k]
    return out


def turned(world_R_frame: FloatArray, angle: float) -> FloatArray:
    """Return frames turned about their tangents by ``angle`` [rad].

    The normal becomes ``cos(angle) n + sin(angle) b``: a point's local
    coordinates ``(x, y)`` become ``(c x + s y, -s x + c y)``. Rotation-
    minimising frames stay rotation-minimising.
    """
    if angle == 0.0:
        return world_R_frame
    c, s = np.cos(angle), np.sin(angle)
    out = world_R_frame.copy()
    out[:, :, 1] = c * world_R_frame[:, :, 1] + s * world_R_frame[:, :, 2]
    out[:, :, 2] = -s * world_R_frame[:, :, 1] + c * world_R_frame[:, :, 2]
    return out


def turned_to(world_R_frame: FloatArray, index: int, normal: FloatArray) -> FloatArray:
    """Return frames turned about their tangents so frame ``index`` has ``normal``.

    Every frame turns by the same angle (:func:`turned`); ``normal``'s component
    along the tangent is ignored, and a ``normal`` along the tangent leaves the
    frames as they are.

    Parameters
    ----------
    world_R_frame : array, shape (n_points, 3, 3)
        Columns ``(t, n, b)``.
    index : int
        The frame whose normal is set.
    normal : array, shape (3,)

    Returns
    -------
    array, shape (n_points, 3, 3)
    """
    t, n, b = (world_R_frame[index, :, k] for k in range(3))
    v = normal - np.dot(normal, t) * t
    if np.linalg.norm(v) <= 1e-9 * np.linalg.norm(normal):
        return world_R_frame
    return turned(world_R_frame, float(np.arctan2(np.dot(v, b), np.dot(v, n))))
