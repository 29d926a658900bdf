"""From a model, a scene and a robot to a timed joint trajectory (no network).

A skill learnt with orientations is reproduced as poses (:class:`tlgc.Poses`):
its orientations, unit quaternions scalar-last ``(x, y, z, w)`` of the tool
(``world_R_tool``, the end-effector frame of the robot), are interpolated onto the
smoothed path and solved with the positions by 6-D inverse kinematics
(:mod:`sim_robot.pose_ik`); a position-only skill is solved by position IK as
before. The joint path is timed alike.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

import sim_robot
import tlgc
from schemas.base import Array
from schemas.reproduction import ReproduceReply, ReproduceRequest
from schemas.robot import JointTrajectory
from schemas.world import ObstacleSet, PointCloud
from services.reproduction.errors import ReproductionError, reproduction_errors
from services.reproduction.generalized import GeneralizedModels
from services.reproduction.joint_path import joint_path, orientations_at, starts_at_pose
from sim_robot.dynamics import DEFAULT_DT
from sim_robot.limits import limits_of
from sim_robot.moves import point_to_point
from sim_robot.path_smoothing import smooth_path
from sim_robot.path_timing import TimedPath, time_joint_path
from sim_robot.trajectory import TimedTrajectory
from tlgc.correspondence import Correspondence, default_correspondence

# ReproductionError and reproduction_errors are the planner's to export too.
__all__ = [
    "Plan",
    "Planner",
    "ReproductionError",
    "Scene",
    "reply_of",
    "reproduction_errors",
    "scene_obstacles",
    "trajectory_message",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Scene:
    """What perception reported, as tlgc needs it.

    Attributes
    ----------
    obstacles : list of (str, tlgc.Sphere)
        Id and bounding sphere.
    landmarks : dict of str to ndarray (3,)
        Current positions, [m].
    reference : dict of str to ndarray (3,)
        Positions during the demonstrations (the first scene perceived).
    """

    obstacles: list[tuple[str, tlgc.Sphere]] = field(default_factory=list)
    landmarks: dict[str, FloatArray] = field(default_factory=dict)
    reference: dict[str, FloatArray] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Plan:
    """A reproduction for one robot.

    Attributes
    ----------
    correspondence : {"demos", "polar"}
        The one that ran (:func:`tlgc.reproduce`).
    path : ndarray, shape (K, 3)
        The reproduction, [m].
    orientations : ndarray, shape (K, 4), optional
        The tool's orientation at each point of ``path`` (``world_R_tool``, unit
        quaternions ``(x, y, z, w)``); None for a position-only skill.
    path_times : ndarray, shape (K,)
        When the trajectory passes each point, [s].
    timed : TimedPath
        The trajectory (``timed.trajectory``) and its path parameter.
    approach : TimedTrajectory, optional
        From the robot's state to the trajectory's start.
    smoothing_deviation : float
        [m].
    moved_landmarks : list of str
    landmark_error : float, optional
        [m].
    obstacles : list of str
    min_clearance : float, optional
        [m].
    n_corrections : int
    reproduce_ms, ik_ms, timing_ms : float
    """

    correspondence: Correspondence
    path: FloatArray
    orientations: FloatArray | None
    path_times: FloatArray
    timed: TimedPath
    approach: TimedTrajectory | None
    smoothing_deviation: float
    moved_landmarks: list[str]
    landmark_error: float | None
    obstacles: list[str]
    min_clearance: float | None
    n_corrections: int
    reproduce_ms: float
    ik_ms: float
    timing_ms: float

    @property
    def trajectory(self) -> TimedTrajectory:
        """The skill's trajectory."""
        return self.timed.trajectory


