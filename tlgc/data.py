"""Seeded synthetic demonstrations for tests, examples and the perception stub.

Every generator takes an explicit ``rng`` (a seed or a ``numpy.random.Generator``)
and returns a list of ``(n_i, 3)`` arrays in [m] (:func:`synthetic_poses` also
the tool's orientations, unit quaternions scalar-last ``(x, y, z, w)``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal, TypeAlias

import numpy as np
import numpy.typing as npt

from tlgc._inputs import RNGLike, as_generator
from tlgc.exceptions import InvalidInput

FloatArray = npt.NDArray[np.float64]
SyntheticKind: TypeAlias = Literal["reach", "arc", "helix", "lines"]
SYNTHETIC_KINDS: tuple[SyntheticKind, ...] = ("reach", "arc", "helix", "lines")

#: The paper's five demonstration sets (``../shared/data/tlgc-demos``).
PAPER_DATASETS = ("synthetic0", "reaching1", "needle_threading", "alpha", "pick_place")
#: Environment variable naming the folder of the paper's datasets.
DATA_ENV = "TLGC_DEMOS_DIR"


def _min_jerk(s: FloatArray) -> FloatArray:
    return np.asarray(10 * s**3 - 15 * s**4 + 6 * s**5, dtype=np.float64)


def synthetic_demos(
    kind: SyntheticKind = "reach",
    *,
    n_demos: int = 5,
    n_points: int = 200,
    rng: RNGLike | None,
    spread: float = 0.05,
    vary_length: bool = False,
) -> list[FloatArray]:
    """Return demonstrations of one synthetic skill.

    Parameters
    ----------
    kind : {"reach", "arc", "helix", "lines"}
        ``reach``: minimum-jerk reaches from scattered starts to a common goal;
        ``arc``: a curved reach over an obstacle-free arc; ``helix``: one and a
        half turns of a helix; ``lines``: straight parallel lines whose
        demonstration space does not narrow (the paper's Fig. 11 case).
    n_demos : int
        Number of demonstrations.
    n_points : int
        Samples per demonstration (with ``vary_length``, up to 30 % fewer).
    rng : int, numpy.random.Generator or None
        Source of randomness, ``numpy.random.default_rng(rng)`` (SPEC 7): a
        Generator is drawn from, an int ``>= 0`` seeds a new one, ``None``
        seeds one from the operating system.
    spread : float
        Spread of the starts (and of the curve offsets), [m].
    vary_length : bool
        Give the demonstrations different lengths.
    """
    if kind not in SYNTHETIC_KINDS:
        raise InvalidInput(f"unknown kind {kind!r}; expected one of {SYNTHETIC_KINDS}")
    gen = as_generator(rng)
    demos = []
    for _ in range(n_demos):
        n = n_points - int(gen.integers(0, n_points // 3)) if vary_length else n_points
        s = np.linspace(0.0, 1.0, n)
        offset = gen.normal(scale=spread, size=3)
        if kind == "reach":
            start, goal = np.array([0.45, -0.2, 0.35]), np.array([0.55, 0.25, 0.15])
            axis = (goal - start) / np.linalg.norm(goal - start)
            # Starts scatter across the motion, not along it, and meet at the goal.
            across = offset - np.dot(offset, axis) * axis
            m = _min_jerk(s)[:, None]
            lift = 0.08 * np.sin(np.pi * m) * np.array([0.0, 0.0, 1.0])
            goal = goal + gen.normal(scale=spread / 20, size=3)
            demo = start + across + m * (goal - start - across) + lift
        elif kind == "arc":
            angle = np.pi * _min_jerk(s)
            r = 0.2 + offset[0]
            demo = np.stack(
                (0.5 + r * np.cos(angle), r * np.sin(angle), 0.3 + offset[2] * (1 - s)),
                axis=1,
            )
        elif kind == "helix":
            angle = 3.0 * np.pi * s
            r = 0.1 + offset[0] / 2
            demo = np.stack(
                (0.5 + r * np.cos(angle), r * np.sin(angle), 0.2 + 0.3 * s + offset[2]),
                axis=1,
            )
        else:
            demo = np.stack(
                (0.3 + 0.5 * s, np.full(n, offset[1]), np.full(n, 0.3)), axis=1
            )
        demos.append(np.asarray(demo, dtype=np.float64))
    return demos


PoseKind: TypeAlias = Literal["pour", "pick"]
POSE_KINDS: tuple[PoseKind, ...] = ("pour", "pick")


def synthetic_poses(
    kind: PoseKind = "pour",
    *,
    n_demos: int = 5,
    n_points: int = 200,
    rng: RNGLike | None,
    spread: float = 0.03,
    tilt_spread: float = np.deg2rad(8.0),
) -> tuple[list[FloatArray], list[FloatArray]]:
    """Return demonstrations of a synthetic skill with the tool's orientation.

    Parameters
    ----------
    kind : {"pour", "pick"}
        ``pour``: the tool carries a cup over to a bowl, upright at first, and
        tilts it by about 100 degrees about the direction of travel's horizontal
        normal as it arrives; ``pick``: the tool descends onto an object from
        above, turning about the vertical (its yaw) to the object's grasp angle.
    n_demos, n_points : int
        Number of demonstrations and samples per demonstration.
    rng : int, numpy.random.Generator or None
        Source of randomness (SPEC 7), as for :func:`synthetic_demos`.
    spread : float
        Spread of the starts, [m].
    tilt_spread : float
        How much each demonstration's final tilt (``pour``) or yaw (``pick``)
        and its start orientation differ, [rad] (standard deviation).

    Returns
    -------
    positions : list of array, shape (n_points, 3)
        [m].
    orientations : list of array, shape (n_points, 4)
        ``world_R_tool`` as unit quaternions, scalar-last ``(x, y, z, w)``; the
        tool's z axis points down (``pick``) or along the cup's axis (``pour``).
    """
    from scipy.spatial.transform import Rotation

    if kind not in POSE_KINDS:
        raise InvalidInput(f"unknown kind {kind!r}; expected one of {POSE_KINDS}")
    gen = as_generator(rng)
    s = _min_jerk(np.linspace(0.0, 1.0, n_points))
    positions, orientations = [], []
    for _ in range(n_demos):
        offset = gen.normal(scale=spread, size=3)
        wobble = gen.normal(scale=tilt_spread, size=3)
        if kind == "pour":
            start = np.array([0.40, -0.25, 0.30]) + offset * np.array([1.0, 1.0, 0.5])
            goal = np.array([0.50, 0.20, 0.38]) + offset / 10
            lift = 0.10 * np.sin(np.pi * s)[:, None] * np.array([0.0, 0.0, 1.0])
            path = start + s[:, None] * (goal - start) + lift
            # Tilt about x (the horizontal normal of travel along y), late in the move.
            tilt = (np.deg2rad(100.0) + wobble[0]) * _min_jerk(np.clip(2 * s - 1, 0, 1))
            angles = np.stack((tilt, wobble[1] * (1 - s), wobble[2] * (1 - s)), axis=1)
            turn = Rotation.from_euler("xyz", angles)
        else:
            start = np.array([0.45, -0.15, 0.40]) + offset
            goal = np.array([0.55, 0.10, 0.12]) + offset / 20
            path = start + s[:, None] * (goal - start)
            yaw = (np.deg2rad(60.0) + wobble[0]) * s
            down = Rotation.from_euler("x", np.pi)
            tip = Rotation.from_euler("xy", np.outer(1 - s, wobble[1:]))
            turn = Rotation.from_euler("z", yaw[:, None]) * tip * down
        positions.append(np.asarray(path, dtype=np.float64))
        orientations.append(np.asarray(turn.as_quat(), dtype=np.float64))
    return positions, orientations


def paper_data_dir() -> Path | None:
    """Return the folder of the paper's datasets, or None where it is absent.

    Looks at ``$TLGC_DEMOS_DIR``, then ``../shared/data/tlgc-demos`` beside the
    project's root.
    """
    env = os.environ.get(DATA_ENV)
    candidates = [Path(env)] if env else []
    candidates.append(
        Path(__file__).resolve().parents[2] / "shared" / "data" / "tlgc-demos"
    )
    for path in candidates:
        if (path / "alpha.npz").is_file():
            return path
    return None


def load_paper_dataset(name: str) -> tuple[FloatArray, tuple[int, int]]:
    """Load one of the paper's datasets.

    Returns
    -------
    demos : array, shape (n_demos, n_points, 3)
    trim : (int, int)
        The authors' crop as :func:`tlgc.encode`'s ``trim`` (``(idx1 - 1, idx2)``).

    Raises
    ------
    FileNotFoundError
        Where the datasets are absent.
    """
    if name not in PAPER_DATASETS:
        raise InvalidInput(
            f"unknown dataset {name!r}; expected one of {PAPER_DATASETS}"
        )
    folder = paper_data_dir()
    if folder is None:
        raise FileNotFoundError(
            f"the paper's datasets are not here: set ${DATA_ENV} or place them in "
            "../shared/data/tlgc-demos"
        )
    with np.load(folder / f"{name}.npz", allow_pickle=False) as data:
        demos = np.asarray(data["demos"], dtype=np.float64)
        idx = [int(v) for v in data["idx"]]
    return demos, (idx[0] - 1, idx[1])
