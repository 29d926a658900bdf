"""Inverse kinematics for end-effector poses: position and orientation (6-D).

Notation: ``q`` joint positions [rad] of shape ``(nq,)``; ``x``, ``R`` the
end-effector position [m] and orientation ``world_R_ee`` in the world frame;
``x*``, ``R*`` the target. At the API orientations are unit quaternions
scalar-last ``(x, y, z, w)`` (scipy's, ROS's and Pinocchio's coefficient order).

The solver is closed-loop IK with weighted damped least squares, as
:mod:`sim_robot.kinematics` but on the full ``(6, nv)`` Jacobian (Pinocchio's
``LOCAL_WORLD_ALIGNED``: linear velocity of the end-effector origin and angular
velocity, both in world axes). The error is ``e = (x* - x, w log(R* Rᵀ))``, the
second half the rotation vector that turns ``R`` into ``R*`` in world axes,
weighted by ``w`` [m/rad] so that both halves are lengths; the Jacobian's
angular rows are weighted alike (``J_w``). One step is

    ``dq = J_wᵀ (J_w J_wᵀ + λ² I)⁻¹ e + N dq₀``

then clipping to the joint limits; joints pressed against a limit and pushed
further are frozen for that iteration (their column of ``J_w`` and entry of
``dq₀`` zeroed).

``N dq₀`` uses the redundancy of an arm with more than 6 joints (the 7-DOF
Sawyer) to stay away from the joint limits. ``N`` projects onto the exact null
space of ``J_w`` (its right singular vectors ``B`` past the sixth), not
``I - J_w⁺_λ J_w``: the damped projector leaks into the task by
``λ² / (σ² + λ²)``, enough at the wrist's small ``σ`` that the pull and the task
settle at a residual above the tolerances. The pull descends

    ``H(q) = -½ Σ log(1 - u_i²)``,  ``u_i = (q_i - m_i) / ρ_i``,

the joints' offsets from the middles ``m`` of their ranges in units of the half
widths ``ρ``: near mid-range ``H ≈ ½ Σ u_i²`` (Liégeois' criterion), toward a
limit it grows without bound, so a joint near its limit weighs the most. The
null step is the fraction ``g`` of the Newton step of ``H`` along the linearized
self-motion, ``N dq₀ = -g B (Bᵀ ∇²H B)⁻¹ Bᵀ ∇H`` (``∇²H`` is diagonal), so
``g = 1`` would land on the minimum of the quadratic model and no gain needs
tuning to the joints' units.

One pose is solved when both tolerances hold and the null step is at most
``null_tol``: the configuration of the pose farthest from the limits in that
sense, on the self-motion reached from the seed. Along a path each pose spends
at most ``path_null_travel`` of null-space motion, so that consecutive
configurations stay close (the joint path is what gets timed and interpolated)
even where the optimum jumps along the path; and a pose whose task stalls drops
the null term (the pull must never cost the pose).

References
----------
A. Liégeois, "Automatic supervisory control of the configuration and behavior of
multibody mechanisms", IEEE Trans. SMC 7(12), 1977 (the null-space gradient).
C. W. Wampler, "Manipulator inverse kinematic solutions based on vector
formulations and damped least-squares methods", IEEE Trans. SMC 16(1), 1986.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from scipy.spatial.transform import Rotation

from sim_robot._checks import (
    as_points,
    as_quaternion,
    as_quaternions,
    as_vector,
    check_within,
)
from sim_robot.exceptions import InvalidRobotInput, UnreachablePoseError
from sim_robot.kinematics import _ESCAPE_STEP, _ESCAPE_TRIES, _LWA
from sim_robot.robots import Robot

FloatArray = npt.NDArray[np.float64]

# A task of 6 rows: an arm with more joints has a null space to use.
_TASK_DIM: Final = 6


@dataclass(frozen=True)
class PoseIKOptions:
    """Settings of the 6-D CLIK solver.

    Attributes
    ----------
    position_tol : float
        Position tolerance [m]: reached when ``|x* - x| <= position_tol``.
    orientation_tol : float
        Orientation tolerance [rad]: reached when the angle of ``R* Rᵀ`` is at
        most this.
    orientation_weight : float
        ``w`` [m/rad]: one radian of orientation error counts as ``w`` metres of
        position error in the least-squares step.
    damping : float
        DLS damping λ [m]; larger is more robust near singularities, slower.
    max_iter : int
        Iteration cap per pose.
    max_step : float
        Cap on the norm of one joint step [rad].
    stall_iter : int
        Give up on a pose (after the escape tries) when the weighted residual has
        not dropped by ``stall_ratio`` over this many iterations.
    stall_ratio : float
        Relative residual decrease that counts as progress.
    null_gain : float
        ``g``, the fraction of the Newton step of the null-space pull away from
        the limits (see the module docstring), in [0, 1]; 0 turns the pull off.
        Used only by arms with more than 6 joints.
    null_tol : float
        The null-space step has settled when its norm is at most this [rad].
    path_null_travel : float
        Largest null-space motion per pose of a path [rad] (the norm of the
        null steps summed), so the joint path stays continuous.
    """

    position_tol: float = 1e-4
    orientation_tol: float = 1e-3
    orientation_weight: float = 0.2
    damping: float = 1e-2
    max_iter: int = 300
    max_step: float = 0.2
    stall_iter: int = 20
    stall_ratio: float = 1e-3
    null_gain: float = 0.5
    null_tol: float = 1e-3
    path_null_travel: float = 0.02

    def __post_init__(self) -> None:
        for field in (
            "position_tol",
            "orientation_tol",
            "orientation_weight",
            "damping",
            "max_step",
            "stall_ratio",
            "null_tol",
            "path_null_travel",
        ):
            value = getattr(self, field)
            if not (math.isfinite(value) and value > 0.0):
                raise InvalidRobotInput(f"{field} must be finite and > 0, got {value}")
        if not (math.isfinite(self.null_gain) and 0.0 <= self.null_gain <= 1.0):
            raise InvalidRobotInput(
                f"null_gain must be in [0, 1], got {self.null_gain}"
            )
        for field in ("max_iter", "stall_iter"):
            if getattr(self, field) < 1:
                raise InvalidRobotInput(
                    f"{field} must be >= 1, got {getattr(self, field)}"
                )


DEFAULT_POSE_IK: Final = PoseIKOptions()


@dataclass(frozen=True)
class _Result:
    q: FloatArray
    position_residual: float  # [m]
    orientation_residual: float  # [rad]
    iterations: int
    reached: bool


def _limit_objective(
    q: FloatArray, middle: FloatArray, half: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Return ``∇H`` [1/rad] and the diagonal of ``∇²H`` [1/rad²], both (nq,).

    ``H`` is the limit barrier of the module docstring; a joint exactly at its
    limit gets a large finite value instead of an infinite one.
    """
    u = (q - middle) / half
    room = np.maximum(1.0 - u * u, 1e-9)
    grad: FloatArray = u / (half * room)
    hess: FloatArray = (1.0 + u * u) / (half * room) ** 2
    return grad, hess


