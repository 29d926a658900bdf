"""Start exactly at the start: the depth of a start and the join onto the skill.

Notation: ``t_0`` is the first section's tangent and ``z = t_0 . (p - c_0)`` the
*depth* of a start ``p`` (negative behind the first plane). The demonstrations
start at different depths, so a start may lie off the first plane within the
*start band* ``-lead_in <= z <= ahead``: ``lead_in`` is the cylinder's lead-in
(:attr:`GeneralizedCylinder.lead`, the deepest demonstration sample behind the
plane) and ``ahead`` the farthest a demonstration's first sample lies past it.
A start beyond the band is refused (``outside="raise"``) or moved along
``t_0`` onto its nearer edge (``outside="clamp"``).

Both correspondences (:mod:`tlgc.polar`, :mod:`tlgc.correspondence`) reproduce
from the start's place in the first section and return a path ``P`` whose first
point ``P_0`` may differ from the start by ``d = p - P_0``: the start's depth
``z = t_0 . d`` off the first plane (and, for ``"demos"``, the blend's own
depth). The join re-times ``P`` and fades the rest out:

    path_i = P(u_i + sigma_i z) + sigma_i r,     r = p - P(z),

with ``P(v)`` the path at directrix arc length ``v`` (linear between samples,
and ``P_0 + v t_0`` for ``v < 0``: straight through the lead-in), ``u_i`` the
directrix arc length and the minimum-jerk fade ``sigma_i = 1 - (10 s^3 -
15 s^4 + 6 s^5)``, ``s = min(u_i / L, 1)``, over ``L = FADE * |d|``. So the
path starts exactly at ``p`` (``sigma_0 = 1``), runs along ``P`` itself (a start
behind the plane comes in through the lead-in along ``t_0``, where ``r = 0``),
and joins it with continuous velocity and acceleration. ``FADE = 4`` keeps the
steepest slope of the fade, ``1.875 / FADE``, below 1/2: the re-timed parameter
``u_i + sigma_i z`` keeps growing. A start within round-off of ``P_0`` gets
``P`` unchanged (the paper's reproduction, bit for bit, from a start on the
first plane).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from tlgc._section_planes import round_off
from tlgc.containment import keep_inside
from tlgc.cylinder import GeneralizedCylinder
from tlgc.exceptions import InvalidInput

FloatArray = npt.NDArray[np.float64]

#: Length of the join as a multiple of the start's offset ``|d|``.
FADE = 4.0


def start_band(model: GeneralizedCylinder) -> tuple[float, float]:
    """Return the depths ``(-lead_in, ahead)`` a start may have, [m]."""
    cached = model._cache.get("start_band")
    if isinstance(cached, tuple):
        return cached  # type: ignore[return-value]
    first = model.trimmed_demos[:, 0]
    ahead = float(max(((first - model.directrix[0]) @ model.frames[0, :, 0]).max(), 0))
    band = (-model.lead[0], ahead)
    model._cache["start_band"] = band
    return band


def check_depths(
    model: GeneralizedCylinder, starts: FloatArray, outside: str
) -> FloatArray:
    """Return the starts (k, 3), moved into the start band if ``outside="clamp"``.

    Raises
    ------
    InvalidInput
        A start beyond the band with ``outside="raise"``.
    """
    lo, hi = start_band(model)
    tol = round_off(model)
    t0 = model.frames[0, :, 0]
    depth = (starts - model.directrix[0]) @ t0
    bad = (depth < lo - tol) | (depth > hi + tol)
    if not bad.any():
        return starts
    if outside == "raise":
        i = int(np.argmax(bad))
        where = "behind" if depth[i] < 0 else "past"
        raise InvalidInput(
            f"start {starts[i].tolist()} must lie within the demonstrations' start "
            f"depths, {lo:.6g} to {hi:.6g} m along the first tangent; it lies "
            f"{abs(depth[i]):.6g} m {where} the first section's plane; pass "
            "outside='clamp' to move it along the tangent onto that band"
        )
    moved = np.clip(depth, lo, hi) - depth
    return np.asarray(starts + moved[:, None] * t0, dtype=np.float64)


def join_inside(
    model: GeneralizedCylinder,
    paths: FloatArray,
    starts: FloatArray,
    leaving: npt.NDArray[np.bool_] | None = None,
) -> FloatArray:
    """:func:`join_start` in place, then hold the joined paths inside the cylinder.

    A path of either correspondence from a start on the first plane lies inside;
    the join from a start off it runs the first samples off the path, where they
    can leave. Those samples, and every sample of the rows ``leaving`` (k,)
    marks, are drawn in where they leave (:func:`tlgc.containment.keep_inside`,
    first asking the section pair the join took each sample from); the other
    rows come back unchanged (the paper's reproduction, bit for bit).
    """
    whole = np.zeros(len(paths), dtype=bool) if leaving is None else leaving
    paths, moved, v, sigma = _join(model, paths, starts)
    rows = np.flatnonzero(whole)
    if len(rows):
        keep_inside(model, paths, rows=rows)
    part = ~whole[moved]
    if part.any():
        # Samples 1 .. reach - 1 (the start does not move) took P at v[:, 2:],
        # between the path's samples j and j + 1: that pair's planes.
        # A sample past its own row's fade (sigma_i = 0) is the path's own: -1,
        # nothing to ask. (v_i = u_i does not tell: a start on the first plane,
        # z = 0, off the path's first point is joined sideways, sigma_i r.)
        # A sample taken behind the first plane (v < 0, the lead-in) asks the
        # first pair, then the lead-in (tlgc._section_ratio.held); -1 there
        # once passed it as known inside (reaching1, splines: out by 12 %).
        rows, v = moved[part], v[part, 2:]
        u = model.arc_length[: paths.shape[1]]
        pairs = np.maximum(np.searchsorted(u, v, side="right") - 1, 0)
        pairs[sigma[part, 1:] == 0.0] = -1
        keep_inside(model, paths, v.shape[1] + 1, pairs, rows)
    return paths


def join_start(
    model: GeneralizedCylinder,
    paths: FloatArray,
    starts: FloatArray,
    *,
    in_place: bool = False,
) -> FloatArray:
    """Return ``paths`` (k, K, 3) joined from ``starts`` (k, 3) (module notes).

    Rows whose first point is within round-off of their start come back
    unchanged (the same array when no row changes). ``in_place`` writes the
    join into ``paths`` (for callers that own it).
    """
    return _join(model, paths if in_place else paths.copy(), starts)[0]


def _join(
    model: GeneralizedCylinder, paths: FloatArray, starts: FloatArray
) -> tuple[FloatArray, npt.NDArray[np.intp], FloatArray, FloatArray]:
    """:func:`join_start` in place; the rows it moved, ``v`` and ``sigma``.

    ``v`` (m, 1 + reach): the arc lengths ``z, u_i + sigma_i z`` at which it
    took ``P`` for the start and each of the first ``reach`` samples it
    changed; ``sigma`` (m, reach) the fade of those samples.
    """
    offset = starts - paths[:, 0]
    size = np.linalg.norm(offset, axis=1)
    moved = np.flatnonzero(size > round_off(model))
    if len(moved) == 0:
        return paths, moved, np.zeros((0, 1)), np.zeros((0, 0))
    u = model.arc_length[: paths.shape[1]]
    t0 = model.frames[0, :, 0]
    length = FADE * size[moved]
    reach = max(int(np.searchsorted(u, float(length.max()), side="right")), 1)
    s = np.minimum(u[None, :reach] / length[:, None], 1.0)
    sigma = 1.0 - s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
    depth = offset[moved] @ t0
    # P(v) of every moved path at v = u_i + sigma_i z (and at v = z), at once.
    v = np.concatenate((depth[:, None], u[None, :reach] + sigma * depth[:, None]), 1)
    along = _along(paths, moved, u, t0, v)
    rest = starts[moved] - along[:, 0]
    paths[moved, :reach] = along[:, 1:] + sigma[..., None] * rest[:, None]
    paths[moved, 0] = starts[moved]
    return paths, moved, v, sigma


def _along(
    paths: FloatArray,
    rows: npt.NDArray[np.intp],
    u: FloatArray,
    t0: FloatArray,
    v: FloatArray,
) -> FloatArray:
    """``P(v)`` (k, m, 3) of rows ``rows`` (k,) of paths (n, K, 3) at ``v`` (k, m).

    ``v`` are arc lengths; only the samples it takes are read (no copy of the
    rows).
    """
    j = np.clip(np.searchsorted(u, v, side="right") - 1, 0, len(u) - 2)
    step = u[j + 1] - u[j]
    frac = np.divide(v - u[j], step, out=np.zeros_like(v), where=step > 0.0)
    frac = np.clip(frac, 0.0, 1.0)[..., None]
    rows = rows[:, None]
    inner = (1.0 - frac) * paths[rows, j] + frac * paths[rows, j + 1]
    behind = v < 0.0
    first = np.broadcast_to(paths[rows, 0], inner.shape)
    inner[behind] = first[behind] + v[behind, None] * t0
    return np.asarray(inner, dtype=np.float64)
