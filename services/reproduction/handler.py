"""The reproduction service's requests: a reproduce request in, its reply out.

No network: the model fetch and the driver's execution are callables that
:mod:`services.reproduction.main` binds to the learner's and the drivers' keys,
and tests to stand-ins.
"""

from __future__ import annotations

import hashlib
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Final

import numpy as np
import numpy.typing as npt

import tlgc
from schemas.refinement import RefineTarget
from schemas.reproduction import ReproduceReply, ReproduceRequest
from schemas.robot import ExecuteRequest, ExecuteResult, RobotState
from schemas.skills import ModelReply, ModelRequest, ModelUpdate
from schemas.world import LandmarkSet, ObstacleSet
from services.common import convert as _convert
from services.reproduction.planner import (
    Plan,
    Planner,
    ReproductionError,
    Scene,
    reply_of,
    scene_obstacles,
)
from sim_robot.path_smoothing import path_distances

log = logging.getLogger("tlgc.reproduction")

FloatArray = npt.NDArray[np.float64]

STATE_MAX_AGE_S: Final = 2.0  # a robot state older than this is stale

FetchModel = Callable[[ModelRequest], ModelReply]
"""Ask the learner for a revision of a skill (raises if it does not answer)."""

Execute = Callable[[str, ExecuteRequest, float], ExecuteResult]
"""Run a goal on a robot's driver: (robot, goal, timeout [s]) -> its result."""


@dataclass(frozen=True, eq=False)
class Skill:
    """One revision of a skill, decoded.

    Attributes
    ----------
    model : tlgc.GeneralizedCylinder
    corrections : list of tlgc.Correction
    revision : int
    sha256 : str
        SHA-256 of the model bytes, hex (what the cache keys it by).
    """

    model: tlgc.GeneralizedCylinder
    corrections: list[tlgc.Correction]
    revision: int
    sha256: str = ""