def _clik_pose(
    robot: Robot,
    data: Any,
    target_x: FloatArray,
    target_R: FloatArray,
    q: FloatArray,
    options: PoseIKOptions,
    null_travel: float = math.inf,
) -> _Result:
    """Run 6-D CLIK from ``q`` towards the pose ``(target_x, target_R)``.

    Trusts its inputs. Stops when both tolerances hold and the null-space step
    has settled (or ``null_travel`` [rad] of null-space motion is spent), at a
    stall (after the escape tries) or at the iteration cap; the caller decides
    whether the residuals are acceptable.
    """
    model = robot.model
    fid = robot.ee_frame_id
    # A reference into data: it follows every kinematics update of data.
    placement = data.oMf[fid]
    weight = options.orientation_weight
    scale = np.array([1.0, 1.0, 1.0, weight, weight, weight])[:, None]
    lam2 = options.damping**2
    tol_x2 = options.position_tol**2
    tol_r2 = options.orientation_tol**2
    stall_keep = (1.0 - options.stall_ratio) ** 2
    pulling = robot.nv > _TASK_DIM and options.null_gain > 0.0
    middle = (robot.q_max + robot.q_min) / 2.0
    half = (robot.q_max - robot.q_min) / 2.0
    best_q, best = q, math.inf
    best_res = (math.inf, math.inf)
    settled: _Result | None = None
    history: list[float] = []
    escapes = 0
    travel = 0.0
    # The norm of the null step that led here: settled when small (a step's
    # null part changes little from one iteration to the next, so this saves
    # computing one more step, an SVD, per pose).
    last_null = math.inf
    at_limit = False
    for it in range(options.max_iter + 1):
        jac = pin.computeFrameJacobian(model, data, q, fid, _LWA) * scale
        e_x = target_x - placement.translation
        e_r = pin.log3(target_R @ placement.rotation.T)
        err_x2 = float(e_x @ e_x)
        err_r2 = float(e_r @ e_r)
        err2 = err_x2 + weight * weight * err_r2
        within = err_x2 <= tol_x2 and err_r2 <= tol_r2
        if err2 < best:
            best_q, best = q, err2
            best_res = (math.sqrt(err_x2), math.sqrt(err_r2))
        if within:
            settled = _Result(q, math.sqrt(err_x2), math.sqrt(err_r2), it, True)
            if not pulling or last_null <= options.null_tol:
                return settled
        if it == options.max_iter:
            break
        if not within:
            history.append(err2)
            if (
                len(history) > options.stall_iter
                and err2 > history[-options.stall_iter - 1] * stall_keep
            ):
                history.clear()
                if pulling:
                    pulling = False
                    continue
                if settled is not None or escapes >= _ESCAPE_TRIES:
                    break
                escapes += 1
                # Seeded per escape: the same inputs always give the same result.
                kick = np.random.default_rng(escapes).uniform(
                    -_ESCAPE_STEP, _ESCAPE_STEP, robot.nq
                )
                q = np.clip(q + kick, robot.q_min, robot.q_max)
                at_limit = True
                continue
        error = np.concatenate((e_x, weight * e_r))
        pull = _limit_objective(q, middle, half) if pulling else None
        dq, dq_null = _step(jac, error, pull, options.null_gain, lam2)
        if at_limit:
            blocked = ((q <= robot.q_min) & (dq < 0.0)) | (
                (q >= robot.q_max) & (dq > 0.0)
            )
            if blocked.any():
                jac[:, blocked] = 0.0
                if pull is not None:
                    pull[0][blocked] = 0.0
                dq, dq_null = _step(jac, error, pull, options.null_gain, lam2)
        null_norm = last_null = float(np.linalg.norm(dq_null))
        if within and null_norm <= options.null_tol:
            return settled  # type: ignore[return-value]
        if pulling and travel + null_norm >= null_travel:
            # The last of the budget: this pose's null-space motion ends here.
            dq -= (1.0 - (null_travel - travel) / null_norm) * dq_null
            pulling = False
        travel += null_norm
        norm = float(np.linalg.norm(dq))
        if norm > options.max_step:
            dq *= options.max_step / norm
        stepped = q + dq
        clipped = np.clip(stepped, robot.q_min, robot.q_max)
        at_limit = bool((clipped != stepped).any())
        q = clipped
    if settled is not None:
        return settled
    return _Result(best_q, best_res[0], best_res[1], it, False)