class Planner:
    """Reproduces, solves IK and times skills for the vendored robots.

    Parameters
    ----------
    robots : sequence of str
        The robots to load (default every vendored one).

    Attributes
    ----------
    generalized : GeneralizedModels
        The skills generalized to the landmarks of recent requests, kept for
        the next (:mod:`services.reproduction.generalized`).
    """

    def __init__(self, robots: Sequence[str] = sim_robot.ROBOTS) -> None:
        self.robots = {name: sim_robot.load_robot(name) for name in robots}  # type: ignore[arg-type]
        self.generalized = GeneralizedModels()

    def robot(self, name: str) -> sim_robot.Robot:
        """Return the robot named ``name``.

        Raises
        ------
        ReproductionError
            ``not_found``, listing the known robots.
        """
        try:
            return self.robots[name]
        except KeyError:
            raise ReproductionError(
                "not_found",
                f"unknown robot {name!r}; expected one of {sorted(self.robots)}",
            ) from None

    def plan(
        self,
        model: tlgc.GeneralizedCylinder,
        req: ReproduceRequest,
        q_now: npt.ArrayLike,
        *,
        scene: Scene | None = None,
        corrections: Sequence[tlgc.Correction] = (),
    ) -> Plan:
        """Plan the reproduction ``req`` of ``model`` for the robot at ``q_now``.

        Parameters
        ----------
        model : tlgc.GeneralizedCylinder
        req : ReproduceRequest
        q_now : array-like, shape (nq,)
            The robot's joint positions.
        scene : Scene, optional
            Perceived obstacles and landmarks.
        corrections : sequence of tlgc.Correction
            Applied when ``req.apply_corrections``.

        Returns
        -------
        Plan

        Raises
        ------
        ReproductionError
            Unknown robot; generalization asked for without perceived landmarks.
        tlgc.InvalidInput
            A start outside the first cross-section (with ``outside="raise"``).
        tlgc.NoFeasibleReproduction
            An obstacle that cannot be avoided.
        sim_robot.UnreachableError
            A start, goal or path point (or pose) the robot cannot reach.
        sim_robot.exceptions.TimingError
            If the path cannot be timed.
        """
        robot = self.robot(req.robot)
        scene = scene or Scene()
        q0 = np.asarray(q_now, dtype=np.float64)
        x_now = sim_robot.ee_position(robot, q0)
        t0 = time.perf_counter()
        model, moved = self._generalized(model, req, scene)
        named = scene.obstacles if req.avoid_obstacles else []
        spheres = [sphere for _, sphere in named]
        fixes = list(corrections) if req.apply_corrections else []
        start, outside = tlgc.reproduction_start(req.start, x_now, req.outside)
        turn = req.start_orientation
        correspondence = req.correspondence or default_correspondence(model)
        reproduced = tlgc.reproduce(
            model,
            start,
            correspondence=correspondence,
            strategy=req.strategy,
            eta_f=req.eta_f,
            gamma=req.gamma,
            outside=outside,
            obstacles=spheres,
            avoidance=req.avoidance,
            clearance=req.clearance,
            corrections=fixes,
            start_orientation=None if turn is None else np.array(turn.xyzw),
        )
        path, orientations = _positions_and_orientations(reproduced)
        t1 = time.perf_counter()
        smoothed = smooth_path(path, max_deviation=req.max_deviation)
        smoothed_turns = (
            None if orientations is None else orientations_at(orientations, smoothed)
        )
        q_path = joint_path(
            robot,
            smoothed.points,
            q0,
            orientations=smoothed_turns,
            at_start=starts_at_pose(robot, q0, smoothed.points, smoothed_turns),
        )
        t2 = time.perf_counter()
        limits = limits_of(robot)
        timed = time_joint_path(q_path, limits, DEFAULT_DT)
        approach = None
        if np.abs(q_path[0] - q0).max() > 1e-6:
            approach = point_to_point(q0, q_path[0], limits, DEFAULT_DT)
        t3 = time.perf_counter()
        s_points = np.interp(smoothed.arc_length, smoothed.params, timed.knots)
        return Plan(
            correspondence=correspondence,
            path=path,
            orientations=orientations,
            path_times=timed.times_at(s_points),
            timed=timed,
            approach=approach,
            smoothing_deviation=smoothed.deviation,
            moved_landmarks=moved,
            landmark_error=tlgc.landmark_error(model, scene.landmarks, moved),
            obstacles=[name for name, _ in named],
            min_clearance=tlgc.min_clearance(path, spheres),
            n_corrections=len(fixes),
            reproduce_ms=1e3 * (t1 - t0),
            ik_ms=1e3 * (t2 - t1),
            timing_ms=1e3 * (t3 - t2),
        )

    def _generalized(
        self, model: tlgc.GeneralizedCylinder, req: ReproduceRequest, scene: Scene
    ) -> tuple[tlgc.GeneralizedCylinder, list[str]]:
        spec = req.generalize
        if spec is None:
            return model, []
        if spec.source is not None:
            source = {lm.name: np.asarray(lm.position) for lm in spec.source}
        else:
            source = scene.reference
        if not scene.landmarks or not source:
            raise ReproductionError(
                "not_found",
                "generalization needs landmarks, and none have been perceived "
                "(is perception running?)",
            )
        return self.generalized.get(
            model,
            source,
            scene.landmarks,
            min_shift=spec.min_shift,
            method=spec.method,
            regularization=spec.regularization,
        )


