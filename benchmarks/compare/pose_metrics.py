"""Metrics of reproduced poses against the demonstrated ones, index by index.

Arrays are time-aligned: demos ``(n, K, 3)`` / ``(n, K, 4)`` and reproductions
``(k, K, 3)`` / ``(k, K, 4)``; quaternions scalar-last ``(x, y, z, w)``; angles are
geodesic (the angle of the relative rotation, 0 to 180 degrees).

Two orientation tests, both by sample index:

* the *cone*: ``tlgc.contains(model, ..., orientations=..., index=i)`` of one TLGC
  model of the same demos, so that every method is judged by the same cone (its
  half-angle is the largest demo-to-mean angle enlarged by 5 %, at least 1 deg);
* the *demo ball*, computed here without TLGC: at each index, the chordal mean of
  the demos' orientations and the largest angle of a demo from it; an
  orientation is inside when it is no farther from that mean (round-off slack
  ``1e-6`` relative). No margin: a demo's own orientation lies on or inside it.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
import numpy.typing as npt

import tlgc
from benchmarks.compare import metrics
from benchmarks.compare.demo_space import DemoSpace
from benchmarks.compare.pose_methods import chordal_mean
from tlgc import quaternions as quat

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Relative round-off slack of the demo ball's radius.
BALL_SLACK = 1e-6


@dataclass(frozen=True)
class DemoBall:
    """The demonstrated orientations per index: a mean and a radius, TLGC-free.

    Attributes
    ----------
    mean : array, shape (K, 4)
        Chordal mean of the demos' orientations at each index (world).
    radius : array, shape (K,)
        Largest geodesic angle of a demo from ``mean``, [rad].
    """

    mean: FloatArray
    radius: FloatArray

    def inside(self, orientations: FloatArray) -> BoolArray:
        """Whether orientations ``(k, K, 4)`` lie in the ball of their index."""
        angle = quat.angle_between(self.mean[None], orientations)
        return np.asarray(angle <= self.radius * (1.0 + BALL_SLACK))


def demo_ball(orientations: FloatArray) -> DemoBall:
    """Return the demo ball of demonstrated orientations ``(n, K, 4)``."""
    mean = chordal_mean(orientations)
    radius = quat.angle_between(mean[None], orientations).max(axis=0)
    return DemoBall(mean, radius)


def mean_pairwise_angle(q: FloatArray) -> float:
    """Mean over pairs of the geodesic angle between quaternions ``(k, 4)``, [rad]."""
    pairs = list(combinations(range(len(q)), 2))
    if not pairs:
        return 0.0
    return float(np.mean([quat.angle_between(q[a], q[b]) for a, b in pairs]))


def evaluate_poses(
    positions: FloatArray,
    orientations: FloatArray,
    start_positions: FloatArray,
    start_orientations: FloatArray,
    demo_positions: FloatArray,
    demo_orientations: FloatArray,
    space: DemoSpace,
    judge: tlgc.GeneralizedCylinder,
    n_own: int,
) -> dict[str, float]:
    """All metrics of one method's reproductions on one pose set.

    Parameters
    ----------
    positions, orientations : arrays, shapes (k, K, 3), (k, K, 4)
        The reproductions, one per start.
    start_positions, start_orientations : arrays, shapes (k, 3), (k, 4)
        The requested starts.
    demo_positions, demo_orientations : arrays, shapes (n, K, 3), (n, K, 4)
        The demonstrations.
    space : DemoSpace
        The demos' time-indexed position space (``benchmarks.compare.demo_space``).
    judge : GeneralizedCylinder
        TLGC's model of the same demos with orientations: its cone and cylinder
        judge every method.
    n_own : int
        The first ``n_own`` starts are the demos' own first poses.

    Returns
    -------
    dict
        ``orient_nearest`` mean over paths of the mean angle to the nearest demo
        (by orientation) [rad]; ``in_cone`` (``_own`` / ``_between``) fraction of
        samples inside the judge's cone of their index; ``in_ball`` (``_own`` /
        ``_between``) inside the demo ball; ``inside`` (``_own`` / ``_between``)
        positions inside ``space``; ``in_cylinder`` positions inside the judge's
        cylinder; ``start_error`` / ``end_error`` [m] as in
        :func:`benchmarks.compare.metrics.evaluate`; ``orient_start_error`` angle
        of the first orientation to the requested one, ``orient_end_error`` of the
        last to the chordal mean of the demos' last [rad]; ``orient_end_spread``
        mean pairwise angle of the last orientations over the demos' own.
    """
    k, n_points = positions.shape[:2]
    index = np.broadcast_to(np.arange(n_points), (k, n_points))
    judged = tlgc.contains(judge, positions, orientations=orientations, index=index)
    assert isinstance(judged, tlgc.PoseInside)
    position = metrics.evaluate(
        positions,
        start_positions,
        demo_positions,
        space,
        n_own=n_own,
        in_cylinder=judged.position,
    )
    ball = demo_ball(demo_orientations).inside(orientations)
    to_demos = quat.angle_between(demo_orientations[None], orientations[:, None])
    goal = chordal_mean(demo_orientations[:, -1])
    out = {
        key: float(position[key])  # type: ignore[arg-type]
        for key in (
            "inside",
            "inside_own",
            "inside_between",
            "in_cylinder",
            "start_error",
            "end_error",
        )
    }
    for key, flags in (("in_cone", judged.orientation), ("in_ball", ball)):
        out[key] = float(flags.mean())
        out[f"{key}_own"] = float(flags[:n_own].mean()) if n_own else float("nan")
        out[f"{key}_between"] = (
            float(flags[n_own:].mean()) if n_own < k else float("nan")
        )
    out["orient_nearest"] = float(to_demos.mean(axis=2).min(axis=1).mean())
    out["orient_start_error"] = float(
        quat.angle_between(orientations[:, 0], start_orientations).mean()
    )
    out["orient_end_error"] = float(
        quat.angle_between(orientations[:, -1], goal).mean()
    )
    out["orient_end_spread"] = mean_pairwise_angle(
        orientations[:, -1]
    ) / mean_pairwise_angle(demo_orientations[:, -1])
    return out
