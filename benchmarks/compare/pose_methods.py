"""The orientation comparison's methods: TLGC and movement_primitives' CartesianDMP.

Each is ``learn(pose_set) -> fitted`` and ``reproduce(fitted, position, orientation)
-> (positions (K, 3), orientations (K, 4))``. Quaternions here are scalar-last
``(x, y, z, w)`` as in ``tlgc``; movement_primitives (through pytransform3d) is
scalar-*first* ``(w, x, y, z)``, and only :func:`to_wxyz` / :func:`to_xyzw` cross
between the two. Time is the sample index scaled to [0, 1].

* TLGC: ``tlgc.encode(positions, orientations=..., cross_section=...)`` and
  ``tlgc.reproduce(model, p0, start_orientation=q0, strategy=...)`` with the
  default correspondence; a start outside the first section or cone is moved onto
  its boundary (``outside="clamp"``) and counted.
* CartesianDMP: ``movement_primitives.dmp.CartesianDMP`` (Ude et al. 2014 for the
  orientation, Ijspeert et al. 2013 for the position; library defaults
  ``alpha_y = 25``, ``beta_y = 6.25``, no smooth scaling, ``execution_time = 1``,
  ``dt = 1 / (K - 1)``, ``int_dt = 0.001``). The library imitates one
  demonstration; the multi-demonstration fit is the main comparison's: the
  forcing-term targets of every demo (the library's ``determine_forces`` and
  ``determine_forces_quaternion``, each demo with its own start and goal) are
  regressed jointly by least squares on the library's design matrix, which on
  the common time grid is the mean of the per-demo weights. Goal: the demos' mean
  end position and the chordal mean of their end orientations; start: the given
  pose; ``open_loop()``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

import tlgc
from tlgc import quaternions as quat

FloatArray = npt.NDArray[np.float64]
Pose = tuple[FloatArray, FloatArray]


def to_wxyz(q: FloatArray) -> FloatArray:
    """Return scalar-last quaternions ``(..., 4)`` as scalar-first (pytransform3d's)."""
    return np.asarray(q, dtype=np.float64)[..., [3, 0, 1, 2]]


def to_xyzw(q: FloatArray) -> FloatArray:
    """Return scalar-first quaternions ``(..., 4)`` as scalar-last (tlgc's)."""
    return np.asarray(q, dtype=np.float64)[..., [1, 2, 3, 0]]


def chordal_mean(q: FloatArray, weights: FloatArray | None = None) -> FloatArray:
    """Return the (weighted) chordal mean of quaternions ``(n, ..., 4)`` over axis 0.

    Every quaternion is put on the first one's side (q and -q are one rotation),
    then the weighted sum is normalised: the rotation closest to all of them in
    the Frobenius norm (Hartley et al. 2013). ``weights`` (n,), default equal.
    """
    arr = np.asarray(q, dtype=np.float64)
    side = np.where(np.einsum("j...c,...c->j...", arr, arr[0]) < 0.0, -1.0, 1.0)
    w = np.ones(len(arr)) if weights is None else np.asarray(weights, dtype=float)
    total = np.einsum("j,j...c->...c", w, arr * side[..., None])
    return np.asarray(total / np.linalg.norm(total, axis=-1, keepdims=True))


@dataclass(frozen=True)
class PoseSet:
    """Demonstrations of one synthetic pose skill with one seed.

    Attributes
    ----------
    skill : {"pour", "pick"}
    seed : int
    positions : array, shape (n_demos, K, 3)
        [m].
    orientations : array, shape (n_demos, K, 4)
        ``world_R_tool``, unit, scalar-last ``(x, y, z, w)``, sign-continuous.
    """

    skill: str
    seed: int
    positions: FloatArray
    orientations: FloatArray

    @property
    def name(self) -> str:
        return f"{self.skill} seed {self.seed}"


@dataclass(frozen=True)
class PoseMethod:
    """One method at one setting (see the module notes)."""

    family: str
    setting: str
    learn: Callable[[PoseSet], Any]
    reproduce: Callable[[Any, FloatArray, FloatArray], Pose]

    @property
    def name(self) -> str:
        return f"{self.family} {self.setting}"


@dataclass
class _TLGCFit:
    model: tlgc.GeneralizedCylinder
    strategy: str
    #: Starts moved onto the first section's boundary / the first cone's edge.
    clamped_position: int = 0
    clamped_orientation: int = 0


def tlgc_method(cross_section: str, strategy: str) -> PoseMethod:
    """TLGC with one cross-section type and strategy, on poses."""

    def learn(pose_set: PoseSet) -> _TLGCFit:
        model = tlgc.encode(
            list(pose_set.positions),
            orientations=list(pose_set.orientations),
            cross_section=cross_section,  # type: ignore[arg-type]
        )
        return _TLGCFit(model, strategy)

    def reproduce(fit: _TLGCFit, position: FloatArray, orientation: FloatArray) -> Pose:
        kwargs: dict[str, Any] = {"strategy": fit.strategy}
        try:
            poses = tlgc.reproduce(
                fit.model, position, start_orientation=orientation, **kwargs
            )
        except tlgc.InvalidInput:
            cone = tlgc.contains(fit.model, position, orientations=orientation, index=0)
            assert isinstance(cone, tlgc.PoseInside)
            if cone.orientation:
                fit.clamped_position += 1
            else:
                fit.clamped_orientation += 1
            poses = tlgc.reproduce(
                fit.model,
                position,
                start_orientation=orientation,
                outside="clamp",
                **kwargs,
            )
        assert isinstance(poses, tlgc.Poses)
        return poses.positions, poses.orientations

    return PoseMethod("TLGC", f"{cross_section} {strategy}", learn, reproduce)


def cartesian_dmp_method(n_weights: int) -> PoseMethod:
    """movement_primitives' CartesianDMP fitted to every demo (module notes)."""

    def learn(pose_set: PoseSet) -> Any:
        from movement_primitives.dmp import CartesianDMP
        from movement_primitives.dmp._cartesian_dmp import (
            determine_forces_quaternion,
        )
        from movement_primitives.dmp._dmp import determine_forces

        positions = pose_set.positions
        rotations = to_wxyz(pose_set.orientations)
        n_points = positions.shape[1]
        times = np.linspace(0.0, 1.0, n_points)
        dmp = CartesianDMP(
            execution_time=1.0, dt=1.0 / (n_points - 1), n_weights_per_dim=n_weights
        )
        for term, forces in (
            (
                dmp.forcing_term_pos,
                [
                    determine_forces(
                        times,
                        p,
                        dmp.alpha_y[:3],
                        dmp.beta_y[:3],
                        dmp.forcing_term_pos.alpha_z,
                        False,  # allow_final_velocity
                    )[0]
                    for p in positions
                ],
            ),
            (
                dmp.forcing_term_rot,
                [
                    determine_forces_quaternion(
                        times,
                        q,
                        dmp.alpha_y[3:],
                        dmp.beta_y[3:],
                        dmp.forcing_term_rot.alpha_z,
                        False,
                    )[0]
                    for q in rotations
                ],
            ),
        ):
            design = term.design_matrix(times)  # (n_weights, K)
            lhs = np.tile(design.T, (len(forces), 1))  # (n K, n_weights)
            weights = np.linalg.lstsq(lhs, np.concatenate(forces), rcond=None)[0]
            term.weights_[:, :] = weights.T  # (3, n_weights)
        goal = np.concatenate(
            (positions[:, -1].mean(axis=0), chordal_mean(rotations[:, -1]))
        )
        start = np.concatenate((positions[0, 0], rotations[0, 0]))
        dmp.configure(start_y=start, goal_y=goal)
        return dmp

    def reproduce(dmp: Any, position: FloatArray, orientation: FloatArray) -> Pose:
        n_points = round(1.0 / dmp.dt_) + 1
        dmp.reset()
        dmp.configure(start_y=np.concatenate((position, to_wxyz(orientation))))
        _, states = dmp.open_loop()
        states = np.asarray(states, dtype=np.float64)
        if len(states) < n_points:
            raise RuntimeError(
                f"CartesianDMP returned {len(states)} states, expected {n_points}"
            )
        # The library's time grid (np.arange) may add one step past the end.
        states = states[:n_points]
        rotations = to_xyzw(states[:, 3:])
        # Unit to round-off after the Euler steps; tlgc.contains checks to 1e-6.
        rotations /= np.linalg.norm(rotations, axis=1, keepdims=True)
        return states[:, :3], quat.continuous(rotations, axis=0)

    return PoseMethod("CartesianDMP", f"{n_weights} bf", learn, reproduce)


def pose_methods(dmp_weights: tuple[int, ...]) -> list[PoseMethod]:
    """Every method of the orientation comparison."""
    out = [
        tlgc_method(kind, strategy)
        for kind in ("circle", "ellipse", "spline")
        for strategy in ("fixed", "convergent")
    ]
    return out + [cartesian_dmp_method(k) for k in dmp_weights]
