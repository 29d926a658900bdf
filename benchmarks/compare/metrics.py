"""Quality metrics of a set of reproductions against the demonstrations.

All take time-aligned arrays: ``demos`` (n, K, 3) and ``paths`` (k, K, 3), in the
data's units; distances between two trajectories are index by index.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
import numpy.typing as npt

from benchmarks.compare.demo_space import DemoSpace

FloatArray = npt.NDArray[np.float64]


def mean_pairwise_distance(trajectories: FloatArray) -> float:
    """Mean over pairs of the mean index-by-index distance, for (k, K, 3) or (k, 3)."""
    pairs = list(combinations(range(len(trajectories)), 2))
    if not pairs:
        return 0.0
    dist = [
        float(np.linalg.norm(trajectories[a] - trajectories[b], axis=-1).mean())
        for a, b in pairs
    ]
    return float(np.mean(dist))


def nearest_demo_distance(paths: FloatArray, demos: FloatArray) -> FloatArray:
    """Per path (k,): the mean index-by-index distance to its nearest demonstration."""
    dist = np.linalg.norm(paths[:, None] - demos[None], axis=-1).mean(axis=-1)
    return np.asarray(dist.min(axis=1), dtype=np.float64)


def evaluate(
    paths: FloatArray,
    starts: FloatArray,
    demos: FloatArray,
    space: DemoSpace,
    n_own: int = 0,
    geometric: npt.NDArray[np.bool_] | None = None,
    in_cylinder: npt.NDArray[np.bool_] | None = None,
) -> dict[str, object]:
    """All metrics of one method on one set.

    Parameters
    ----------
    paths : array, shape (k, K, 3)
        Reproductions, one per start.
    starts : array, shape (k, 3)
        The requested starts.
    demos : array, shape (n, K, 3)
        The (trimmed) demonstrations.
    space : DemoSpace
        Their demonstration space.
    n_own : int
        The first ``n_own`` starts are demos' own first points (on the boundary
        of the demonstration space), the others lie between them.

    Returns
    -------
    dict
        ``inside`` fraction of all points inside the demonstration space;
        ``inside_own`` / ``inside_between`` the same for the paths from the demos'
        own first points / from the starts between them;
        ``all_inside`` fraction of paths entirely inside; ``excursion`` /
        ``max_excursion`` mean / largest distance outside (0 inside) over the
        demonstration space's size ``space.scale``; ``spread_ratio`` mean
        pairwise distance of the paths over that of the demos; ``end_spread_ratio``
        the same for the end points only; ``nearest_demo`` mean over paths of the
        distance to the nearest demo; ``end_error`` / ``start_error`` mean distance
        of the last point to the demos' mean goal / of the first point to the
        requested start; ``geo_inside`` (``_own`` / ``_between``) the same as
        ``inside`` for the geometric test ``geometric`` (k, K) when given;
        ``in_cylinder`` the fraction of points ``in_cylinder`` (k, K) marks;
        ``own_deviation`` the mean over the first ``n_own`` paths of the mean
        distance of path ``j`` from demo ``j``; ``per_path``: the per-path
        numbers.
    """
    outside = space.outside_distance(paths)
    inside = outside <= space.slack
    outside[inside] = 0.0
    goal = demos[:, -1].mean(axis=0)
    nearest = nearest_demo_distance(paths, demos)
    own_dev = np.linalg.norm(paths[:n_own] - demos[:n_own], axis=-1).mean(axis=-1)
    end_err = np.linalg.norm(paths[:, -1] - goal, axis=1)
    start_err = np.linalg.norm(paths[:, 0] - starts, axis=1)
    demo_spread = mean_pairwise_distance(demos)
    demo_end_spread = mean_pairwise_distance(demos[:, -1])
    nan = float("nan")
    geo = geometric if geometric is not None else None
    return {
        "geo_inside": float(geo.mean()) if geo is not None else nan,
        "geo_inside_own": (
            float(geo[:n_own].mean()) if geo is not None and n_own else nan
        ),
        "geo_inside_between": (
            float(geo[n_own:].mean()) if geo is not None and n_own < len(paths) else nan
        ),
        "in_cylinder": (float(in_cylinder.mean()) if in_cylinder is not None else nan),
        "inside": float(inside.mean()),
        "inside_own": float(inside[:n_own].mean()) if n_own else float("nan"),
        "inside_between": (
            float(inside[n_own:].mean()) if n_own < len(paths) else float("nan")
        ),
        "all_inside": float(inside.all(axis=1).mean()),
        "excursion": float(outside.mean() / space.scale),
        "max_excursion": float(outside.max() / space.scale),
        "spread_ratio": mean_pairwise_distance(paths) / demo_spread,
        "end_spread_ratio": (
            mean_pairwise_distance(paths[:, -1]) / demo_end_spread
            if demo_end_spread > 0
            else float("nan")
        ),
        "nearest_demo": float(nearest.mean()),
        "own_deviation": float(own_dev.mean()) if n_own else nan,
        "end_error": float(end_err.mean()),
        "start_error": float(start_err.mean()),
        "max_start_error": float(start_err.max()),
        "per_path": {
            "inside": inside.mean(axis=1).tolist(),
            "excursion": (outside.mean(axis=1) / space.scale).tolist(),
            "nearest_demo": nearest.tolist(),
            "end_error": end_err.tolist(),
            "start_error": start_err.tolist(),
        },
    }
