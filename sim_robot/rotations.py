"""Rotations as unit quaternions."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def quaternion_xyzw(rotation: FloatArray) -> tuple[float, float, float, float]:
    """Return the unit quaternion of a rotation matrix, scalar last (Shepperd).

    Parameters
    ----------
    rotation : ndarray, shape (3, 3)
        A rotation matrix (``world_R_ee`` for an end effector).

    Returns
    -------
    (float, float, float, float)
        ``(x, y, z, w)``, scalar last as ROS, Foxglove and scipy, with
        ``w >= 0`` (of ``q`` and ``-q``, the one rotation they both are).
    """
    # On Python floats: indexing a numpy matrix costs about 0.2 µs per element.
    m = rotation.tolist()
    trace = m[0][0] + m[1][1] + m[2][2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = (
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
            0.25 * s,
        )
    else:
        diag = (m[0][0], m[1][1], m[2][2])
        i = diag.index(max(diag))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + m[i][i] - m[j][j] - m[k][k], 1e-300))
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (m[j][i] + m[i][j]) / s
        v[k] = (m[k][i] + m[i][k]) / s
        q = (v[0], v[1], v[2], (m[k][j] - m[j][k]) / s)
    norm = math.sqrt(sum(c * c for c in q))
    x, y, z, w = (c / norm for c in q)
    return (x, y, z, w) if w >= 0.0 else (-x, -y, -z, -w)
