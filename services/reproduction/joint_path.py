"""A smoothed Cartesian path, with or without orientations, to a joint path.

The inverse-kinematics stage of :class:`services.reproduction.planner.Planner`:
positions alone by CLIK (:func:`sim_robot.solve_ik_path`), poses by 6-D IK
(:func:`sim_robot.pose_ik.solve_pose_ik_path`; the redundant Sawyer keeps away
from its joint limits). Orientations are unit quaternions scalar-last
``(x, y, z, w)`` of the tool, ``world_R_tool``, which is the robot's end-effector
frame.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation, RotationSpline

import sim_robot
import tlgc
from services.reproduction.errors import ReproductionError
from sim_robot.path_smoothing import SmoothedPath

FloatArray = npt.NDArray[np.float64]

IK_OPTIONS: Final = sim_robot.IKOptions(tol=1e-5)  # [m]
POSE_IK_OPTIONS: Final = sim_robot.PoseIKOptions(
    position_tol=1e-5, orientation_tol=1e-4
)  # [m], [rad]
# An arm whose tool is this close to the start orientation is already there [rad]
# (with tlgc.starts_at's position tolerance, 0.5 mm).
AT_START_ANGLE: Final = 1e-3


def orientations_at(orientations: FloatArray, smoothed: SmoothedPath) -> FloatArray:
    """Return the reproduction's orientations at the samples of its smoothed path.

    A cubic rotation spline (continuous angular acceleration, as the quintic
    position spline keeps the joint path's third derivative bounded) through
    the reproduction's orientations over its arc length, evaluated at each
    sample's arc length. Samples where the reproduction does not move keep the
    first orientation there: the smoothed path is parameterized by where the
    tool goes, so a turn in place is not followed.

    Parameters
    ----------
    orientations : ndarray, shape (K, 4)
        Unit quaternions ``(x, y, z, w)``, one per point of the reproduction.
    smoothed : SmoothedPath
        Its smoothed path (``smoothed.arc_length`` (K,), ``smoothed.params`` (m,)).

    Returns
    -------
    ndarray, shape (m, 4)
        Unit quaternions ``(x, y, z, w)`` at ``smoothed.points``.
    """
    arc = smoothed.arc_length
    moving = np.concatenate(([True], np.diff(arc) > 1e-12))
    rotations = Rotation.from_quat(orientations[moving])
    if int(moving.sum()) < 2:
        return np.repeat(rotations.as_quat()[:1], smoothed.params.size, axis=0)
    spline = RotationSpline(arc[moving], rotations)
    params = np.clip(smoothed.params, arc[0], arc[moving][-1])
    out: FloatArray = spline(params).as_quat()
    return out


def starts_at_pose(
    robot: sim_robot.Robot,
    q0: FloatArray,
    points: FloatArray,
    orientations: FloatArray | None,
) -> bool:
    """Return whether the arm at ``q0`` already is at the path's first pose."""
    if orientations is None:
        return tlgc.starts_at(points, sim_robot.ee_position(robot, q0))
    world_T_ee = sim_robot.ee_pose(robot, q0)
    if not tlgc.starts_at(points, world_T_ee[:3, 3]):
        return False
    turn = Rotation.from_matrix(world_T_ee[:3, :3]).inv() * Rotation.from_quat(
        orientations[0]
    )
    return bool(turn.magnitude() <= AT_START_ANGLE)


def joint_path(
    robot: sim_robot.Robot,
    points: FloatArray,
    q0: FloatArray,
    *,
    orientations: FloatArray | None = None,
    at_start: bool = False,
) -> FloatArray:
    """Return the joint path of a Cartesian path, solving its start once.

    With ``orientations`` every pose is solved by 6-D IK
    (:func:`sim_robot.pose_ik.solve_pose_ik_path`, the Sawyer keeping away from
    its joint limits), otherwise the positions alone (:func:`sim_robot
    .solve_ik_path`). The start's solution seeds the rest of the path and is the
    approach's goal; an arm already at the start keeps its configuration ``q0``
    and seeds the path from it. The goal is solved once first, from ``q0``, to
    name it when it is out of reach.

    Parameters
    ----------
    robot : sim_robot.Robot
    points : ndarray, shape (m, 3)
        [m], world frame; ``m >= 2``.
    q0 : ndarray, shape (nq,)
        The robot's joint positions [rad].
    orientations : ndarray, shape (m, 4), optional
        The tool's orientation at each point (``world_R_tool`` of the end
        effector), unit quaternions scalar-last ``(x, y, z, w)``.
    at_start : bool
        The arm already is at the first point (and orientation).

    Returns
    -------
    ndarray, shape (m, nq)
        [rad].

    Raises
    ------
    ReproductionError
        ``infeasible``: the start or the goal is out of reach (named, with how
        far the closest reach is).
    sim_robot.UnreachableError
        A point of the path in between is out of reach
        (:class:`~sim_robot.exceptions.UnreachablePoseError` for a pose).
    sim_robot.InvalidRobotInput
        Orientations that are not unit quaternions, or not one per point.
    """
    if orientations is None:
        q_start = q0 if at_start else _reach(robot, "start", points[0], None, q0)
        _reach(robot, "goal", points[-1], None, q0)
        rest = sim_robot.solve_ik_path(robot, points[1:], q_start, IK_OPTIONS)
    else:
        if orientations.shape != (points.shape[0], 4):
            raise sim_robot.InvalidRobotInput(
                f"orientations must have shape ({points.shape[0]}, 4), one "
                f"quaternion (x, y, z, w) per point, got {orientations.shape}"
            )
        q_start = (
            q0 if at_start else _reach(robot, "start", points[0], orientations[0], q0)
        )
        _reach(robot, "goal", points[-1], orientations[-1], q0)
        rest = sim_robot.solve_pose_ik_path(
            robot, points[1:], orientations[1:], q_start, POSE_IK_OPTIONS
        )
    return np.vstack((q_start, rest))


def _reach(
    robot: sim_robot.Robot,
    what: str,
    point: FloatArray,
    orientation: FloatArray | None,
    q0: FloatArray,
) -> FloatArray:
    """Solve IK of one point (or pose), naming it clearly when it is out of reach."""
    x, y, z = (float(c) for c in point)
    try:
        if orientation is None:
            return sim_robot.solve_ik(robot, point, q0, IK_OPTIONS)
        return sim_robot.solve_pose_ik(robot, point, orientation, q0, POSE_IK_OPTIONS)
    except sim_robot.UnreachablePoseError as exc:
        qx, qy, qz, qw = (float(c) for c in orientation)  # type: ignore[union-attr]
        raise ReproductionError(
            "infeasible",
            f"the {what} pose, position ({x:.3f}, {y:.3f}, {z:.3f}) m and "
            f"orientation (x, y, z, w) ({qx:.3f}, {qy:.3f}, {qz:.3f}, {qw:.3f}), "
            f"is outside the {robot.name}'s reach (the closest is "
            f"{exc.residual * 1e3:.1f} mm and "
            f"{np.degrees(exc.orientation_residual):.1f} deg away)",
        ) from exc
    except sim_robot.UnreachableError as exc:
        raise ReproductionError(
            "infeasible",
            f"the {what} ({x:.3f}, {y:.3f}, {z:.3f}) m is outside the "
            f"{robot.name}'s workspace (the closest reach is "
            f"{exc.residual * 1e3:.1f} mm away)",
        ) from exc
