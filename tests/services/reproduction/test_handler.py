"""The reproduction handler without a network: model fetches, the cache, execution."""

from __future__ import annotations

import hashlib
from functools import cache

import numpy as np
import pytest

import sim_robot
import tlgc
from schemas.base import Array
from schemas.orientation import Quaternion
from schemas.reproduction import ReproduceRequest
from schemas.robot import ExecuteRequest, ExecuteResult, RobotState
from schemas.skills import (
    EncodeOptions,
    ModelReply,
    ModelRequest,
    ModelUpdate,
    SkillInfo,
)
from services.reproduction.handler import Reproduction, Skill, SkillCache
from services.reproduction.planner import Planner, ReproductionError
from sim_robot import workspace

ROBOT = "sawyer"


@cache
def planner() -> Planner:
    return Planner([ROBOT])


@cache
def model_bytes(shift: float) -> bytes:
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=5, n_points=120, rng=np.random.default_rng(5)
    )
    placed, _ = workspace.place_demos(np.stack(demos), "common")
    model = tlgc.encode(list(placed + shift), cross_section="circle")
    return tlgc.model_to_bytes(model)


class Learner:
    """Revisions 1 and 2 of skill "reach"; records the requests."""

    def __init__(self) -> None:
        self.requests: list[ModelRequest] = []
        self.relearnt = 0  # deletes and learns again: other models, same revisions

    def __call__(self, req: ModelRequest) -> ModelReply:
        self.requests.append(req)
        if req.name != "reach":
            raise LookupError(f"no skill {req.name!r}")
        revision = req.revision or 2
        blob = model_bytes(0.01 * (revision - 1) + 0.05 * self.relearnt)
        info = SkillInfo(
            name=req.name,
            revision=revision,
            kind="learned",
            created_ns=1,
            n_demos=5,
            n_points=120,
            options=EncodeOptions(cross_section="circle"),
            model_sha256=hashlib.sha256(blob).hexdigest(),
            model_size=len(blob),
        )
        return ModelReply(info=info, model=blob)


class Driver:
    """Executes every goal exactly on its path, or fails the ones it is told to."""

    def __init__(self, fail: str = "") -> None:
        self.goals: list[tuple[str, ExecuteRequest, float]] = []
        self.fail = fail
        self.robot = planner().robot(ROBOT)

    def __call__(
        self, robot: str, goal: ExecuteRequest, timeout: float
    ) -> ExecuteResult:
        self.goals.append((robot, goal, timeout))
        if goal.goal_id == self.fail:
            return ExecuteResult(code="aborted", goal_id=goal.goal_id, robot=robot)
        q = np.asarray(goal.trajectory.positions.to_numpy())
        path = np.array([sim_robot.ee_position(self.robot, qi) for qi in q[::20]])
        return ExecuteResult(
            code="success",
            goal_id=goal.goal_id,
            robot=robot,
            executed_path=Array.from_numpy(path),
        )


def state(robot: str = ROBOT) -> RobotState:
    q = list(workspace.READY[robot])
    return RobotState(
        robot=robot,
        stamp_ns=0,
        sim_time=0.0,
        joint_names=list(planner().robot(robot).joint_names),
        positions=q,
        velocities=[0.0] * len(q),
        ee_position=(0.0, 0.0, 0.0),
        ee_orientation=Quaternion.identity(),
    )


def handler(
    learner: Learner, driver: Driver | None = None, now: list[float] | None = None
) -> Reproduction:
    clock = now if now is not None else [0.0]
    service = Reproduction(
        planner(), learner, driver or Driver(), clock=lambda: clock[0]
    )
    service.on_state(state())
    return service


def test_one_model_request_per_reproduction_and_one_decode_per_revision() -> None:
    learner = Learner()
    service = handler(learner)
    req = ReproduceRequest(skill="reach", robot=ROBOT)
    first = service.reproduce(req)
    second = service.reproduce(req)
    assert [r.revision for r in learner.requests] == [None, None]
    assert first.revision == second.revision == 2
    assert service.skill("reach", None) is service.skill("reach", None)
    np.testing.assert_array_equal(
        first.cartesian_path.to_numpy(), second.cartesian_path.to_numpy()
    )
    # A revision asked for by number: fetched once, then from the cache.
    old = req.model_copy(update={"revision": 1})
    assert service.reproduce(old).revision == 1
    n = len(learner.requests)
    assert service.reproduce(old).revision == 1
    assert len(learner.requests) == n
    assert learner.requests[-1] == ModelRequest(name="reach", revision=1)