def _step(
    jac: FloatArray,
    error: FloatArray,
    pull: tuple[FloatArray, FloatArray] | None,
    gain: float,
    lam2: float,
) -> tuple[FloatArray, FloatArray]:
    """Return the DLS step and its null-space part for a weighted ``(6, nv)`` ``J``.

    ``pull`` is ``(∇H, diag ∇²H)`` or None (no null-space term: one 6x6 solve);
    with it one SVD gives both the damped task step and the exact null space
    (of the nonzero columns: a frozen joint's column is zero and its ``∇H``
    entry too, so it does not move).
    """
    if pull is None:
        gram = jac @ jac.T
        gram[np.diag_indices(_TASK_DIM)] += lam2
        task: FloatArray = jac.T @ np.linalg.solve(gram, error)
        return task, np.zeros(0)
    u, sv, vt = np.linalg.svd(jac)
    task = vt[:_TASK_DIM].T @ ((sv / (sv * sv + lam2)) * (u.T @ error))
    basis = vt[_TASK_DIM:]
    grad, hess = pull
    reduced = (basis * hess) @ basis.T
    null: FloatArray = -gain * (basis.T @ np.linalg.solve(reduced, basis @ grad))
    return task + null, null


def _unreachable(
    position: FloatArray,
    orientation: FloatArray,
    result: _Result,
    options: PoseIKOptions,
    index: int | None,
) -> UnreachablePoseError:
    where = "pose" if index is None else f"poses[{index}]"
    x, y, z = (float(c) for c in position)
    qx, qy, qz, qw = (float(c) for c in orientation)
    return UnreachablePoseError(
        f"{where} (position ({x:.4f}, {y:.4f}, {z:.4f}) m, orientation (x, y, z, w) "
        f"({qx:.4f}, {qy:.4f}, {qz:.4f}, {qw:.4f})) is unreachable: residual "
        f"{result.position_residual:.4g} m and {result.orientation_residual:.4g} rad "
        f"after {result.iterations} CLIK iterations (tolerances "
        f"{options.position_tol:g} m, {options.orientation_tol:g} rad)",
        index=index,
        point=position,
        residual=result.position_residual,
        orientation=orientation,
        orientation_residual=result.orientation_residual,
    )


