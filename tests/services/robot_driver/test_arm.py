"""The robot driver's arm and handlers, without a network."""

from __future__ import annotations

import base64
import dataclasses
import json
import threading
import time
from typing import Any

import numpy as np
import pytest
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory
from scipy.spatial.transform import Rotation

import sim_robot
from schemas.base import Array, WireError, from_json
from schemas.refinement import RefineTarget
from schemas.robot import (
    CancelRequest,
    Compliance,
    ExecuteRequest,
    ForceBump,
    JointTrajectory,
    RobotState,
    TeachRequest,
)
from services.common.transport import Busy
from services.robot_driver.arm import Arm
from services.robot_driver.driver import Driver
from services.robot_driver.goals import GoalRejected, validate_trajectory
from services.robot_driver.main import DriverService
from services.robot_driver.results import (
    compliant_baseline,
    corrected_path,
    execute_result,
    teach_demo,
)
from services.scene.foxglove import end_effector_frame, joint_states_from_robot
from sim_robot import workspace
from sim_robot.dynamics import DEFAULT_DT
from sim_robot.limits import limits_of
from sim_robot.moves import point_to_point
from sim_robot.trajectory import TimedTrajectory, resample_trajectory


@pytest.fixture(scope="module", params=["sawyer", "jaco"])
def robot(request: pytest.FixtureRequest) -> sim_robot.Robot:
    return sim_robot.load_robot(request.param)


def message(robot: sim_robot.Robot, tr: TimedTrajectory) -> JointTrajectory:
    return JointTrajectory.from_arrays(
        robot.joint_names, tr.times, tr.positions, tr.velocities, tr.accelerations
    )


def move(robot: sim_robot.Robot, q0: np.ndarray, dq: float = 0.3) -> TimedTrajectory:
    """A jerk-limited rest-to-rest move of every joint by dq (ruckig)."""
    target = np.clip(q0 + dq, robot.q_min, robot.q_max)
    return point_to_point(q0, target, limits_of(robot), DEFAULT_DT)


def test_resampling_is_exact_on_a_quintic_and_passes_aligned_samples() -> None:
    coeffs = np.array([0.1, -0.4, 0.8, 0.3, -0.6, 0.2])  # a quintic in t

    def poly(t: np.ndarray, d: int) -> np.ndarray:
        return np.polyval(np.polyder(coeffs[::-1], d), t)[:, None]

    times = np.linspace(0.0, 1.0, 11)
    q, v, a = (poly(times, d) for d in range(3))
    rq, rv, ra = resample_trajectory(times, q, v, a, DEFAULT_DT)
    t = DEFAULT_DT * np.arange(1, rq.shape[0] + 1)
    np.testing.assert_allclose(rq, poly(t, 0), atol=1e-12)
    np.testing.assert_allclose(rv, poly(t, 1), atol=1e-10)
    np.testing.assert_allclose(ra, poly(t, 2), atol=1e-8)
    fine = DEFAULT_DT * np.arange(101)
    q, v, a = (poly(fine, d) for d in range(3))
    aligned = resample_trajectory(fine, q, v, a, DEFAULT_DT)
    np.testing.assert_array_equal(aligned[0], q[1:])


def test_idle_arm_holds_position_and_reports_its_state(robot: sim_robot.Robot) -> None:
    arm = Arm(robot)
    q0 = arm.q
    np.testing.assert_allclose(q0, workspace.READY[robot.name])
    assert arm.advance(1000) is None
    assert arm.sim_time == pytest.approx(1.0)
    np.testing.assert_allclose(arm.q, q0, atol=1e-6)
    state = arm.state_message(time_scale=1.0)
    assert state == from_json(RobotState, state.model_dump_json())
    assert (state.mode, state.goal_id, state.progress) == ("idle", "", 0.0)
    np.testing.assert_allclose(
        state.ee_position, sim_robot.ee_position(robot, arm.q), atol=1e-12
    )