def test_the_cache_keeps_the_first_skill_of_a_content() -> None:
    cache_ = SkillCache()
    model = tlgc.model_from_bytes(model_bytes(0.0))
    a, b = Skill(model, [], 3, "k"), Skill(model, [], 3, "k")
    assert cache_.get("x", 3) is None
    assert cache_.add("x", "k", 3, lambda: a, 0) is a
    assert cache_.add("x", "k", 3, lambda: b, 0) is a
    assert cache_.get("x", 3) is a
    assert cache_.get("y", 3) is None
    # The same content under another revision number: not decoded again.
    again = cache_.add("x", "k", 4, lambda: b, 0)
    assert again.model is a.model
    assert again.revision == 4
    # A fetch that started before the skill changed is not indexed.
    generation = cache_.generation("x")
    cache_.forget("x")
    assert cache_.get("x", 3) is None
    cache_.add("x", "k", 3, lambda: a, generation)
    assert cache_.get("x", 3) is None


def test_a_skill_deleted_and_learnt_again_is_reproduced_from_its_new_model() -> None:
    learner = Learner()
    service = handler(learner)
    latest = ReproduceRequest(skill="reach", robot=ROBOT)
    by_number = latest.model_copy(update={"revision": 1})
    before = service.reproduce(latest).cartesian_path.to_numpy()
    before_1 = service.reproduce(by_number).cartesian_path.to_numpy()
    learner.relearnt += 1  # deleted, then learnt again: revisions 1 and 2 anew
    # The latest: the reply's content is new, whatever its revision number.
    after = service.reproduce(latest).cartesian_path.to_numpy()
    assert np.abs(after - before).max() > 0.04
    # By number: the learner's update makes the service ask again.
    for event in ("deleted", "learned"):
        service.on_update(
            ModelUpdate(name="reach", event=event, revision=1, stamp_ns=1)
        )
    n = len(learner.requests)
    after_1 = service.reproduce(by_number).cartesian_path.to_numpy()
    assert len(learner.requests) == n + 1
    assert np.abs(after_1 - before_1).max() > 0.04


def test_the_deadline_of_the_request_goes_with_both_goals() -> None:
    driver = Driver()
    service = handler(Learner(), driver)
    service.reproduce(
        ReproduceRequest(skill="reach", robot=ROBOT, execute=True, deadline_ns=12345)
    )
    assert [g.deadline_ns for _, g, _ in driver.goals] == [12345, 12345]


def test_a_missing_state_or_skill_is_refused() -> None:
    now = [0.0]
    service = handler(Learner(), now=now)
    with pytest.raises(ReproductionError, match="unknown robot 'jaco'") as info:
        service.reproduce(ReproduceRequest(skill="reach", robot="jaco"))
    assert info.value.code == "not_found"
    silent = Reproduction(planner(), Learner(), Driver())
    with pytest.raises(ReproductionError, match="no state from robot 'sawyer'"):
        silent.reproduce(ReproduceRequest(skill="reach", robot=ROBOT))
    with pytest.raises(LookupError, match="no skill 'nope'"):
        service.reproduce(ReproduceRequest(skill="nope", robot=ROBOT))
    now[0] = 10.0  # the driver's last state is stale now
    with pytest.raises(ReproductionError, match="is its driver running") as info:
        service.reproduce(ReproduceRequest(skill="reach", robot=ROBOT))
    assert info.value.code == "not_found"


def test_execution_runs_the_approach_then_the_skill_and_measures_the_path() -> None:
    driver = Driver()
    service = handler(Learner(), driver)
    reply = service.reproduce(
        ReproduceRequest(skill="reach", robot=ROBOT, execute=True, refine=True)
    )
    assert [g.goal_id for _, g, _ in driver.goals] == ["approach", "reach"]
    assert reply.approach_result is not None
    assert reply.approach_result.code == "success"
    assert reply.result is not None
    assert reply.result.code == "success"
    skill_goal = driver.goals[1][1]
    assert skill_goal.refine is not None
    assert skill_goal.refine.base_revision == 2
    assert driver.goals[1][2] > skill_goal.trajectory.duration
    # The stand-in driver follows the joint path exactly: the error is smoothing's.
    assert reply.path_max_error is not None
    assert reply.path_rms_error is not None
    assert reply.path_max_error <= reply.smoothing_deviation + 2e-3


def test_a_failed_approach_stops_before_the_skill() -> None:
    driver = Driver(fail="approach")
    service = handler(Learner(), driver)
    reply = service.reproduce(
        ReproduceRequest(skill="reach", robot=ROBOT, execute=True)
    )
    assert [g.goal_id for _, g, _ in driver.goals] == ["approach"]
    assert reply.approach_result is not None
    assert reply.approach_result.code == "aborted"
    assert reply.result is None
