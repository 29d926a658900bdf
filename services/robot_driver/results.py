"""What a goal of the robot driver did: result messages and the taught demo.

End-effector paths are ``(n, 3)`` [m], world frame, one row per recorded step of
an :class:`~services.robot_driver.progress.Outcome`; their orientations are
``world_R_ee`` as rotation matrices ``(n, 3, 3)`` or unit quaternions ``(n, 4)``,
scalar-last ``(x, y, z, w)`` (:mod:`tlgc.quaternions`), resampled on the sphere.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

import sim_robot
from schemas.base import Array
from schemas.refinement import RefineTarget
from schemas.robot import (
    ExecuteRequest,
    ExecuteResult,
    TeachRequest,
    Tracking,
)
from services.robot_driver.arm import Arm
from services.robot_driver.goals import GoalRejected
from services.robot_driver.progress import Outcome
from sim_robot.trajectory import resample_by_time
from tlgc import quaternions

FloatArray = npt.NDArray[np.float64]


def tracking_of(arm: Arm, outcome: Outcome, executed: FloatArray) -> Tracking:
    """Return the tracking errors of an outcome (executed EE path given)."""
    if outcome.q.shape[0] == 0:
        return Tracking(joint_max_error=0.0, ee_rms_error=0.0, ee_max_error=0.0)
    reference = arm.ee_path(outcome.q_ref)
    err = np.linalg.norm(executed - reference, axis=1)
    return Tracking(
        joint_max_error=float(np.max(np.abs(outcome.q - outcome.q_ref))),
        ee_rms_error=float(np.sqrt(np.mean(err**2))),
        ee_max_error=float(err.max()),
    )


def compliant_baseline(arm: Arm, outcome: Outcome) -> FloatArray:
    """Return the end-effector path of the same compliant goal without the hand.

    The compliant controller lags its reference (it has no feed-forward); the
    difference between the executed path and this one is what the teacher's hand
    did. Simulated unpaced on a separate simulator, from the goal's start.

    Returns
    -------
    ndarray, shape (n, 3)
        [m], one row per recorded step of ``outcome``.
    """
    return arm.ee_path(_baseline_q(arm, outcome))


def _baseline_q(arm: Arm, outcome: Outcome) -> FloatArray:
    """Return the joint rows (n, nq) of the goal without the hand [rad]."""
    sim = sim_robot.Simulator(arm.robot, outcome.q_start, dt=arm.dt)
    if outcome.compliance is not None:
        sim.set_compliant(outcome.compliance.stiffness, outcome.compliance.damping)
    return sim.run(outcome.q_ref).q


def corrected_path(
    outcome: Outcome,
    executed: FloatArray,
    target: RefineTarget,
    baseline: FloatArray | None = None,
) -> FloatArray:
    """Return the corrected reproduction, (K, 3) [m].

    The end effector at the reproduction's time stamps; with ``baseline`` (the
    same goal without the hand), the reproduction moved by what the hand did,
    ``original + executed(t) - baseline(t)``.
    """
    at = np.clip(target.path_times.to_numpy(), outcome.times[0], outcome.times[-1])
    moved = resample_by_time(outcome.times, executed, at)
    if baseline is None:
        return moved
    lag = resample_by_time(outcome.times, baseline, at)
    return np.asarray(target.original.to_numpy() + moved - lag, dtype=np.float64)


def corrected_orientations(
    outcome: Outcome,
    executed: FloatArray,
    target: RefineTarget,
    baseline: FloatArray | None = None,
) -> FloatArray:
    """Return the orientations of the corrected reproduction, (K, 4) ``x, y, z, w``.

    As :func:`corrected_path`: the end effector's orientation at the
    reproduction's time stamps, or with ``baseline`` (the goal without the
    hand) the original turned by what the hand turned, ``executed(t)
    baseline(t)^-1 original`` (a turn in the world frame).

    Parameters
    ----------
    outcome : Outcome
    executed : ndarray, shape (n, 3, 3)
        ``world_R_ee`` at each recorded step.
    target : RefineTarget
        With ``original_orientations``.
    baseline : ndarray, shape (n, 3, 3), optional
        ``world_R_ee`` of the goal without the hand.
    """
    assert target.original_orientations is not None
    at = np.clip(target.path_times.to_numpy(), outcome.times[0], outcome.times[-1])

    def at_stamps(rotations: FloatArray) -> FloatArray:
        turns = quaternions.continuous(quaternions.from_matrix(rotations))
        if turns.shape[0] < 2:
            return np.repeat(turns[:1], at.shape[0], axis=0)
        return quaternions.resample(turns, outcome.times, at)

    moved = at_stamps(executed)
    if baseline is None:
        return moved
    hand = quaternions.multiply(moved, quaternions.conjugate(at_stamps(baseline)))
    original = target.original_orientations.to_numpy().astype(np.float64)
    turned = quaternions.multiply(hand, original)
    return np.asarray(
        turned / np.linalg.norm(turned, axis=-1, keepdims=True), dtype=np.float64
    )


def execute_result(
    arm: Arm,
    outcome: Outcome,
    req: ExecuteRequest,
    *,
    wall_time: float,
    record: bool = True,
) -> tuple[ExecuteResult, FloatArray | None]:
    """Return the result message of an execute goal and the corrected path, if any."""
    executed = arm.ee_path(outcome.q) if outcome.q.shape[0] else np.zeros((0, 3))
    corrected = turns = None
    if req.refine is not None and outcome.code == "success" and executed.shape[0]:
        baseline_q = None
        if req.compliance is not None and req.hand is not None:
            baseline_q = _baseline_q(arm, outcome)
        baseline = arm.ee_path(baseline_q) if baseline_q is not None else None
        corrected = corrected_path(outcome, executed, req.refine, baseline)
        if req.refine.original_orientations is not None:
            turns = corrected_orientations(
                outcome,
                arm.ee_rotations(outcome.q),
                req.refine,
                arm.ee_rotations(baseline_q) if baseline_q is not None else None,
            )
    result = ExecuteResult(
        code=outcome.code,  # type: ignore[arg-type]
        message=outcome.message,
        goal_id=req.goal_id,
        robot=arm.robot.name,
        duration=outcome.duration,
        wall_time=wall_time,
        tracking=tracking_of(arm, outcome, executed) if executed.shape[0] else None,
        executed_times=Array.from_numpy(outcome.times) if record else None,
        executed_path=Array.from_numpy(executed) if record else None,
        final_positions=outcome.final_q.tolist(),
        corrected=Array.from_numpy(corrected) if corrected is not None else None,
        corrected_orientations=Array.from_numpy(turns) if turns is not None else None,
    )
    return result, corrected


def rejected_result(arm: Arm, goal_id: str, exc: GoalRejected) -> ExecuteResult:
    """Return the result of a goal refused before it ran (the arm did not move)."""
    return ExecuteResult(
        code=exc.code,
        message=str(exc),
        goal_id=goal_id,
        robot=arm.robot.name,
        final_positions=arm.q.tolist(),
    )


def _guided(outcome: Outcome, req: TeachRequest, compliant_from: int) -> slice:
    """Return the recorded steps of the guided part of a teach run."""
    assert outcome.ee is not None
    stop = min(
        outcome.ee.shape[0],
        compliant_from + max(1, math.ceil(req.duration / outcome.dt)),
    )
    return slice(compliant_from, stop)


def teach_demo(outcome: Outcome, req: TeachRequest, compliant_from: int) -> FloatArray:
    """Return the recorded demonstration: the guided part, resampled to the guide."""
    assert outcome.ee is not None
    n = req.guide.shape[0]
    steps = _guided(outcome, req, compliant_from)
    times = outcome.times[steps] - outcome.times[steps.start]
    points = outcome.ee[steps]
    if points.shape[0] < 2:
        return np.repeat(points[:1], n, axis=0)
    return resample_by_time(times, points, np.linspace(0.0, times[-1], n))


def teach_orientations(
    outcome: Outcome, req: TeachRequest, compliant_from: int
) -> FloatArray:
    """Return the orientations of the demonstration of :func:`teach_demo`.

    Returns
    -------
    ndarray, shape (n, 4)
        ``world_R_ee`` at the demo's samples (the guide's length), unit
        quaternions ``(x, y, z, w)``, sign-continuous along the demo.
    """
    assert outcome.ee_rotations is not None
    n = req.guide.shape[0]
    steps = _guided(outcome, req, compliant_from)
    times = outcome.times[steps] - outcome.times[steps.start]
    turns = quaternions.continuous(quaternions.from_matrix(outcome.ee_rotations[steps]))
    if turns.shape[0] < 2:
        return np.repeat(turns[:1], n, axis=0)
    return quaternions.resample(turns, times, np.linspace(0.0, times[-1], n))