def decoded(msg: Any) -> Any:
    """A Foxglove message as its readers see it: decoded from its protobuf schema."""
    schema = msg.get_schema()
    record = Schema(id=1, name=schema.name, encoding=schema.encoding, data=schema.data)
    return DecoderFactory().decoder_for("protobuf", record)(msg.encode())


def test_a_state_carries_the_end_effector_rotation_scalar_last(
    robot: sim_robot.Robot,
) -> None:
    arm = Arm(robot)
    arm.advance(10)
    state = arm.state_message(time_scale=1.0)
    rotation = arm.sim.ee_pose()[:3, :3]
    xyzw = np.array(state.ee_orientation.xyzw)
    assert xyzw[3] >= 0.0
    np.testing.assert_allclose(
        Rotation.from_quat(xyzw).as_matrix(), rotation, atol=1e-12
    )
    # Foxglove's frame of the end effector is the same rotation, field by field.
    (frame,) = decoded(end_effector_frame(state)).transforms
    r = frame.rotation
    np.testing.assert_array_equal((r.x, r.y, r.z, r.w), xyzw)


def test_a_state_carries_the_applied_torques(robot: sim_robot.Robot) -> None:
    arm = Arm(robot)
    arm.advance(500)
    state = arm.state_message(time_scale=1.0)
    assert state.effort is not None
    np.testing.assert_array_equal(state.effort, arm.sim.last_tau)
    # Holding still, the arm's actuators carry its weight: the torques are the
    # gravity torques of its pose (within the hold's small corrections).
    data = robot.model.createData()
    zero = np.zeros(robot.nv)
    gravity = sim_robot.inverse_dynamics(robot, data, arm.q, zero, zero)
    assert np.abs(gravity).max() > 1.0
    np.testing.assert_allclose(state.effort, gravity, atol=0.02 * np.abs(gravity).max())
    # Foxglove's JointStates show them beside positions and velocities.
    joints = decoded(joint_states_from_robot(state)).joints
    assert [j.name for j in joints] == list(robot.joint_names)
    np.testing.assert_allclose([j.effort for j in joints], state.effort)
    np.testing.assert_allclose([j.position for j in joints], state.positions)
    assert from_json(RobotState, state.model_dump_json()).effort == state.effort


def test_a_move_is_executed_within_its_tolerances(robot: sim_robot.Robot) -> None:
    arm = Arm(robot)
    tr = move(robot, arm.q)
    req = ExecuteRequest(trajectory=message(robot, tr), goal_id="m")
    outcome = arm.run_to_end(arm.prepare_execute(req))
    assert outcome.code == "success", outcome.message
    assert outcome.max_error < 2e-3
    np.testing.assert_allclose(arm.q, tr.positions[-1], atol=1e-3)
    result, corrected = execute_result(arm, outcome, req, wall_time=0.0)
    assert corrected is None
    assert result.tracking is not None
    assert result.tracking.ee_max_error < 1e-3
    assert result.executed_path is not None
    assert result.executed_path.shape[0] == outcome.q.shape[0]


def test_a_goal_spec_is_frozen_and_runs_the_same_twice(
    robot: sim_robot.Robot,
) -> None:
    arm = Arm(robot)
    q0 = arm.q
    req = ExecuteRequest(trajectory=message(robot, move(robot, q0)))
    spec = arm.prepare_execute(req)
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.goal_id = "other"  # type: ignore[misc]
    first = arm.run_to_end(spec)
    arm.sim.reset(q0)
    again = arm.run_to_end(spec)  # the progress lived in the run, not the spec
    assert (again.code, again.duration) == (first.code, first.duration)
    np.testing.assert_array_equal(again.q, first.q)


