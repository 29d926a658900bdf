"""Messages of the robot drivers.

A driver runs one simulated arm: it publishes :class:`RobotState` at 100 Hz of
simulated time, executes a :class:`JointTrajectory` sent in an
:class:`ExecuteRequest` (answered, once the motion is over, by an
:class:`ExecuteResult` whose ``code`` follows ROS's FollowJointTrajectory), stops
on a :class:`CancelRequest`, and records kinesthetic demonstrations
(:class:`TeachRequest`). The reproduction service's messages are in
:mod:`schemas.reproduction`.

Units: positions [m] in the world frame, joint positions [rad], velocities
[rad/s], accelerations [rad/s^2], forces [N], times [s] (trajectory times from
the start of the motion), stamps [ns] since the Unix epoch. Orientations are
named unit quaternions, scalar-last ``(x, y, z, w)``
(:class:`schemas.orientation.Quaternion`), as ROS, Foxglove and scipy.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Annotated, ClassVar, Literal, TypeAlias

import numpy as np
import numpy.typing as npt
from pydantic import AfterValidator, Field, model_validator

from schemas.base import Array, Message, Model, Point3, Points
from schemas.fields import (
    DeadlineNs,
    GoalId,
    JointName,
    Matrix,
    NonNegative,
    Positive,
    RobotName,
    SkillName,
    Times,
)
from schemas.orientation import Quaternion, Quaternions
from schemas.refinement import RefineTarget
from schemas.result_codes import ErrorCode, ErrorCoded, ResultCode

MAX_JOINTS = 32


def deadline_after(timeout_s: float) -> int:
    """Return the deadline [ns] of a goal whose client waits ``timeout_s`` [s]."""
    return time.time_ns() + int(timeout_s * 1e9)


RobotMode: TypeAlias = Literal["idle", "executing", "stopping", "teaching"]


def _nonzero(v: Point3) -> Point3:
    if math.hypot(*v) == 0.0:
        raise ValueError("direction must be a non-zero vector")
    return v


class JointTrajectory(Model):
    """A joint trajectory sampled at given times.

    Attributes
    ----------
    joint_names : list of str
        One per column, in the robot's order (a driver also accepts a
        permutation of its joints).
    times : Array, float (n,)
        From the start of the motion, [s]; the first is 0, strictly increasing.
    positions, velocities, accelerations : Array, float (n, ndof)
        [rad], [rad/s], [rad/s^2].
    """

    joint_names: list[JointName] = Field(min_length=1, max_length=MAX_JOINTS)
    times: Times
    positions: Matrix
    velocities: Matrix
    accelerations: Matrix

    @model_validator(mode="after")
    def _check_shapes(self) -> JointTrajectory:
        n, ndof = self.times.shape[0], len(self.joint_names)
        if n < 1:
            raise ValueError("a trajectory needs at least one sample")
        for name in ("positions", "velocities", "accelerations"):
            shape = getattr(self, name).shape
            if shape != (n, ndof):
                raise ValueError(
                    f"{name} must have shape ({n}, {ndof}) (times x joint_names), "
                    f"got {shape}"
                )
        return self

    @classmethod
    def from_arrays(
        cls,
        joint_names: Sequence[str],
        times: npt.ArrayLike,
        positions: npt.ArrayLike,
        velocities: npt.ArrayLike,
        accelerations: npt.ArrayLike,
    ) -> JointTrajectory:
        """Build a trajectory from numpy arrays (float64 on the wire)."""

        def arr(x: npt.ArrayLike) -> Array:
            return Array.from_numpy(np.asarray(x, dtype=np.float64))

        return cls(
            joint_names=list(joint_names),
            times=arr(times),
            positions=arr(positions),
            velocities=arr(velocities),
            accelerations=arr(accelerations),
        )

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.times.shape[0])

    @property
    def duration(self) -> float:
        """Time of the last sample, [s]."""
        return float(self.times.to_numpy()[-1])


class Compliance(Model):
    """Compliant execution: a Cartesian spring at the end effector.

    Attributes
    ----------
    stiffness : float
        [N/m], in [0, 1e4]; a steady force ``f`` moves the end effector by about
        ``f / stiffness`` off the trajectory.
    damping : float
        [N s/m].
    """

    stiffness: Annotated[float, Field(ge=0, le=1e4)] = 300.0
    damping: NonNegative = 30.0


class ForceBump(Model):
    """The scripted teacher's hand: a Gaussian force pulse on the end effector.

    ``f(t) = peak * direction / |direction| * exp(-(t - center)^2 / (2 width^2))``,
    world axes, ``t`` from the start of the motion.

    Attributes
    ----------
    peak : float
        [N], at most 200.
    direction : (float, float, float)
        Non-zero; normalised by the driver.
    center : float
        [s].
    width : float
        Standard deviation of the pulse, [s].
    """

    kind: Literal["bump"] = "bump"
    peak: Annotated[float, Field(ge=0, le=200)]
    direction: Annotated[Point3, AfterValidator(_nonzero)]
    center: NonNegative
    width: Positive


class ExecuteRequest(Message):
    """Execute a trajectory; answered by an :class:`ExecuteResult` once it is over.

    Attributes
    ----------
    trajectory : JointTrajectory
        Must start at the robot's current state and stay within its position,
        velocity and acceleration limits.
    goal_id : str
    path_tolerance : float
        Largest tracking error of any joint during the motion, [rad].
    goal_tolerance : float
        Largest error of any joint at the end, [rad].
    goal_time : float
        How long the arm may take to settle within ``goal_tolerance`` after the
        last sample, [s] of simulated time.
    start_tolerance : float
        Largest distance of the first sample from the current positions, [rad].
    compliance : Compliance, optional
        Execute compliantly (kinesthetic correction); tolerances are then not
        checked.
    hand : ForceBump, optional
        The scripted teacher's hand.
    refine : RefineTarget, optional
        After the motion, send the correction to the learner.
    deadline_ns : int, optional
        The latest time the motion may start, wall clock [ns]; set by the client
        from its timeout (:func:`deadline_after`): later, it is refused
        (``invalid_goal``), not run. None: no deadline.
    """

    schema_version: Literal[1] = 1
    trajectory: JointTrajectory
    goal_id: GoalId = ""
    path_tolerance: Positive = 0.05
    goal_tolerance: Positive = 0.01
    goal_time: NonNegative = 1.0
    start_tolerance: Positive = 0.01
    compliance: Compliance | None = None
    hand: ForceBump | None = None
    refine: RefineTarget | None = None
    deadline_ns: DeadlineNs | None = None


class Tracking(Model):
    """How closely the arm followed its reference.

    Attributes
    ----------
    joint_max_error : float
        [rad].
    ee_rms_error, ee_max_error : float
        End effector against the end effector of the reference, [m].
    """

    joint_max_error: NonNegative
    ee_rms_error: NonNegative
    ee_max_error: NonNegative


class ExecuteResult(Message, ErrorCoded):
    """The outcome of a goal (or of a teach run).

    Attributes
    ----------
    code : str
        One of :data:`schemas.result_codes.RESULT_CODES`.
    error_code : int
        ROS's FollowJointTrajectory number of ``code``, derived from it
        (:data:`schemas.result_codes.ERROR_CODES`): filled in when absent,
        refused when it disagrees.
    message : str
        Why, when it is not a success.
    goal_id, robot : str
    duration : float
        Simulated time from the start of the motion to the end of settling, [s].
    wall_time : float
        [s].
    tracking : Tracking, optional
    executed_times : Array, float (n,), optional
        Simulated time of each step from the start of the motion, [s].
    executed_path : Array, float (n, 3), optional
        End effector at each step, [m].
    final_positions : list of float
        Joint positions at the end, [rad].
    corrected : Array, float (K, 3), optional
        The end effector at ``refine.path_times`` (what was sent to the learner).
    corrected_orientations : Array, float (K, 4), optional
        Its orientations, ``(x, y, z, w)``, when ``refine`` had
        ``original_orientations``.
    refined_revision : int, optional
        The revision the learner made of the correction.
    refine_error : str
        Why no refinement was made, when one was asked for.
    """

    schema_version: Literal[1] = 1
    code: ResultCode
    error_code: ErrorCode = 0
    message: str = ""
    goal_id: GoalId = ""
    robot: RobotName
    duration: NonNegative = 0.0
    wall_time: NonNegative = 0.0
    tracking: Tracking | None = None
    executed_times: Times | None = None
    executed_path: Points | None = None
    final_positions: list[float] = Field(default_factory=list, max_length=MAX_JOINTS)
    corrected: Points | None = None
    corrected_orientations: Quaternions | None = None
    refined_revision: Annotated[int, Field(ge=1)] | None = None
    refine_error: str = ""


class CancelRequest(Message):
    """Cancel the running goal (``goal_id`` empty: whatever runs)."""

    schema_version: Literal[1] = 1
    goal_id: GoalId = ""


class CancelReply(Message):
    """Whether a goal was canceled; its result comes with the goal's own reply."""

    schema_version: Literal[1] = 1
    canceled: bool
    goal_id: GoalId = ""
    message: str = ""


