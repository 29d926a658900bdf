"""The planner on a skill with orientations: 6-D IK, executed on the simulated arms.

The skill is tlgc's synthetic pour (the tool tilts by about 100 degrees), its
tool frame mounted on each arm's flange as the arm holds it at its ready
configuration. The executed poses are the forward kinematics of the executed
joint states (not the driver's report), against the reproduced poses: the
issue's tolerances, 1 deg RMS and 3 deg max for the orientation, 2 mm RMS and
5 mm max for the position, limits held and at most 1.5 times toppra's duration.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import sim_robot
import tlgc
from schemas.orientation import Quaternion
from schemas.reproduction import ReproduceRequest
from schemas.robot import ExecuteRequest
from services.reproduction.joint_path import joint_path
from services.reproduction.planner import (
    Plan,
    Planner,
    ReproductionError,
    reply_of,
    reproduction_errors,
    trajectory_message,
)
from services.robot_driver.arm import Arm
from sim_robot import workspace
from sim_robot.limits import limits_of
from sim_robot.path_smoothing import orientation_errors, path_distances
from sim_robot.topp import toppra_duration

ROBOTS = ("sawyer", "jaco")


@cache
def planner() -> Planner:
    return Planner()


@cache
def pour_demos(robot_name: str) -> tuple[np.ndarray, list[np.ndarray]]:
    """The synthetic pour placed in the robot's box, its tool on the flange.

    Returns the positions (n_demos, n, 3) [m] and orientations, (n, 4) xyzw each.
    """
    robot = planner().robot(robot_name)
    positions, orientations = tlgc.data.synthetic_poses(
        "pour", rng=np.random.default_rng(0)
    )
    ready = sim_robot.ee_pose(robot, np.array(workspace.READY[robot_name]))
    # tool_R_ee: the first demo's first tool orientation is the arm's at READY.
    mount = Rotation.from_quat(orientations[0][0]).inv() * Rotation.from_matrix(
        ready[:3, :3]
    )
    mounted = [(Rotation.from_quat(o) * mount).as_quat() for o in orientations]
    placed, _ = workspace.place_demos(np.stack(positions), robot_name)
    return placed, mounted


@cache
def pour(robot_name: str) -> tlgc.GeneralizedCylinder:
    placed, mounted = pour_demos(robot_name)
    return tlgc.encode(list(placed), orientations=mounted)


@cache
def pour_positions(robot_name: str) -> tlgc.GeneralizedCylinder:
    """The same demonstrations without their orientations."""
    return tlgc.encode(list(pour_demos(robot_name)[0]))


def request(
    model: tlgc.GeneralizedCylinder, robot: str, **extra: object
) -> ReproduceRequest:
    start = tuple(float(c) for c in model.directrix[0])
    return ReproduceRequest(skill="pour", robot=robot, start=start, **extra)  # type: ignore[arg-type]


def executed_poses(arm: Arm, plan: Plan) -> tuple[np.ndarray, np.ndarray]:
    """Run the approach and the skill; return the executed (n, 3) and (n, 4) xyzw."""
    robot = arm.robot
    if plan.approach is not None:
        approach = ExecuteRequest(trajectory=trajectory_message(robot, plan.approach))
        assert arm.run_to_end(arm.prepare_execute(approach)).code == "success"
    goal = ExecuteRequest(trajectory=trajectory_message(robot, plan.trajectory))
    outcome = arm.run_to_end(arm.prepare_execute(goal))
    assert outcome.code == "success"
    poses = np.array([sim_robot.ee_pose(robot, q) for q in outcome.q])
    return poses[:, :3, 3], Rotation.from_matrix(poses[:, :3, :3]).as_quat()


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_a_pour_is_executed_with_its_orientations(robot_name: str) -> None:
    model = pour(robot_name)
    arm = Arm(planner().robot(robot_name))
    plan = planner().plan(model, request(model, robot_name), arm.q)
    assert plan.orientations is not None
    assert plan.orientations.shape == (plan.path.shape[0], 4)
    positions, orientations = executed_poses(arm, plan)
    dist = path_distances(plan.path, positions)
    assert np.sqrt(np.mean(dist**2)) <= 2e-3
    assert dist.max() <= 5e-3
    angle = np.degrees(
        orientation_errors(plan.path, plan.orientations, positions, orientations)
    )
    # Measured about 0.03 deg RMS and 0.1 deg max on both arms.
    assert np.sqrt(np.mean(angle**2)) <= 1.0
    assert angle.max() <= 3.0
    # The tool does turn: the pour tilts it by about 100 degrees.
    tilt = Rotation.from_quat(orientations[0]).inv() * Rotation.from_quat(
        orientations[-1]
    )
    assert np.degrees(tilt.magnitude()) > 60.0
    robot = arm.robot
    tr = plan.trajectory
    assert (tr.positions >= robot.q_min).all()
    assert (tr.positions <= robot.q_max).all()
    assert (np.abs(tr.velocities) <= robot.v_max * (1 + 1e-6)).all()
    assert (np.abs(tr.accelerations) <= robot.a_max * (1 + 1e-6)).all()
    reference = toppra_duration(
        tr.positions[:: max(1, tr.times.size // 400)], limits_of(robot)
    )
    assert tr.duration <= 1.5 * reference


def test_position_ik_alone_would_not_hold_the_orientation() -> None:
    # The same positions solved without the orientations: the reason for 6-D IK.
    model = pour("sawyer")
    arm = Arm(planner().robot("sawyer"))
    plan = planner().plan(model, request(model, "sawyer"), arm.q)
    assert plan.orientations is not None
    smoothed_q = joint_path(arm.robot, plan.path, arm.q)
    poses = np.array([sim_robot.ee_pose(arm.robot, q) for q in smoothed_q])
    angle = orientation_errors(
        plan.path,
        plan.orientations,
        poses[:, :3, 3],
        Rotation.from_matrix(poses[:, :3, :3]).as_quat(),
    )
    assert np.degrees(angle.max()) > 20.0


def test_the_reply_carries_the_orientations_and_a_position_skill_none() -> None:
    model = pour("jaco")
    arm = Arm(planner().robot("jaco"))
    req = request(model, "jaco")
    plan = planner().plan(model, req, arm.q)
    reply = reply_of(arm.robot, req, 1, plan)
    assert plan.orientations is not None
    assert reply.orientations is not None
    np.testing.assert_allclose(reply.orientations.to_numpy(), plan.orientations)
    plain = planner().plan(pour_positions("jaco"), req, arm.q)
    assert plain.orientations is None
    assert reply_of(arm.robot, req, 1, plain).orientations is None
    # The positions are those of the skill without orientations, exactly.
    np.testing.assert_allclose(plain.path, plan.path, atol=1e-12)


def test_the_start_orientation_is_the_requested_one() -> None:
    model = pour("sawyer")
    assert model.orientations is not None
    arm = Arm(planner().robot("sawyer"))
    # A demonstrated start orientation lies inside the demonstrated spread.
    demo_start = model.orientations.demos[1][0]
    turn = Quaternion.from_xyzw(demo_start)
    plan = planner().plan(
        model, request(model, "sawyer", start_orientation=turn), arm.q
    )
    assert plan.orientations is not None
    angle = Rotation.from_quat(plan.orientations[0]).inv() * Rotation.from_quat(
        demo_start
    )
    assert angle.magnitude() < 1e-6
    first = sim_robot.ee_pose(arm.robot, plan.trajectory.positions[0])
    reached = Rotation.from_matrix(first[:3, :3]).inv() * Rotation.from_quat(demo_start)
    assert reached.magnitude() < 1e-3


def test_an_arm_already_at_the_start_pose_needs_no_approach() -> None:
    model = pour("sawyer")
    robot = planner().robot("sawyer")
    poses = tlgc.reproduce(model, model.directrix[0])
    assert isinstance(poses, tlgc.Poses)
    q = sim_robot.solve_pose_ik(
        robot,
        poses.positions[0],
        poses.orientations[0],
        np.array(workspace.READY["sawyer"]),
    )
    plan = planner().plan(model, request(model, "sawyer"), q)
    assert plan.approach is None
    np.testing.assert_array_equal(plan.trajectory.positions[0], q)


def test_a_start_orientation_for_a_position_only_skill_is_invalid_input() -> None:
    model = pour_positions("jaco")
    req = request(model, "jaco", start_orientation=Quaternion.identity())
    arm = Arm(planner().robot("jaco"))
    with pytest.raises(tlgc.InvalidInput, match="start_orientation") as info:
        planner().plan(model, req, arm.q)
    reply = reproduction_errors(info.value)
    assert reply is not None
    assert reply.code == "invalid_input"


def test_an_unreachable_start_pose_is_named() -> None:
    robot = planner().robot("jaco")
    points = np.array([[3.0, 0.0, 0.5], [3.1, 0.0, 0.5]])
    turns = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    with pytest.raises(
        ReproductionError, match=r"start pose, position \(3\.000"
    ) as info:
        joint_path(robot, points, np.array(workspace.READY["jaco"]), orientations=turns)
    assert info.value.code == "infeasible"
    assert "mm and" in str(info.value)
    assert "deg away" in str(info.value)


def test_orientations_not_one_per_point_are_refused() -> None:
    robot = planner().robot("jaco")
    q = np.array(workspace.READY["jaco"])
    points = np.tile(sim_robot.ee_position(robot, q), (3, 1))
    with pytest.raises(
        sim_robot.InvalidRobotInput, match=r"orientations must have shape \(3, 4\)"
    ):
        joint_path(robot, points, q, orientations=np.tile([0.0, 0.0, 0.0, 1.0], (2, 1)))
