"""Messages of the reproduction service: a skill, for one robot, as a trajectory.

:class:`ReproduceRequest` -> :class:`ReproduceReply`: the skill generalized to
moved landmarks (:class:`Generalization`), clear of perceived obstacles, turned
into a timed joint trajectory of one robot and, if asked, executed.

Units as in :mod:`schemas.robot`: positions [m] in the world frame, joint
positions [rad], times [s], stamps [ns] since the Unix epoch. A skill with
orientation is reproduced as poses: its orientations are unit quaternions of
the tool (``world_R_tool``), scalar-last ``(x, y, z, w)`` as ROS, Foxglove and
scipy.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from schemas.base import Message, Model, Point3, Points
from schemas.fields import DeadlineNs, NonNegative, RobotName, SkillName, Times
from schemas.orientation import Quaternion, Quaternions
from schemas.robot import Compliance, ExecuteResult, ForceBump, JointTrajectory
from schemas.vocabulary import (
    Avoidance,
    Correspondence,
    GeneralizeMethod,
    Outside,
    Strategy,
)
from schemas.world import MAX_LANDMARKS, MAX_OBSTACLES, Landmark

# Ranges of the numbers the maths handles. The ratio decays as exp(-gamma u):
# beyond 1e4 [1/m] it has reached eta_f within 1 mm, the same as larger values.
# The thin-plate-spline smoothing weighs the landmarks by 1/sqrt(lambda); a
# lambda of 1e6 already leaves the affine part alone. A landmark moved by more
# than 100 m is not one of a robot's scene.
MAX_GAMMA = 1e4
MAX_REGULARIZATION = 1e6
MAX_SHIFT = 100.0


class Generalization(Model):
    """Generalize the skill to where the landmarks are now (paper §4.3).

    Attributes
    ----------
    method : {"lte", "tps"}
    source : list of Landmark, optional
        Where the landmarks were during the demonstrations; default the first
        scene the reproduction service perceived.
    min_shift : float
        A landmark counts as moved when it is farther than this from its source
        position, [m]; without a moved landmark the skill is used as it is.
    regularization : float
        In ``[0, MAX_REGULARIZATION]``: 0 interpolates the landmarks, larger
        values smooth the map towards an affine one.
    """

    method: GeneralizeMethod = "lte"
    source: list[Landmark] | None = Field(default=None, max_length=MAX_LANDMARKS)
    min_shift: Annotated[float, Field(ge=0, le=MAX_SHIFT)] = 1e-3
    regularization: Annotated[float, Field(ge=0, le=MAX_REGULARIZATION)] = 0.0


class ReproduceRequest(Message):
    """Reproduce a skill on one robot; optionally execute it there.

    Attributes
    ----------
    skill : str
    revision : int, optional
        Default the latest.
    robot : str
    start : (float, float, float), optional
        Default the robot's current end-effector position.
    start_orientation : Quaternion, optional
        The tool's orientation at the start (``world_R_tool``, scalar-last
        ``(x, y, z, w)``), for a skill with orientation; default the skill's
        mean orientation there. Outside the demonstrated spread it is refused
        or clamped as ``outside`` says. A position-only skill refuses it.
    correspondence : {"demos", "polar"}, optional
        How the start relates to the skill (:func:`tlgc.reproduce`): the
        extension's weights among the demonstrations, or the paper's polar
        coordinates in the first section. Default: the skill's
        (:func:`tlgc.correspondence.default_correspondence`: ``"demos"``, or
        ``"polar"`` for a skill of the ``reference`` profile); the reply says
        which ran.
    strategy : {"fixed", "adaptive", "convergent", "divergent"}
    eta_f, gamma : float, optional
        For ``strategy="adaptive"``: the final ratio in [0, 1] and its decay
        constant in [0, MAX_GAMMA], [1/m].
    outside : {"raise", "clamp"}, optional
        A start outside the first cross-section: an error, or moved onto its
        boundary; default ``raise`` with ``start``, ``clamp`` without.
    avoid_obstacles : bool
        Keep ``clearance`` from the obstacles perception reports.
    avoidance : {"ratio", "deform"}
    clearance : float
        [m].
    generalize : Generalization, optional
        Generalize to the perceived landmarks when one has moved.
    apply_corrections : bool
        Apply the correction pairs the learner keeps with the revision.
    max_deviation : float
        Largest distance of the smoothed path the robot executes from the
        reproduction, [m].
    execute : bool
        Send the trajectory (after a jerk-limited approach to its start, if
        needed) to the robot's driver and wait for the outcome.
    compliance : Compliance, optional
    hand : ForceBump, optional
    refine : bool
        Send the executed path to the learner as a correction of this
        reproduction (with ``execute``).
    deadline_ns : int, optional
        With ``execute``: the latest time a motion may start, wall clock [ns]
        since the Unix epoch; set by the client from its timeout
        (:func:`schemas.robot.deadline_after`) and passed on to the driver with
        the approach and the skill, which refuses a goal past it.
    """

    schema_version: Literal[1] = 1
    skill: SkillName
    revision: Annotated[int, Field(ge=1)] | None = None
    robot: RobotName
    start: Point3 | None = None
    start_orientation: Quaternion | None = None
    correspondence: Correspondence | None = None
    strategy: Strategy = "fixed"
    eta_f: Annotated[float, Field(ge=0, le=1)] | None = None
    gamma: Annotated[float, Field(ge=0, le=MAX_GAMMA)] | None = None
    outside: Outside | None = None
    avoid_obstacles: bool = True
    avoidance: Avoidance = "ratio"
    clearance: NonNegative = 0.01
    generalize: Generalization | None = None
    apply_corrections: bool = True
    max_deviation: Annotated[float, Field(gt=0, le=0.05)] = 0.0025
    execute: bool = False
    compliance: Compliance | None = None
    hand: ForceBump | None = None
    refine: bool = False
    deadline_ns: DeadlineNs | None = None


class ReproduceReply(Message):
    """A reproduction, as a Cartesian path and as a timed joint trajectory.

    Attributes
    ----------
    skill : str
    revision : int
    robot : str
    start : (float, float, float)
        The first point of the reproduction, [m].
    correspondence : {"demos", "polar"}
        The correspondence that ran.
    cartesian_path : Array, float (K, 3), [m]
        The reproduction (generalized, avoiding obstacles, corrected).
    orientations : Array, float (K, 4), optional
        The tool's orientation at each point of ``cartesian_path``
        (``world_R_tool``, unit quaternions scalar-last ``(x, y, z, w)``);
        present when the skill has orientation.
    path_times : Array, float (K,), [s]
        When ``trajectory`` passes each point of ``cartesian_path``.
    trajectory : JointTrajectory
        Jerk-limited, from rest to rest, sampled at the driver's period.
    approach : JointTrajectory, optional
        From the robot's state to the start of ``trajectory``, when they differ.
    duration : float
        [s].
    time_optimal_duration : float
        toppra's duration of the same path under the velocity and acceleration
        limits only, [s].
    smoothing_deviation : float
        Largest distance of the executed (smoothed) path from the reproduction,
        [m].
    moved_landmarks : list of str
        The landmarks that had moved (empty: not generalized).
    landmark_error : float, optional
        Largest distance of a moved landmark from the nearest point of the
        reproduction's directrix, [m].
    obstacles : list of str
        Ids of the obstacles avoided.
    min_clearance : float, optional
        Smallest distance of the path from an obstacle's surface, [m].
    n_corrections : int
        Correction pairs applied.
    reproduce_ms, ik_ms, timing_ms : float
        Time spent in tlgc, in inverse kinematics, in time parameterization.
    approach_result, result : ExecuteResult, optional
        The outcomes, with ``execute``.
    path_rms_error, path_max_error : float, optional
        Distance of the executed end-effector path from ``cartesian_path``, [m].
    """

    schema_version: Literal[1] = 1
    skill: SkillName
    revision: Annotated[int, Field(ge=1)]
    robot: RobotName
    start: Point3
    correspondence: Correspondence = "demos"
    cartesian_path: Points
    orientations: Quaternions | None = None
    path_times: Times
    trajectory: JointTrajectory
    approach: JointTrajectory | None = None
    duration: NonNegative
    time_optimal_duration: NonNegative
    smoothing_deviation: NonNegative = 0.0
    moved_landmarks: list[str] = Field(default_factory=list, max_length=MAX_LANDMARKS)
    landmark_error: NonNegative | None = None
    obstacles: list[str] = Field(default_factory=list, max_length=MAX_OBSTACLES)
    min_clearance: float | None = None
    n_corrections: Annotated[int, Field(ge=0)] = 0
    reproduce_ms: NonNegative = 0.0
    ik_ms: NonNegative = 0.0
    timing_ms: NonNegative = 0.0
    approach_result: ExecuteResult | None = None
    result: ExecuteResult | None = None
    path_rms_error: NonNegative | None = None
    path_max_error: NonNegative | None = None

    @model_validator(mode="after")
    def _check_lengths(self) -> ReproduceReply:
        if self.cartesian_path.shape[0] != self.path_times.shape[0]:
            raise ValueError(
                f"cartesian_path has {self.cartesian_path.shape[0]} points but "
                f"path_times {self.path_times.shape[0]} times"
            )
        if (
            self.orientations is not None
            and self.orientations.shape[0] != self.cartesian_path.shape[0]
        ):
            raise ValueError(
                f"cartesian_path has {self.cartesian_path.shape[0]} points but "
                f"orientations {self.orientations.shape[0]} quaternions"
            )
        return self