def bad_inputs(robot: sim_robot.Robot) -> dict[str, tuple[str, dict[str, np.ndarray]]]:
    """Name -> (expected code and message part, arrays to change)."""
    q0 = np.array(workspace.READY[robot.name])
    tr = move(robot, q0)
    t, q, v, a = tr.times, tr.positions, tr.velocities, tr.accelerations
    far = q.copy()
    far[:, 0] += 0.2
    nan = q.copy()
    nan[5, 2] = np.nan
    times = t.copy()
    times[10] = times[9]
    fast = v.copy()
    fast[20, 1] = 2.0 * robot.v_max[1]
    jumpy = a.copy()
    jumpy[20, 3] = 3.0 * robot.a_max[3]
    outside = q.copy()
    outside[30, 1] = robot.q_max[1] + 0.1
    spike = q.copy()  # 0.05 rad in 1 ms, declared at the move's velocity
    spike[40, 2] -= 0.05 * np.sign(spike[40, 2] - robot.q_home[2])
    names = robot.joint_names
    return {
        "nan": ("finite", {"q": nan}),
        "non-increasing times": ("strictly increasing", {"t": times}),
        "late start": ("times\\[0\\] must be 0", {"t": t + 0.5}),
        "velocity": (f"joint {names[1]} exceeds its velocity limit", {"v": fast}),
        "acceleration": (
            f"joint {names[3]} exceeds its acceleration limit",
            {"a": jumpy},
        ),
        "position": (f"joint {names[1]} leaves its position limits", {"q": outside}),
        "position step": (
            f"joint {names[2]} moves .* more than its velocity limit .* allows",
            {"q": spike},
        ),
        "start away": ("starts away from the current state", {"q": far}),
    }


@pytest.mark.parametrize(
    "case",
    [
        "nan",
        "non-increasing times",
        "late start",
        "velocity",
        "acceleration",
        "position",
        "position step",
        "start away",
    ],
)
def test_a_bad_trajectory_is_rejected_with_its_reason_and_nothing_moves(
    robot: sim_robot.Robot, case: str
) -> None:
    arm = Arm(robot)
    q0 = arm.q
    tr = move(robot, q0)
    arrays = {
        "t": tr.times,
        "q": tr.positions,
        "v": tr.velocities,
        "a": tr.accelerations,
    }
    pattern, changes = bad_inputs(robot)[case]
    arrays.update(changes)
    with pytest.raises(GoalRejected, match=pattern) as info:
        validate_trajectory(
            robot, arrays["t"], arrays["q"], arrays["v"], arrays["a"], q0, arm.v, 0.01
        )
    assert info.value.code == "invalid_goal"
    assert not arm.busy
    arm.advance(100)
    np.testing.assert_allclose(arm.q, q0, atol=1e-6)


def test_nan_does_not_even_decode_and_wrong_joints_are_invalid_joints(
    robot: sim_robot.Robot,
) -> None:
    arm = Arm(robot)
    tr = move(robot, arm.q)
    doc = ExecuteRequest(trajectory=message(robot, tr)).model_dump(mode="json")
    times = tr.times.copy()
    times[3] = np.nan
    doc["trajectory"]["times"]["data"] = base64.urlsafe_b64encode(
        times.tobytes()
    ).decode()
    with pytest.raises(WireError, match="NaN"):
        from_json(ExecuteRequest, json.dumps(doc))
    traj = message(robot, tr).model_copy(
        update={"joint_names": [f"j{i}" for i in range(robot.nq)]}
    )
    with pytest.raises(GoalRejected, match=r"must be the .* joints") as info:
        arm.prepare_execute(ExecuteRequest(trajectory=traj))
    assert info.value.code == "invalid_joints"


def test_joints_may_come_in_another_order(robot: sim_robot.Robot) -> None:
    arm = Arm(robot)
    tr = move(robot, arm.q)
    order = list(range(robot.nq))[::-1]
    traj = JointTrajectory.from_arrays(
        [robot.joint_names[i] for i in order],
        tr.times,
        tr.positions[:, order],
        tr.velocities[:, order],
        tr.accelerations[:, order],
    )
    outcome = arm.run_to_end(arm.prepare_execute(ExecuteRequest(trajectory=traj)))
    assert outcome.code == "success"
    np.testing.assert_allclose(arm.q, tr.positions[-1], atol=1e-3)


