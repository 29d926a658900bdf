"""The robot and reproduction messages: round trips, constraints, keys."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from schemas import topics
from schemas.base import Array, Message, from_json, from_wire, to_json, to_wire
from schemas.orientation import Quaternion
from schemas.refinement import RefineTarget
from schemas.registry import MESSAGES, routes_for_key
from schemas.reproduction import Generalization, ReproduceReply, ReproduceRequest
from schemas.result_codes import ERROR_CODES, RESULT_CODES
from schemas.robot import (
    CancelReply,
    CancelRequest,
    Compliance,
    ExecuteRequest,
    ExecuteResult,
    ForceBump,
    JointTrajectory,
    RobotState,
    TeachRequest,
    TeachResult,
    Tracking,
)
from schemas.world import Landmark

POINTS = np.linspace((0.4, -0.1, 0.2), (0.6, 0.1, 0.3), 12)
TIMES = np.linspace(0.0, 1.1, 12)
TRAJ = JointTrajectory.from_arrays(
    ["j0", "j1"],
    np.linspace(0.0, 1.0, 5),
    np.zeros((5, 2)),
    np.ones((5, 2)),
    np.full((5, 2), 0.5),
)
RESULT = ExecuteResult(
    code="success",
    goal_id="g1",
    robot="sawyer",
    duration=1.2,
    wall_time=0.1,
    tracking=Tracking(joint_max_error=1e-4, ee_rms_error=2e-4, ee_max_error=5e-4),
    executed_times=Array.from_numpy(TIMES),
    executed_path=Array.from_numpy(POINTS),
    final_positions=[0.1, 0.2],
    corrected=Array.from_numpy(POINTS + 0.01),
    refined_revision=3,
)

ROBOT_EXAMPLES: dict[type[Message], Message] = {
    ExecuteRequest: ExecuteRequest(
        trajectory=TRAJ,
        goal_id="g1",
        compliance=Compliance(stiffness=400.0),
        hand=ForceBump(peak=10.0, direction=(0.0, 0.0, 1.0), center=0.5, width=0.1),
        refine=RefineTarget(
            skill="reach",
            base_revision=2,
            original=Array.from_numpy(POINTS),
            path_times=Array.from_numpy(TIMES),
        ),
    ),
    ExecuteResult: RESULT,
    CancelRequest: CancelRequest(goal_id="g1"),
    CancelReply: CancelReply(canceled=True, goal_id="g1", message="stopping"),
    RobotState: RobotState(
        robot="jaco",
        stamp_ns=1,
        sim_time=0.01,
        joint_names=["j0", "j1"],
        positions=[0.0, 1.0],
        velocities=[0.0, 0.0],
        effort=[0.5, -2.25],
        ee_position=(0.5, 0.0, 0.3),
        ee_orientation=Quaternion(x=0.0, y=0.6, z=0.0, w=0.8),
        mode="executing",
        goal_id="g1",
        progress=0.5,
    ),
    TeachRequest: TeachRequest(
        skill="reach", guide=Array.from_numpy(POINTS), duration=2.0, replace_index=1
    ),
    TeachResult: TeachResult(
        code="success", robot="sawyer", demo=Array.from_numpy(POINTS)
    ),
    ReproduceRequest: ReproduceRequest(
        skill="reach",
        robot="jaco",
        start=(0.5, 0.0, 0.3),
        start_orientation=Quaternion(x=1.0, y=0.0, z=0.0, w=0.0),
        generalize=Generalization(
            source=[Landmark(name="box", position=(0.6, 0.1, 0.2))]
        ),
        execute=True,
        compliance=Compliance(),
        refine=True,
    ),
    ReproduceReply: ReproduceReply(
        skill="reach",
        revision=2,
        robot="jaco",
        start=(0.4, -0.1, 0.2),
        cartesian_path=Array.from_numpy(POINTS),
        orientations=Array.from_numpy(np.tile((0.0, 0.0, 0.0, 1.0), (12, 1))),
        path_times=Array.from_numpy(TIMES),
        trajectory=TRAJ,
        duration=1.0,
        time_optimal_duration=0.8,
        moved_landmarks=["box"],
        obstacles=["ball"],
        min_clearance=0.02,
        result=RESULT,
    ),
}


def test_every_robot_message_is_registered_and_has_an_example() -> None:
    assert set(ROBOT_EXAMPLES) == {
        m
        for m in MESSAGES.values()
        if m.__module__ in ("schemas.robot", "schemas.reproduction")
    }


@pytest.mark.parametrize("cls", list(ROBOT_EXAMPLES), ids=lambda c: c.__name__)
def test_robot_messages_round_trip(cls: type[Message]) -> None:
    msg = ROBOT_EXAMPLES[cls]
    assert from_wire(cls, to_wire(msg)) == msg
    assert from_json(cls, to_json(msg)) == msg


def test_trajectory_shapes_must_agree_with_the_joints() -> None:
    with pytest.raises(ValidationError, match=r"positions must have shape \(5, 3\)"):
        JointTrajectory.from_arrays(
            ["a", "b", "c"],
            np.arange(5.0),
            np.zeros((5, 2)),
            np.zeros((5, 2)),
            np.zeros((5, 2)),
        )
    assert TRAJ.n_samples == 5
    assert TRAJ.duration == pytest.approx(1.0)


def test_constraints_of_the_scripted_hand_and_the_refinement() -> None:
    with pytest.raises(ValidationError, match="non-zero"):
        ForceBump(peak=1.0, direction=(0.0, 0.0, 0.0), center=0.0, width=1.0)
    with pytest.raises(ValidationError, match="less than or equal to 200"):
        ForceBump(peak=500.0, direction=(1.0, 0.0, 0.0), center=0.0, width=1.0)
    with pytest.raises(ValidationError, match="12 points but path_times 3"):
        RefineTarget(
            skill="s",
            original=Array.from_numpy(POINTS),
            path_times=Array.from_numpy(TIMES[:3]),
        )
    with pytest.raises(ValidationError):
        ReproduceRequest(skill="s", robot="a/b")
    with pytest.raises(ValidationError):
        ExecuteResult(code="exploded", robot="sawyer")  # type: ignore[arg-type]


def test_robot_keys_and_routes() -> None:
    assert topics.robot_state_key("jaco") == "tlgc/v1/robots/jaco/state"
    assert topics.robot_execute_key("sawyer") == "tlgc/v1/robots/sawyer/execute"
    with pytest.raises(ValueError, match="robot"):
        topics.robot_cancel_key("a*")
    (route,) = routes_for_key(topics.robot_teach_key("sawyer"))
    assert (route.message, route.reply) == (TeachRequest, TeachResult)
    (route,) = routes_for_key(topics.REPRODUCE)
    assert route.reply is ReproduceReply
    assert routes_for_key(topics.robot_state_key("jaco"))[0].message is RobotState


# control_msgs/action/FollowJointTrajectory's result codes.
ROS_FOLLOW_JOINT_TRAJECTORY = {
    "SUCCESSFUL": 0,
    "INVALID_GOAL": -1,
    "INVALID_JOINTS": -2,
    "OLD_HEADER_TIMESTAMP": -3,
    "PATH_TOLERANCE_VIOLATED": -4,
    "GOAL_TOLERANCE_VIOLATED": -5,
}


def test_every_result_code_has_ros_number() -> None:
    assert set(ERROR_CODES) == set(RESULT_CODES)
    ros = ROS_FOLLOW_JOINT_TRAJECTORY
    for name in RESULT_CODES:
        if name in ("canceled", "aborted"):
            continue
        ros_name = "SUCCESSFUL" if name == "success" else name.upper()
        assert ERROR_CODES[name] == ros[ros_name], name
    # canceled: ROS's status says it, the code stays SUCCESSFUL; aborted has
    # none, so a number outside ROS's range (a failure, negative).
    assert ERROR_CODES["canceled"] == 0
    assert ERROR_CODES["aborted"] < 0
    assert ERROR_CODES["aborted"] not in ros.values()


@pytest.mark.parametrize("code", RESULT_CODES)
def test_a_result_carries_the_number_of_its_code(code: str) -> None:
    result = ExecuteResult(code=code, robot="sawyer")  # type: ignore[arg-type]
    assert result.error_code == ERROR_CODES[code]
    for back in (
        from_wire(ExecuteResult, to_wire(result)),
        from_json(ExecuteResult, to_json(result)),
    ):
        assert back.error_code == ERROR_CODES[code]
    assert ExecuteResult.model_validate_json(result.model_dump_json()) == result
    if code in ("success", "invalid_goal", "canceled", "aborted"):
        teach = TeachResult(code=code, robot="sawyer")  # type: ignore[arg-type]
        assert teach.error_code == ERROR_CODES[code]


def test_an_error_code_that_disagrees_with_its_name_is_refused() -> None:
    with pytest.raises(ValidationError, match="error_code -4 disagrees with code"):
        ExecuteResult(code="success", error_code=-4, robot="sawyer")
    with pytest.raises(ValidationError, match="disagrees"):
        TeachResult(code="aborted", error_code=0, robot="sawyer")
    # Given and agreeing, it is taken; absent (a result written before it), filled.
    ok = ExecuteResult(code="invalid_joints", error_code=-2, robot="sawyer")
    assert ok.error_code == -2
    old = RESULT.model_dump(mode="json", exclude={"error_code"})
    assert "error_code" not in old
    assert ExecuteResult.model_validate(old).error_code == 0


def test_effort_is_optional_and_one_per_joint() -> None:
    state = ROBOT_EXAMPLES[RobotState]
    assert isinstance(state, RobotState)
    assert state.effort == [0.5, -2.25]
    bare = state.model_copy(update={"effort": None})
    assert from_json(RobotState, to_json(bare)).effort is None
    fields = state.model_dump(exclude={"effort"})
    with pytest.raises(ValidationError, match="effort needs 2 values"):
        RobotState(**fields, effort=[1.0])