class RobotState(Message):
    """The state of one arm, published at 100 Hz of simulated time.

    Version 2 carries ``ee_orientation`` as a named quaternion
    ``{"x", "y", "z", "w"}``, scalar-last as ROS, Foxglove and scipy; version 1
    carried it as an unnamed ``(w, x, y, z)`` list, scalar first, and is
    refused (``unsupported_version``) rather than read in the wrong order.

    Attributes
    ----------
    robot : str
    stamp_ns : int
        Wall clock, [ns] since the Unix epoch.
    sim_time : float
        Simulated time since the driver started, [s].
    joint_names : list of str
    positions, velocities : list of float
        [rad], [rad/s].
    effort : list of float, optional
        Joint torques the actuators apply, [N m], one per position (ROS
        JointState's ``effort``); absent when the driver does not know them.
    ee_position : (float, float, float)
        [m].
    ee_orientation : Quaternion
        ``world_R_ee`` as a unit quaternion, scalar-last ``(x, y, z, w)``.
    mode : {"idle", "executing", "stopping", "teaching"}
    goal_id : str
        The goal being executed (empty when idle).
    progress : float
        Fraction of the goal's trajectory done, in [0, 1].
    tracking_error : float
        Largest joint tracking error of the running goal so far, [rad].
    time_scale : float
        Simulated seconds per wall second while executing.
    seq : int, optional
        Counts the states of one driver process from 0 (for gap counts).
    """

    schema_version: Literal[2] = 2  # type: ignore[assignment]
    robot: RobotName
    stamp_ns: Annotated[int, Field(ge=0)]
    sim_time: NonNegative
    joint_names: list[JointName] = Field(max_length=MAX_JOINTS)
    positions: list[float] = Field(max_length=MAX_JOINTS)
    velocities: list[float] = Field(max_length=MAX_JOINTS)
    effort: list[float] | None = Field(default=None, max_length=MAX_JOINTS)
    ee_position: Point3
    ee_orientation: Quaternion
    mode: RobotMode = "idle"
    goal_id: GoalId = ""
    progress: Annotated[float, Field(ge=0, le=1)] = 0.0
    tracking_error: NonNegative = 0.0
    time_scale: Positive = 1.0
    seq: Annotated[int, Field(ge=0)] | None = None

    _earlier_versions: ClassVar[dict[int, str]] = {
        1: "version 1 carried ee_orientation as an unnamed (w, x, y, z) list; "
        "version 2 carries a named {x, y, z, w}, scalar-last as ROS, Foxglove "
        "and scipy"
    }

    @model_validator(mode="after")
    def _check_effort(self) -> RobotState:
        if self.effort is not None and len(self.effort) != len(self.positions):
            raise ValueError(f"effort needs {len(self.positions)} values, one a joint")
        return self