def test_cancel_brings_the_arm_to_a_jerk_limited_stop(robot: sim_robot.Robot) -> None:
    arm = Arm(robot)
    tr = move(robot, arm.q, dq=0.6)
    arm.start(arm.prepare_execute(ExecuteRequest(trajectory=message(robot, tr))))
    half = tr.positions.shape[0] // 4  # still accelerating: the stop ends short
    assert arm.advance(half) is None
    assert arm.state_message(1.0).mode == "executing"
    assert arm.cancel()
    outcome = None
    while outcome is None:
        outcome = arm.advance(10)
    assert outcome.code == "canceled"
    assert np.abs(arm.v).max() < 0.02
    # The stop's reference: velocity and acceleration within limits, jerk within
    # its limit (finite differences of the 1 ms samples), ending at rest.
    ref = outcome.q_ref[half:]
    v = np.diff(ref, axis=0) / DEFAULT_DT
    a = np.diff(v, axis=0) / DEFAULT_DT
    j = np.diff(a, axis=0) / DEFAULT_DT
    assert (np.abs(v) <= robot.v_max * 1.01).all()
    assert (np.abs(a) <= robot.a_max * 1.05).all()
    assert (np.abs(j) <= robot.j_max * 1.1).all()
    # It stopped before the end of the move.
    assert np.abs(arm.q - tr.positions[-1]).max() > 0.05


def test_tolerance_violations_stop_the_arm_with_their_code(
    robot: sim_robot.Robot,
) -> None:
    arm = Arm(robot)
    tr = move(robot, arm.q)
    tight = ExecuteRequest(trajectory=message(robot, tr), path_tolerance=1e-9)
    outcome = arm.run_to_end(arm.prepare_execute(tight))
    assert outcome.code == "path_tolerance_violated"
    assert "off its reference" in outcome.message
    result, _ = execute_result(arm, outcome, tight, wall_time=0.0)
    assert (result.code, result.error_code) == ("path_tolerance_violated", -4)
    back = move(robot, arm.q, dq=0.05)
    goal = ExecuteRequest(
        trajectory=message(robot, back), goal_tolerance=1e-12, goal_time=0.01
    )
    outcome = arm.run_to_end(arm.prepare_execute(goal))
    assert outcome.code == "goal_tolerance_violated"
    assert "from its goal" in outcome.message
    result, _ = execute_result(arm, outcome, goal, wall_time=0.0)
    assert result.error_code == -5


def test_a_compliant_push_is_recorded_as_a_correction_without_the_lag(
    robot: sim_robot.Robot,
) -> None:
    arm = Arm(robot)
    tr = move(robot, arm.q, dq=0.3)
    x_ref = np.array([sim_robot.ee_position(robot, q) for q in tr.positions])
    k, peak = 400.0, 12.0
    req = ExecuteRequest(
        trajectory=message(robot, tr),
        compliance=Compliance(stiffness=k),
        hand=ForceBump(
            peak=peak, direction=(0.0, 0.0, 1.0), center=tr.duration / 2, width=0.2
        ),
        refine=RefineTarget(
            skill="s",
            original=Array.from_numpy(x_ref),
            path_times=Array.from_numpy(tr.times),
        ),
    )
    outcome = arm.run_to_end(arm.prepare_execute(req))
    assert outcome.code == "success"
    result, corrected = execute_result(arm, outcome, req, wall_time=0.0)
    assert corrected is not None
    assert result.corrected is not None
    push = corrected - x_ref
    # Up at the pulse, about peak / k; nothing where the hand does not push.
    mid = np.argmin(np.abs(tr.times - tr.duration / 2))
    assert 0.5 * peak / k < push[mid, 2] < 2.0 * peak / k
    assert np.linalg.norm(push[0]) < 1e-3
    peak_time = tr.times[int(np.argmax(push[:, 2]))]
    assert abs(peak_time - tr.duration / 2) < 0.25 * tr.duration
    # The raw recording also holds the compliant controller's lag.
    raw = corrected_path(outcome, arm.ee_path(outcome.q), req.refine)  # type: ignore[arg-type]
    baseline = compliant_baseline(arm, outcome)
    assert baseline.shape == (outcome.q.shape[0], 3)
    assert np.linalg.norm(raw - x_ref, axis=1).max() >= np.abs(push[:, 2]).max() * 0.5