def _positions_and_orientations(
    reproduced: FloatArray | tlgc.Poses,
) -> tuple[FloatArray, FloatArray | None]:
    """Split what :func:`tlgc.reproduce` returned: (K, 3) [m] and (K, 4) or None."""
    if isinstance(reproduced, tlgc.Poses):
        return reproduced.positions, reproduced.orientations
    return reproduced, None


def trajectory_message(
    robot: sim_robot.Robot, trajectory: TimedTrajectory
) -> JointTrajectory:
    """Return the message of a timed trajectory of ``robot``."""
    return JointTrajectory.from_arrays(
        robot.joint_names,
        trajectory.times,
        trajectory.positions,
        trajectory.velocities,
        trajectory.accelerations,
    )


def reply_of(
    robot: sim_robot.Robot, req: ReproduceRequest, revision: int, plan: Plan
) -> ReproduceReply:
    """Return the reply message of a plan (without execution results)."""
    trajectory = plan.trajectory
    p0 = plan.path[0]
    return ReproduceReply(
        skill=req.skill,
        revision=revision,
        robot=robot.name,
        start=(float(p0[0]), float(p0[1]), float(p0[2])),
        correspondence=plan.correspondence,
        cartesian_path=Array.from_numpy(plan.path),
        orientations=(
            None if plan.orientations is None else Array.from_numpy(plan.orientations)
        ),
        path_times=Array.from_numpy(plan.path_times),
        trajectory=trajectory_message(robot, trajectory),
        approach=trajectory_message(robot, plan.approach) if plan.approach else None,
        duration=trajectory.duration,
        time_optimal_duration=trajectory.time_optimal_duration,
        smoothing_deviation=plan.smoothing_deviation,
        moved_landmarks=plan.moved_landmarks,
        landmark_error=plan.landmark_error,
        obstacles=plan.obstacles,
        min_clearance=plan.min_clearance,
        n_corrections=plan.n_corrections,
        reproduce_ms=plan.reproduce_ms,
        ik_ms=plan.ik_ms,
        timing_ms=plan.timing_ms,
    )


def scene_obstacles(msg: ObstacleSet) -> list[tuple[str, tlgc.Sphere]]:
    """Return the obstacles of a message as spheres (clouds: their bounding sphere)."""
    out = []
    for obstacle in msg.obstacles:
        geometry = obstacle.geometry
        if isinstance(geometry, PointCloud):
            sphere = tlgc.bounding_sphere(geometry.points.to_numpy())
        else:
            sphere = tlgc.Sphere(np.asarray(geometry.center), geometry.radius)
        out.append((obstacle.id, sphere))
    return out
