"""Where the demonstrations start before the first plane and end past the last.

The demonstrations start and end at different depths along the skill: some of
their first samples lie behind the first section's plane (the *lead-in*), some
of their last beyond the last one (the *lead-out*). The cylinder sweeps its
first (last) section straight along its tangent over those depths
(:attr:`tlgc.cylinder.GeneralizedCylinder.lead`), and :func:`cover` widens the
end sections where a lead sample lies outside the cylinder (its sweep and its
sections both), so that every kept demonstration sample lies inside.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from tlgc.cross_sections import CrossSections

__all__ = ["cover", "samples"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

# Relative room left past the farthest lead sample an end section is widened to
# hold (far above round-off, far below any tolerance of the fit).
_CLEAR = 1e-6


def samples(
    demos: FloatArray, directrix: FloatArray, world_R_frame: FloatArray
) -> tuple[BoolArray, BoolArray, FloatArray, FloatArray]:
    """Return the lead-in and lead-out samples of kept demos (n, k, 3), and depths.

    Lead-in: a sample in its demonstration's first half behind the first plane,
    up to the last one there; lead-out: in the second half beyond the last
    plane, from the first one there. The depths are those of the first half
    along the first tangent (n, k // 2; negative behind the plane) and of the
    second half along the last one (n, k - k // 2).
    """
    k = demos.shape[1]
    half = k // 2
    ahead = (demos[:, :half] - directrix[0]) @ world_R_frame[0, :, 0]
    beyond = (demos[:, half:] - directrix[-1]) @ world_R_frame[-1, :, 0]
    lead_in = np.zeros(demos.shape[:2], dtype=bool)
    lead_out = np.zeros(demos.shape[:2], dtype=bool)
    behind = ahead < 0.0
    last = half - 1 - np.argmax(behind[:, ::-1], axis=1)
    lead_in[:, :half] = behind.any(axis=1)[:, None] & (np.arange(half) <= last[:, None])
    past = beyond > 0.0
    first = np.argmax(past, axis=1)
    lead_out[:, half:] = past.any(axis=1)[:, None] & (
        np.arange(k - half) >= first[:, None]
    )
    return lead_in, lead_out, ahead, beyond


def cover(
    sections: CrossSections,
    points: tuple[FloatArray, FloatArray],
    directrix: FloatArray,
    world_R_frame: FloatArray,
    half_width: int,
) -> FloatArray | None:
    """Scale factors (n_sections,) that make the end sweeps hold ``points``.

    ``points``: the lead-in and lead-out samples (m, 3) found outside the
    cylinder. Where one's projection on the first (last) plane has a ratio
    ``r > 1`` there, that section is scaled by the largest such ``r`` (and
    :data:`_CLEAR` more) and its neighbours by a share falling linearly to 1
    over ``half_width`` samples (so the sections still change smoothly). None
    where nothing needs it.
    """
    n = sections.n_sections
    out = np.ones(n)
    steps = np.arange(n)
    for pts, index in zip(points, (0, n - 1), strict=True):
        if len(pts) == 0:
            continue
        local = (pts - directrix[index]) @ world_R_frame[index][:, 1:]
        rho = sections.radius_at(
            np.full(len(local), index, dtype=np.intp),
            np.arctan2(local[:, 1], local[:, 0]),
        )
        need = float((np.hypot(local[:, 0], local[:, 1]) / rho).max())
        if need > 1.0:
            # A little past the sample: held exactly, its ratio was 1 up to
            # round-off, and the demos' blend factors (which squeeze a demo
            # sample outside) tipped one way or the other with the world's frame.
            need *= 1.0 + _CLEAR
            share = np.clip(1.0 - np.abs(steps - index) / (half_width + 1), 0.0, 1.0)
            out = np.maximum(out, 1.0 + (need - 1.0) * share)
    return out if (out > 1.0).any() else None
