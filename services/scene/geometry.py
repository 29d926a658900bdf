"""Geometry of the pictures: tube meshes of a cylinder, thinned polylines, tool axes.

Orientations are unit quaternions, scalar-last ``(x, y, z, w)`` (``world_R_tool``,
:mod:`tlgc.quaternions`); a tool's axes are the columns of its rotation.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt

import tlgc

MAX_RINGS: Final = 120  # cross-sections drawn along a tube; more adds bytes, not shape


RING_POINTS: Final = 24  # points around each drawn cross-section


MAX_LINE_POINTS: Final = 400  # per demonstration, directrix or reproduction


MAX_POSES: Final = 20  # tool axes drawn along one path: more hide the path


AXIS_COLORS: Final = ((0.9, 0.1, 0.1), (0.1, 0.7, 0.1), (0.1, 0.3, 0.9))
"""RGB of a tool's x, y and z axes (red, green, blue, as ROS and Foxglove draw)."""


# The turns that bring an arrow's +x onto a tool's x, y and z axes (x, y, z, w):
# none, +90 degrees about z, -90 degrees about y.
_AXIS_TURNS: Final = np.array(
    [
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)],
        [0.0, -np.sqrt(0.5), 0.0, np.sqrt(0.5)],
    ]
)


FloatArray = npt.NDArray[np.float64]


def _thin(points: FloatArray, n_max: int = MAX_LINE_POINTS) -> FloatArray:
    """Return every k-th row and the last, so that about ``n_max`` remain."""
    step = max(1, -(-len(points) // n_max))
    if step == 1:
        return points
    return np.concatenate((points[::step], points[-1:]))


def tube_mesh(rings: FloatArray) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """Return the vertices and triangle indices of a tube through closed rings.

    Parameters
    ----------
    rings : array, shape (n_rings, n_around, 3)
        Points around each cross-section, [m], not closed (the last point is not
        the first).

    Returns
    -------
    vertices : array, shape (n_rings * n_around, 3)
    indices : array of int, shape (6 * (n_rings - 1) * n_around,)
        Two triangles per quad between neighbouring rings.
    """
    n_rings, n_around, _ = rings.shape
    ring = np.arange(n_rings - 1)[:, None] * n_around
    j = np.arange(n_around)[None, :]
    a, b = ring + j, ring + (j + 1) % n_around
    c, d = a + n_around, b + n_around
    quads = np.stack((a, b, c, b, d, c), axis=-1)
    return rings.reshape(-1, 3), quads.reshape(-1).astype(np.int64)


def cylinder_rings(
    model: tlgc.GeneralizedCylinder,
    max_rings: int = MAX_RINGS,
    n_around: int = RING_POINTS,
) -> FloatArray:
    """Return about ``max_rings`` cross-sections of ``model``, world coordinates.

    Returns
    -------
    array, shape (n_rings, n_around, 3)
        [m]; the first and the last section are always included.
    """
    rings = tlgc.surface_points(model, n_around)[:, :-1]
    keep = np.unique(np.linspace(0, len(rings) - 1, min(len(rings), max_rings)).round())
    return np.asarray(rings[keep.astype(np.int64)], dtype=np.float64)


def pose_samples(n: int, n_max: int = MAX_POSES) -> npt.NDArray[np.int64]:
    """Return about ``n_max`` indices spread evenly over ``n``, the ends included."""
    if n <= 0:
        return np.zeros(0, dtype=np.int64)
    return np.unique(np.linspace(0, n - 1, min(n, n_max)).round()).astype(np.int64)


def axis_orientations(orientations: FloatArray) -> FloatArray:
    """Return the orientations of arrows along each tool's x, y and z axes.

    An arrow points along its own +x (Foxglove's ``ArrowPrimitive``), so the
    arrow of axis ``i`` is the tool's orientation turned by the turn that brings
    +x onto axis ``i``; the x arrow's is the tool's own.

    Parameters
    ----------
    orientations : array, shape (n, 4)
        ``world_R_tool``, unit, ``(x, y, z, w)``.

    Returns
    -------
    array, shape (n, 3, 4)
        Unit quaternions ``(x, y, z, w)``: ``[:, i]`` points along axis ``i``.
    """
    q = np.asarray(orientations, dtype=np.float64)
    return tlgc.quaternions.multiply(q[:, None, :], _AXIS_TURNS[None, :, :])


def axis_segments(
    positions: FloatArray,
    orientations: FloatArray,
    length: float,
    n_max: int = MAX_POSES,
) -> FloatArray:
    """Return segments along the tool's axes at about ``n_max`` poses of a path.

    Parameters
    ----------
    positions : array, shape (n, 3)
        [m].
    orientations : array, shape (n, 4)
        ``world_R_tool``, unit, ``(x, y, z, w)``.
    length : float
        Of each segment, [m].
    n_max : int
        Poses drawn (:func:`pose_samples`).

    Returns
    -------
    array, shape (3, m, 2, 3)
        ``[i, j]``: from pose ``j``'s position along its axis ``i`` (x, y, z), [m].
    """
    keep = pose_samples(positions.shape[0], n_max)
    tails = np.asarray(positions, dtype=np.float64)[keep]
    axes = tlgc.quaternions.to_matrix(np.asarray(orientations)[keep])  # (m, 3, 3)
    heads = tails[None] + length * np.moveaxis(axes, -1, 0)  # columns are the axes
    return np.stack((np.broadcast_to(tails, heads.shape), heads), axis=2)


def mean_orientations(model: tlgc.GeneralizedCylinder) -> FloatArray | None:
    """Return the model's mean tool orientation at each directrix point, or None.

    Returns
    -------
    array, shape (K, 4), or None
        ``world_R_tool`` (``world_R_frame`` times the section-frame mean),
        unit, ``(x, y, z, w)``; None for a skill without orientation.
    """
    tube = model.orientations
    if tube is None:
        return None
    q = tlgc.quaternions
    return q.multiply(q.from_matrix(model.frames), tube.mean)