def solve_pose_ik(
    robot: Robot,
    position: npt.ArrayLike,
    orientation: npt.ArrayLike,
    q0: npt.ArrayLike,
    options: PoseIKOptions = DEFAULT_POSE_IK,
) -> FloatArray:
    """Find joint positions that put the end effector at a pose.

    Parameters
    ----------
    robot : Robot
        The arm.
    position : array-like, shape (3,)
        Target end-effector position, world frame [m].
    orientation : array-like, shape (4,)
        Target orientation ``world_R_ee`` as a unit quaternion ``(x, y, z, w)``
        (scalar last).
    q0 : array-like, shape (nq,)
        Initial guess [rad], inside the joint limits. The solution is the one
        CLIK reaches from here (for the redundant Sawyer, moved along its
        self-motion toward mid-range).
    options : PoseIKOptions
        Solver settings (tolerances, weight, damping, caps, null-space pull).

    Returns
    -------
    ndarray, shape (nq,)
        Joint positions within the limits meeting both tolerances.

    Raises
    ------
    InvalidRobotInput
        On a wrong shape, a non-finite value, a quaternion that is not unit or
        ``q0`` outside the joint limits; the message names the argument.
    UnreachablePoseError
        (an :class:`~sim_robot.exceptions.UnreachableError`) if a tolerance is not
        met; the message gives the pose and both residuals.
    """
    target_x = as_vector(position, 3, "position")
    target_q = as_quaternion(orientation, "orientation")
    q = as_vector(q0, robot.nq, "q0")
    check_within(q, robot.q_min, robot.q_max, "q0")
    target_R = Rotation.from_quat(target_q).as_matrix()
    result = _clik_pose(robot, robot.create_data(), target_x, target_R, q, options)
    if not result.reached:
        raise _unreachable(target_x, target_q, result, options, None)
    return result.q


def solve_pose_ik_path(
    robot: Robot,
    positions: npt.ArrayLike,
    orientations: npt.ArrayLike,
    q_start: npt.ArrayLike,
    options: PoseIKOptions = DEFAULT_POSE_IK,
) -> FloatArray:
    """Solve 6-D IK along an end-effector pose path, warm-started pose to pose.

    Each pose starts CLIK from the previous pose's solution, so consecutive
    configurations are close when consecutive poses are and the joint path is
    continuous, away from singularities.

    Parameters
    ----------
    robot : Robot
        The arm.
    positions : array-like, shape (n_points, 3)
        End-effector positions, world frame [m].
    orientations : array-like, shape (n_points, 4)
        End-effector orientations ``world_R_ee``, unit quaternions ``(x, y, z, w)``
        (scalar last), one per position.
    q_start : array-like, shape (nq,)
        Initial guess for the first pose [rad], inside the joint limits.
    options : PoseIKOptions
        Solver settings; both tolerances hold at every pose.

    Returns
    -------
    ndarray, shape (n_points, nq)
        Joint positions [rad], one row per pose, within the joint limits.

    Raises
    ------
    InvalidRobotInput
        On a wrong shape (or counts that differ), a non-finite value, a
        quaternion that is not unit or ``q_start`` outside the limits; the
        message names the argument (and the row).
    UnreachablePoseError
        For the first pose whose tolerances are not met; the message names its
        index, pose and both residuals (also in ``.index``, ``.point``,
        ``.residual`` [m], ``.orientation``, ``.orientation_residual`` [rad]).
    """
    targets_x = as_points(positions, "positions")
    targets_q = as_quaternions(orientations, targets_x.shape[0], "orientations")
    q = as_vector(q_start, robot.nq, "q_start")
    check_within(q, robot.q_min, robot.q_max, "q_start")
    targets_R = Rotation.from_quat(targets_q).as_matrix()
    data = robot.create_data()
    out = np.empty((targets_x.shape[0], robot.nq))
    for k, (target_x, target_R) in enumerate(zip(targets_x, targets_R, strict=True)):
        result = _clik_pose(
            robot, data, target_x, target_R, q, options, options.path_null_travel
        )
        if not result.reached:
            raise _unreachable(target_x, targets_q[k], result, options, k)
        q = result.q
        out[k] = q
    return out
