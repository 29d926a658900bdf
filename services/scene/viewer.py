"""What a viewer has seen so far, and the Foxglove messages each new message adds."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import numpy.typing as npt
from foxglove import messages as fg

import tlgc
from schemas.base import Message
from schemas.reproduction import ReproduceReply
from schemas.robot import ExecuteResult, RobotState
from schemas.skills import ModelReply, ModelUpdate
from schemas.world import LandmarkSet, ObstacleSet
from services.scene.foxglove import (
    EXECUTED_AXES_ALPHA,
    LANDMARKS_TOPIC,
    OBSTACLES_TOPIC,
    REPRODUCTION_COLOR,
    SKILLS_TOPIC,
    TF_TOPIC,
    VizMessage,
    _stamp,
    end_effector_frame,
    joint_states_from_robot,
    landmark_frames,
    line_strip,
    obstacles_update,
    pose_arrows,
    robot_topic,
    skill_entity,
)

log = logging.getLogger("tlgc.viz")


FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class _Path:
    """A reproduced or executed path, with the tool's orientations if known."""

    points: FloatArray  # (n, 3) [m]
    orientations: FloatArray | None = None  # (n, 4) world_R_tool, (x, y, z, w)
    executed: bool = False  # drawn from the robot's states, not a reproduction

    def arrows(self) -> list[fg.ArrowPrimitive]:
        if self.orientations is None:
            return []
        alpha = EXECUTED_AXES_ALPHA if self.executed else 1.0
        return pose_arrows(self.points, self.orientations, alpha=alpha)


@dataclass
class _Skill:
    model: tlgc.GeneralizedCylinder
    frame_id: str = "world"
    reproductions: list[_Path] = field(default_factory=list)


@dataclass
class _Robot:
    goal_id: str | None = None  # the goal being executed, None when not executing
    path: list[tuple[float, float, float]] = field(default_factory=list)
    turns: list[tuple[float, float, float, float]] = field(default_factory=list)
    executed: list[_Path] = field(default_factory=list)