def test_teach_records_a_demonstration_along_the_guide(robot: sim_robot.Robot) -> None:
    arm = Arm(robot)
    x0 = sim_robot.ee_position(robot, arm.q)
    s = np.linspace(0.0, 1.0, 60)[:, None]
    smooth = 10 * s**3 - 15 * s**4 + 6 * s**5
    guide = x0 + np.array([0.0, 0.08, 0.0]) + smooth * np.array([0.0, -0.15, 0.05])
    req = TeachRequest(skill="s", guide=Array.from_numpy(guide), duration=2.0)
    goal = arm.prepare_teach(req)
    assert goal.compliant_from > 0  # an approach to the guide's start comes first
    outcome = arm.run_to_end(goal)
    assert outcome.code == "success"
    demo = teach_demo(outcome, req, goal.compliant_from)
    assert demo.shape == guide.shape
    err = np.linalg.norm(demo - guide, axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.01
    assert np.abs(arm.v).max() < 0.05


def test_an_unreachable_guide_is_refused(robot: sim_robot.Robot) -> None:
    arm = Arm(robot)
    guide = np.array([[2.0, 0.0, 0.3], [2.1, 0.0, 0.3]])
    with pytest.raises(GoalRejected, match="guide"):
        arm.prepare_teach(
            TeachRequest(skill="s", guide=Array.from_numpy(guide), duration=1.0)
        )
    assert not arm.busy


def test_the_service_executes_cancels_and_refuses_while_busy() -> None:
    robot = sim_robot.load_robot("jaco")
    states: list[RobotState] = []
    driver = Driver(Arm(robot), states.append, time_scale=20.0)
    service = DriverService(driver)
    driver.start()
    try:
        tr = move(robot, driver.arm.q, dq=0.2)
        result = service.execute(ExecuteRequest(trajectory=message(robot, tr)))
        assert result.code == "success", result.message
        assert result.duration >= tr.duration
        # 100 Hz of simulated time: one state per 10 ms.
        executing = [s for s in states if s.mode == "executing"]
        assert len(executing) >= 0.9 * tr.duration / 0.01
        stale = message(robot, move(robot, driver.arm.q - 0.2, dq=0.1))
        refused = service.execute(ExecuteRequest(trajectory=stale))
        assert refused.code == "invalid_goal"
        assert "starts away" in refused.message
        assert service.cancel(CancelRequest()).canceled is False
        # A long move, canceled from another thread.
        long = move(robot, driver.arm.q, dq=-0.5)
        out: list[object] = []
        worker = threading.Thread(
            target=lambda: out.append(
                service.execute(ExecuteRequest(trajectory=message(robot, long)))
            )
        )
        worker.start()
        deadline = time.monotonic() + 5
        while not driver.arm.busy and time.monotonic() < deadline:
            time.sleep(0.005)
        with pytest.raises(Busy):
            service.execute(ExecuteRequest(trajectory=message(robot, long)))
        assert service.cancel(CancelRequest()).canceled
        worker.join(10)
        assert out
        assert getattr(out[0], "code", None) == "canceled"
        refine = ExecuteRequest(
            trajectory=message(robot, move(robot, driver.arm.q, dq=0.05)),
            refine=RefineTarget(
                skill="s",
                original=Array.from_numpy(np.zeros((2, 3))),
                path_times=Array.from_numpy(np.array([0.0, 0.1])),
            ),
        )
        assert service.execute(refine).refine_error == "no learner connected"
    finally:
        driver.close()
    assert driver.failure is None