class SkillCache:
    """Decoded revisions, by content; safe across threads.

    A skill is kept under the SHA-256 of its model bytes and of its
    corrections, which a different skill cannot repeat (a skill deleted and
    learnt again restarts its revisions at 1, with other bytes). An index from
    (name, revision) to that key answers a request for a revision by number
    without asking the learner; :meth:`forget` drops a skill's index when the
    learner publishes that it changed, and a fetch that started before the
    change does not index what it got.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._skills: dict[str, Skill] = {}
        self._index: dict[tuple[str, int], str] = {}
        self._generation: dict[str, int] = {}

    def generation(self, name: str) -> int:
        """Return how often ``name`` was forgotten (read it before a fetch)."""
        with self._lock:
            return self._generation.get(name, 0)

    def get(self, name: str, revision: int) -> Skill | None:
        """Return the cached revision of a skill by number, or None."""
        with self._lock:
            key = self._index.get((name, revision))
            skill = None if key is None else self._skills.get(key)
        return None if skill is None else _as_revision(skill, revision)

    def add(
        self,
        name: str,
        key: str,
        revision: int,
        decode: Callable[[], Skill],
        generation: int,
    ) -> Skill:
        """Return the skill of content ``key`` as ``revision``, decoding it if new.

        It is indexed under (name, revision) unless ``name`` was forgotten
        since ``generation``.
        """
        with self._lock:
            skill = self._skills.get(key)
        if skill is None:
            skill = decode()
        with self._lock:
            skill = self._skills.setdefault(key, skill)
            if self._generation.get(name, 0) == generation:
                self._index[(name, revision)] = key
        return _as_revision(skill, revision)

    def forget(self, name: str) -> None:
        """Drop the revisions of ``name`` from the index (it changed)."""
        with self._lock:
            self._generation[name] = self._generation.get(name, 0) + 1
            for entry in [e for e in self._index if e[0] == name]:
                del self._index[entry]
            used = set(self._index.values())
            for key in [k for k in self._skills if k not in used]:
                del self._skills[key]


def _as_revision(skill: Skill, revision: int) -> Skill:
    """Return ``skill`` numbered ``revision`` (equal content, another number)."""
    if skill.revision == revision:
        return skill
    return replace(skill, revision=revision)


def content_key(reply: ModelReply) -> str:
    """Return the cache key of a model reply: SHA-256 of model and corrections."""
    digest = hashlib.sha256(reply.model)
    for pair in reply.corrections:
        digest.update(pair.model_dump_json().encode())
    return digest.hexdigest()


class Reproduction:
    """The service's handler: the perceived world, skills, robots and drivers.

    Parameters
    ----------
    planner : Planner
    fetch_model : callable
        ``ModelRequest -> ModelReply``.
    execute : callable
        ``(robot, ExecuteRequest, timeout [s]) -> ExecuteResult``.
    execute_timeout_s : float
        Longest wait for a driver's result beyond the motion's own duration, [s].
    clock : callable
        Monotonic time, [s].
    """

    def __init__(
        self,
        planner: Planner,
        fetch_model: FetchModel,
        execute: Execute,
        *,
        execute_timeout_s: float = 60.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.planner = planner
        self.fetch_model = fetch_model
        self.execute = execute
        self.execute_timeout_s = execute_timeout_s
        self.clock = clock
        self.skills = SkillCache()
        self._lock = threading.Lock()
        self._obstacles: ObstacleSet | None = None
        self._landmarks: LandmarkSet | None = None
        self._reference: dict[str, FloatArray] = {}
        self._states: dict[str, tuple[float, RobotState]] = {}

    # --- world ---------------------------------------------------------------

    def on_obstacles(self, msg: ObstacleSet) -> None:
        """Keep the latest obstacles."""
        with self._lock:
            self._obstacles = msg

    def on_landmarks(self, msg: LandmarkSet) -> None:
        """Keep the latest landmarks; the first set is the reference scene."""
        with self._lock:
            self._landmarks = msg
            if not self._reference:
                self._reference = {
                    lm.name: np.asarray(lm.position) for lm in msg.landmarks
                }

    def on_state(self, msg: RobotState) -> None:
        """Keep the latest state of each robot."""
        with self._lock:
            self._states[msg.robot] = (self.clock(), msg)

    def scene(self) -> Scene:
        """Return what perception reported last."""
        with self._lock:
            obstacles, landmarks = self._obstacles, self._landmarks
            reference = dict(self._reference)
        return Scene(
            obstacles=scene_obstacles(obstacles) if obstacles else [],
            landmarks={lm.name: np.asarray(lm.position) for lm in landmarks.landmarks}
            if landmarks
            else {},
            reference=reference,
        )

    def robot_state(self, robot: str) -> RobotState:
        """Return the latest state of ``robot``.

        Raises
        ------
        ReproductionError
            ``not_found`` if its driver has not published lately.
        """
        with self._lock:
            entry = self._states.get(robot)
        if entry is None or self.clock() - entry[0] > STATE_MAX_AGE_S:
            raise ReproductionError(
                "not_found",
                f"no state from robot {robot!r} in the last {STATE_MAX_AGE_S:g} s: "
                "is its driver running?",
            )
        return entry[1]

    # --- skills --------------------------------------------------------------

    def skill(self, name: str, revision: int | None) -> Skill:
        """Return a revision of a skill (the latest by default).

        One model request at most: none for a cached revision asked for by
        number, one for the latest (decoded only when its content is new).
        """
        if revision is not None:
            cached = self.skills.get(name, revision)
            if cached is not None:
                return cached
        generation = self.skills.generation(name)
        reply = self.fetch_model(ModelRequest(name=name, revision=revision))

        def decode() -> Skill:
            return Skill(
                model=tlgc.model_from_bytes(reply.model),
                corrections=[_convert.correction(p) for p in reply.corrections],
                revision=reply.info.revision,
                sha256=key,
            )

        key = content_key(reply)
        return self.skills.add(name, key, reply.info.revision, decode, generation)

    def on_update(self, msg: ModelUpdate) -> None:
        """Forget what is cached of a skill the learner changed or deleted."""
        self.skills.forget(msg.name)

    # --- the request ---------------------------------------------------------

    def reproduce(self, req: ReproduceRequest) -> ReproduceReply:
        """Plan ``req``, and execute it when asked (see the package docstring)."""
        robot = self.planner.robot(req.robot)
        state = self.robot_state(req.robot)
        skill = self.skill(req.skill, req.revision)
        plan = self.planner.plan(
            skill.model,
            req,
            state.positions,
            scene=self.scene(),
            corrections=skill.corrections,
        )
        reply = reply_of(robot, req, skill.revision, plan)
        log.info(
            "%s r%d on %s: %d points, %.2f s (%.2fx toppra), moved %s, obstacles %s; "
            "%.1f + %.1f + %.1f ms",
            req.skill,
            skill.revision,
            req.robot,
            plan.path.shape[0],
            plan.trajectory.duration,
            plan.trajectory.duration / max(plan.trajectory.time_optimal_duration, 1e-9),
            plan.moved_landmarks,
            plan.obstacles,
            plan.reproduce_ms,
            plan.ik_ms,
            plan.timing_ms,
        )
        if not req.execute:
            return reply
        return self._execute(req, reply, plan)

    def _execute(
        self, req: ReproduceRequest, reply: ReproduceReply, plan: Plan
    ) -> ReproduceReply:
        approach_result = None
        if reply.approach is not None:
            approach_result = self._send(
                req.robot,
                ExecuteRequest(
                    trajectory=reply.approach,
                    goal_id="approach",
                    deadline_ns=req.deadline_ns,
                ),
            )
            if approach_result.code != "success":
                return reply.model_copy(update={"approach_result": approach_result})
        refine = None
        if req.refine:
            # A skill with orientation gets its correction as poses: the
            # driver turns these by what the teacher's hand turned.
            refine = RefineTarget(
                skill=req.skill,
                base_revision=reply.revision,
                original=reply.cartesian_path,
                original_orientations=reply.orientations,
                path_times=reply.path_times,
            )
        result = self._send(
            req.robot,
            ExecuteRequest(
                trajectory=reply.trajectory,
                goal_id=req.skill,
                compliance=req.compliance,
                hand=req.hand,
                refine=refine,
                deadline_ns=req.deadline_ns,
            ),
        )
        update: dict[str, object] = {
            "approach_result": approach_result,
            "result": result,
        }
        if result.executed_path is not None and result.executed_path.shape[0]:
            dist = path_distances(plan.path, result.executed_path.to_numpy())
            update["path_rms_error"] = float(np.sqrt(np.mean(dist**2)))
            update["path_max_error"] = float(dist.max())
        return reply.model_copy(update=update)

    def _send(self, robot: str, goal: ExecuteRequest) -> ExecuteResult:
        """Run ``goal``, waiting as long as the driver's time scale makes it last."""
        state = self.robot_state(robot)
        duration = goal.trajectory.duration + goal.goal_time
        timeout = self.execute_timeout_s + 3.0 * duration / max(
            min(state.time_scale, 1.0), 1e-3
        )
        return self.execute(robot, goal, timeout)