class Visualizer:
    """Turns the system's messages into Foxglove messages, keeping what it needs.

    Parameters
    ----------
    max_paths : int
        Reproductions of a skill, and executed paths of a robot, kept on screen
        (the latest ones).

    Notes
    -----
    The learner publishes a :class:`~schemas.skills.ModelUpdate` but not the
    model, and reproductions and executions travel as queries (which no
    subscriber sees): whoever feeds the visualizer fetches the
    :class:`ModelReply` (the recorder records it too), and the path a robot
    executes is drawn from its published :class:`~schemas.robot.RobotState`
    (the end effector's position and orientation while ``mode`` is
    ``executing``). A
    :class:`~schemas.robot.ReproduceReply` or
    :class:`~schemas.robot.ExecuteResult` that someone publishes is drawn too.
    """

    def __init__(self, max_paths: int = 10) -> None:
        self.max_paths = max_paths
        self._skills: dict[str, _Skill] = {}
        self._robots: dict[str, _Robot] = {}

    def wants(self, schema_name: str) -> bool:
        """Tell whether a message of this schema may change the picture."""
        return schema_name in _WANTED

    def on_message(self, key: str, msg: Message, log_time: int) -> list[VizMessage]:
        """Return the Foxglove messages that ``msg`` (received on ``key``) causes.

        Parameters
        ----------
        key : str
            The zenoh key it came on.
        msg : Message
        log_time : int
            [ns] since the Unix epoch.

        Returns
        -------
        list of VizMessage
            Possibly empty.
        """
        if isinstance(msg, RobotState):
            return self._on_robot_state(msg, log_time)
        if isinstance(msg, ObstacleSet):
            return [VizMessage.of(OBSTACLES_TOPIC, obstacles_update(msg), log_time)]
        if isinstance(msg, LandmarkSet):
            tf, poses = landmark_frames(msg)
            return [
                VizMessage.of(TF_TOPIC, tf, log_time),
                VizMessage.of(LANDMARKS_TOPIC, poses, log_time),
            ]
        if isinstance(msg, ModelReply):
            return self._on_model(msg, log_time)
        if isinstance(msg, ModelUpdate) and msg.event == "deleted":
            self._skills.pop(msg.name, None)
            update = fg.SceneUpdate(
                deletions=[
                    fg.SceneEntityDeletion(
                        timestamp=_stamp(msg.stamp_ns),
                        type=fg.SceneEntityDeletionType.MatchingId,
                        id=f"skill/{msg.name}",
                    )
                ]
            )
            return [VizMessage.of(SKILLS_TOPIC, update, log_time)]
        if isinstance(msg, ReproduceReply):
            skill = self._skills.get(msg.skill)
            if skill is None:
                return []
            turns = msg.orientations
            path = _Path(
                msg.cartesian_path.to_numpy(),
                turns.to_numpy() if turns is not None else None,
            )
            skill.reproductions = [*skill.reproductions, path][-self.max_paths :]
            return [self._skill_update(msg.skill, skill, log_time)]
        if isinstance(msg, ExecuteResult) and msg.executed_path is not None:
            robot = self._robots.setdefault(msg.robot, _Robot())
            executed = _Path(msg.executed_path.to_numpy(), executed=True)
            return [self._add_executed(msg.robot, robot, executed, log_time)]
        return []

    def _on_robot_state(self, msg: RobotState, log_time: int) -> list[VizMessage]:
        out = [
            VizMessage.of(
                robot_topic(msg.robot, "joint_states"),
                joint_states_from_robot(msg),
                log_time,
            ),
            VizMessage.of(TF_TOPIC, end_effector_frame(msg), log_time),
        ]
        robot = self._robots.setdefault(msg.robot, _Robot())
        executing = msg.mode == "executing"
        if robot.goal_id is not None and (
            not executing or msg.goal_id != robot.goal_id
        ):
            if len(robot.path) >= 2:
                path = _Path(
                    np.asarray(robot.path, dtype=np.float64),
                    np.asarray(robot.turns, dtype=np.float64),
                    executed=True,
                )
                out.append(self._add_executed(msg.robot, robot, path, log_time))
                # the reproduction service names a goal after its skill
                skill = self._skills.get(robot.goal_id)
                if skill is not None:
                    skill.reproductions = [*skill.reproductions, path][
                        -self.max_paths :
                    ]
                    out.append(self._skill_update(robot.goal_id, skill, log_time))
            robot.goal_id, robot.path, robot.turns = None, [], []
        if executing:
            robot.goal_id = msg.goal_id
            robot.path.append(msg.ee_position)
            robot.turns.append(msg.ee_orientation.xyzw)
        return out

    def _add_executed(
        self, name: str, robot: _Robot, path: _Path, log_time: int
    ) -> VizMessage:
        robot.executed = [*robot.executed, path][-self.max_paths :]
        entity = fg.SceneEntity(
            timestamp=_stamp(log_time),
            frame_id="world",
            id=f"executed/{name}",
            frame_locked=True,
            lines=[
                line_strip(p.points, REPRODUCTION_COLOR, 0.004) for p in robot.executed
            ],
            arrows=[a for p in robot.executed for a in p.arrows()],
        )
        update = fg.SceneUpdate(entities=[entity])
        return VizMessage.of(robot_topic(name, "executed"), update, log_time)

    def _on_model(self, reply: ModelReply, log_time: int) -> list[VizMessage]:
        try:
            model = tlgc.model_from_bytes(reply.model)
        except tlgc.TLGCError as exc:
            log.warning("cannot draw %s: %s", reply.info.name, exc)
            return []
        old = self._skills.get(reply.info.name)
        skill = _Skill(model)
        if old is not None:
            skill.reproductions = old.reproductions
        self._skills[reply.info.name] = skill
        return [self._skill_update(reply.info.name, skill, log_time)]

    def _skill_update(self, name: str, skill: _Skill, log_time: int) -> VizMessage:
        entity = skill_entity(
            name,
            skill.model,
            reproductions=[p.points for p in skill.reproductions],
            arrows=[a for p in skill.reproductions for a in p.arrows()],
            frame_id=skill.frame_id,
            stamp_ns=log_time,
        )
        return VizMessage.of(SKILLS_TOPIC, fg.SceneUpdate(entities=[entity]), log_time)


_WANTED: Final = frozenset(
    m.schema_name()
    for m in (
        ObstacleSet,
        LandmarkSet,
        ModelReply,
        ModelUpdate,
        RobotState,
        ReproduceReply,
        ExecuteResult,
    )
)