class TeachRequest(Message):
    """Record a kinesthetic demonstration: a scripted hand guides the compliant arm.

    The driver first moves the end effector to ``guide[0]`` (jerk-limited), then
    makes the arm compliant (no spring of its own) while a hand pulls the end
    effector along ``guide`` in ``duration`` with a spring of ``hand_stiffness``;
    the recorded end-effector path, resampled to the length of ``guide``, is the
    demonstration, with the end effector's orientation at each of its points.

    Attributes
    ----------
    skill : str
    guide : Array, float (n, 3), [m]
        The path the hand follows, n >= 2, sampled evenly in time.
    duration : float
        [s], at most 600.
    hand_stiffness : float
        [N/m].
    hand_damping : float
        [N s/m].
    action : {"add_demo", "record"}
        Send the demonstration to the learner (a refinement that adds it, or
        replaces ``replace_index``), or only return it.
    replace_index : int, optional
    base_revision : int, optional
    goal_id : str
    deadline_ns : int, optional
        The latest time the run may start, as in :class:`ExecuteRequest`.
    """

    schema_version: Literal[1] = 1
    skill: SkillName
    guide: Points
    duration: Annotated[float, Field(gt=0, le=600)]
    hand_stiffness: Annotated[float, Field(gt=0, le=5000)] = 1500.0
    hand_damping: NonNegative = 60.0
    action: Literal["add_demo", "record"] = "add_demo"
    replace_index: Annotated[int, Field(ge=0)] | None = None
    base_revision: Annotated[int, Field(ge=1)] | None = None
    goal_id: GoalId = ""
    deadline_ns: DeadlineNs | None = None

    @model_validator(mode="after")
    def _check_guide(self) -> TeachRequest:
        if self.guide.shape[0] < 2:
            raise ValueError("guide needs at least 2 points")
        return self


class TeachResult(Message, ErrorCoded):
    """The recorded demonstration.

    Attributes
    ----------
    code : str
        ``success``, ``invalid_goal`` (e.g. an unreachable guide), ``canceled``
        or ``aborted``.
    error_code : int
        ROS's number of ``code``, derived from it (as in :class:`ExecuteResult`).
    message : str
    robot : str
    demo : Array, float (n, 3), optional
        The recorded end-effector path, [m].
    orientation : Array, float (n, 4), optional
        The end effector's orientation at each point of ``demo``
        (``world_R_ee``), unit quaternions scalar-last ``(x, y, z, w)``.
    guide_rms_error, guide_max_error : float
        ``demo`` against ``guide``, [m].
    duration : float
        Simulated time of the approach and the demonstration, [s].
    refined_revision : int, optional
    refine_error : str
    """

    schema_version: Literal[1] = 1
    code: Literal["success", "invalid_goal", "canceled", "aborted"]
    error_code: ErrorCode = 0
    message: str = ""
    robot: RobotName
    demo: Points | None = None
    orientation: Quaternions | None = None
    guide_rms_error: NonNegative = 0.0
    guide_max_error: NonNegative = 0.0
    duration: NonNegative = 0.0
    refined_revision: Annotated[int, Field(ge=1)] | None = None
    refine_error: str = ""
