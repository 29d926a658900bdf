from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import sim_robot
from sim_robot.exceptions import UnreachablePoseError
from sim_robot.pose_ik import PoseIKOptions, solve_pose_ik, solve_pose_ik_path

Ready = Callable[[sim_robot.Robot], np.ndarray]

POSITION_TOL = 1e-4  # [m]
ORIENTATION_TOL = 1e-3  # [rad]
NO_PULL = PoseIKOptions(null_gain=0.0)


def _pose(robot: sim_robot.Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (position (3,), quaternion (4,) xyzw) of the end effector at q."""
    world_T_ee = sim_robot.ee_pose(robot, q)
    return world_T_ee[:3, 3], Rotation.from_matrix(world_T_ee[:3, :3]).as_quat()


def _poses(robot: sim_robot.Robot, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (positions (n, 3), quaternions (n, 4) xyzw) along a joint path."""
    poses = np.array([sim_robot.ee_pose(robot, q) for q in path])
    return poses[:, :3, 3], Rotation.from_matrix(poses[:, :3, :3]).as_quat()


def _errors(
    robot: sim_robot.Robot,
    path: np.ndarray,
    positions: np.ndarray,
    orientations: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Return position [m] and orientation [rad] errors, each (n,), by scipy."""
    reached_x, reached_q = _poses(robot, np.atleast_2d(path))
    angle = (
        Rotation.from_quat(reached_q).inv() * Rotation.from_quat(orientations)
    ).magnitude()
    return np.linalg.norm(reached_x - positions, axis=1), angle


def _margin(robot: sim_robot.Robot, path: np.ndarray) -> float:
    """Smallest distance of any joint to its nearest limit, in half ranges (0..1)."""
    half = (robot.q_max - robot.q_min) / 2.0
    return float((1.0 - np.abs(path - (robot.q_min + half)) / half).min())


def _line_to(robot: sim_robot.Robot, end: np.ndarray, n: int) -> np.ndarray:
    """A straight joint path (n, nq) from home to ``end``."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    return np.asarray(robot.q_home + s * (end - robot.q_home))


def test_solve_pose_ik_reaches_random_reachable_poses(
    robot: sim_robot.Robot, ready: Ready
) -> None:
    rng = np.random.default_rng(12)
    q_seed = ready(robot)
    for _ in range(20):
        # A pose the arm certainly reaches: the FK of a nearby configuration.
        q_true = np.clip(
            q_seed + rng.uniform(-0.6, 0.6, robot.nq), robot.q_min, robot.q_max
        )
        position, orientation = _pose(robot, q_true)
        q = solve_pose_ik(robot, position, orientation, q_seed)
        dx, angle = _errors(robot, q, position[None], orientation[None])
        assert dx[0] <= POSITION_TOL
        assert angle[0] <= ORIENTATION_TOL
        assert np.all(q >= robot.q_min)
        assert np.all(q <= robot.q_max)


def test_a_quaternion_and_its_negative_give_the_same_solution(
    sawyer: sim_robot.Robot,
) -> None:
    q_true = sawyer.q_home + 0.3
    position, orientation = _pose(sawyer, q_true)
    q_a = solve_pose_ik(sawyer, position, orientation, sawyer.q_home)
    q_b = solve_pose_ik(sawyer, position, -orientation, sawyer.q_home)
    np.testing.assert_allclose(q_a, q_b, atol=1e-12)


def test_the_quaternion_order_is_scalar_last(sawyer: sim_robot.Robot) -> None:
    # A rotation of 90 deg about z: (x, y, z, w) = (0, 0, sin 45, cos 45).
    position, _ = _pose(sawyer, sawyer.q_home)
    half = np.sqrt(0.5)
    q = solve_pose_ik(sawyer, position, [0.0, 0.0, half, half], sawyer.q_home)
    rotation = sim_robot.ee_pose(sawyer, q)[:3, :3]
    np.testing.assert_allclose(rotation, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=2e-3)


def test_solve_pose_ik_works_from_the_singular_jaco_home(
    jaco: sim_robot.Robot, ready: Ready
) -> None:
    # Straight up (home) the Jacobian has lost a direction; the target is the
    # FK of the bent ready pose.
    position, orientation = _pose(jaco, ready(jaco))
    q = solve_pose_ik(jaco, position, orientation, jaco.q_home)
    dx, angle = _errors(jaco, q, position[None], orientation[None])
    assert dx[0] <= POSITION_TOL
    assert angle[0] <= ORIENTATION_TOL


def test_pose_ik_respects_joint_limits_by_using_other_joints(
    sawyer: sim_robot.Robot,
) -> None:
    # Lock the base joint to ±0.05 rad: a pose 0.1 rad around the base is still
    # reached through the other six joints, the solution stays in the box.
    q_min = sawyer.q_min.copy()
    q_max = sawyer.q_max.copy()
    q_min[0], q_max[0] = -0.05, 0.05
    narrow = dataclasses.replace(sawyer, q_min=q_min, q_max=q_max)
    q_true = sawyer.q_home.copy()
    q_true[0] = 0.1
    position, orientation = _pose(sawyer, q_true)
    q = solve_pose_ik(narrow, position, orientation, sawyer.q_home)
    assert -0.05 - 1e-12 <= q[0] <= 0.05 + 1e-12
    dx, angle = _errors(sawyer, q, position[None], orientation[None])
    assert dx[0] <= POSITION_TOL
    assert angle[0] <= ORIENTATION_TOL


def test_pose_path_is_accurate_continuous_and_within_limits(
    robot: sim_robot.Robot, ready: Ready
) -> None:
    # 300 poses along the FK of a smooth joint motion of about 1 rad per joint.
    q0 = ready(robot)
    s = np.linspace(0.0, 1.0, 300)[:, None]
    generator = q0 + np.sin(np.pi * s) * np.linspace(0.6, -0.6, robot.nq)
    positions, orientations = _poses(robot, generator)
    path = solve_pose_ik_path(robot, positions, orientations, q0)
    assert path.shape == (300, robot.nq)
    dx, angle = _errors(robot, path, positions, orientations)
    assert dx.max() <= POSITION_TOL
    assert angle.max() <= ORIENTATION_TOL
    # The generator moves < 0.007 rad per pose and the Sawyer's pull at most
    # path_null_travel = 0.02 rad; a branch flip would jump by about 1 rad.
    assert np.abs(np.diff(path, axis=0)).max() < 0.03
    assert np.abs(path[0] - q0).max() < 0.03
    assert np.all(path >= robot.q_min)
    assert np.all(path <= robot.q_max)


@pytest.mark.parametrize(("joint", "side"), [(1, -1), (4, 1), (5, -1)])
def test_the_null_space_pull_keeps_the_sawyer_farther_from_its_limits(
    sawyer: sim_robot.Robot, joint: int, side: int
) -> None:
    # The poses of a motion that drives one joint to 0.03 rad from its limit:
    # without the pull the solver follows it there, with it the other joints
    # take the motion along the self-motion.
    end = sawyer.q_home.copy()
    end[joint] = sawyer.q_max[joint] - 0.03 if side > 0 else sawyer.q_min[joint] + 0.03
    positions, orientations = _poses(sawyer, _line_to(sawyer, end, 150))
    q0 = sawyer.q_home
    with_pull = solve_pose_ik_path(sawyer, positions, orientations, q0)
    without = solve_pose_ik_path(sawyer, positions, orientations, q0, NO_PULL)
    for path in (with_pull, without):
        dx, angle = _errors(sawyer, path, positions, orientations)
        assert dx.max() <= POSITION_TOL
        assert angle.max() <= ORIENTATION_TOL
    # Measured: with 0.05-0.12 of a half range left, without 0.00-0.02.
    assert _margin(sawyer, without) < 0.03
    assert _margin(sawyer, with_pull) > 0.04
    assert _margin(sawyer, with_pull) > 2.5 * _margin(sawyer, without)


def test_the_null_space_pull_centres_single_sawyer_solutions(
    sawyer: sim_robot.Robot,
) -> None:
    rng = np.random.default_rng(5)
    margins: dict[str, list[float]] = {"with": [], "without": []}
    for _ in range(15):
        q_true = np.clip(
            sawyer.q_home + rng.uniform(-0.7, 0.7, 7), sawyer.q_min, sawyer.q_max
        )
        position, orientation = _pose(sawyer, q_true)
        for key, options in (("with", PoseIKOptions()), ("without", NO_PULL)):
            q = solve_pose_ik(sawyer, position, orientation, sawyer.q_home, options)
            margins[key].append(_margin(sawyer, q[None]))
    # Each solution's nearest limit, averaged: measured 0.27 with, 0.22 without.
    assert np.mean(margins["with"]) > np.mean(margins["without"]) + 0.03


def test_the_six_joint_jaco_has_no_null_space_to_use(
    jaco: sim_robot.Robot, ready: Ready
) -> None:
    position, orientation = _pose(jaco, ready(jaco) + 0.2)
    q_pull = solve_pose_ik(jaco, position, orientation, ready(jaco))
    q_none = solve_pose_ik(jaco, position, orientation, ready(jaco), NO_PULL)
    np.testing.assert_array_equal(q_pull, q_none)


def test_an_unreachable_pose_fails_clearly(
    robot: sim_robot.Robot, ready: Ready
) -> None:
    # 3 m away: both arms reach about 1 m.
    with pytest.raises(
        UnreachablePoseError, match=r"pose \(position \(3\.0000, 0\.0000"
    ) as info:
        solve_pose_ik(robot, [3.0, 0.0, 0.5], [0.0, 0.0, 0.0, 1.0], ready(robot))
    assert isinstance(info.value, sim_robot.UnreachableError)
    assert info.value.index is None
    assert info.value.residual > 1.5
    np.testing.assert_array_equal(info.value.orientation, [0.0, 0.0, 0.0, 1.0])
    assert np.isfinite(info.value.orientation_residual)
    assert "rad after" in str(info.value)


def test_a_pose_path_names_its_first_unreachable_pose(
    robot: sim_robot.Robot, ready: Ready
) -> None:
    q0 = ready(robot)
    positions, orientations = _poses(robot, q0 + np.linspace(0, 0.1, 30)[:, None])
    positions[17:] = [3.0, 0.0, 0.5]
    with pytest.raises(UnreachablePoseError, match=r"poses\[17\] \(position") as info:
        solve_pose_ik_path(robot, positions, orientations, q0)
    assert info.value.index == 17
    np.testing.assert_allclose(info.value.point, [3.0, 0.0, 0.5])
    np.testing.assert_allclose(info.value.orientation, orientations[17])


UNIT = [0.0, 0.0, 0.0, 1.0]


@pytest.mark.parametrize(
    ("position", "orientation", "match"),
    [
        ([0.5, 0.0, 0.5], [0.0, 0.0, 0.0, 2.0], r"orientation must be a unit .*norm 2"),
        ([0.5, 0.0, 0.5], [0.0, np.nan, 0.0, 1.0], r"orientation must be finite"),
        ([0.5, 0.0, 0.5], [0.0, 0.0, 1.0], r"orientation must have shape \(4,\)"),
        ([0.5, np.nan, 0.5], UNIT, r"position must be finite"),
        ([0.5, 0.5], UNIT, r"position must have shape \(3,\)"),
        ([0.5, 0.0, 0.5], "abc", r"orientation must be an array of numbers"),
    ],
)
def test_solve_pose_ik_rejects_bad_input_by_name(
    sawyer: sim_robot.Robot, position: object, orientation: object, match: str
) -> None:
    with pytest.raises(sim_robot.InvalidRobotInput, match=match):
        solve_pose_ik(sawyer, position, orientation, sawyer.q_home)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("positions", "orientations", "match"),
    [
        (
            np.zeros((5, 3)),
            np.tile(UNIT, (4, 1)),
            r"orientations must have shape \(5, 4\)",
        ),
        (np.zeros((5, 3)), np.zeros((5, 3)), r"orientations must have shape \(5, 4\)"),
        (
            np.zeros((4, 3)),
            np.zeros((4, 4)),
            r"orientations\[0\] must be a unit .*norm 0",
        ),
        (
            np.zeros((5, 3)),
            np.tile(UNIT, (5, 1)) * [1, 1, 1, 1.01],
            r"orientations\[0\] must be a unit quaternion \(x, y, z, w\)",
        ),
        (np.zeros((5, 3)), np.tile(UNIT, (5, 1)).T, r"orientations must .*transposed"),
        (
            np.zeros((5, 3)),
            [[0, 0, 0, 1]] * 4 + [[np.nan] * 4],
            r"orientations must be finite",
        ),
        (
            np.zeros((3, 5)),
            np.tile(UNIT, (5, 1)),
            r"positions must have shape \(n_points, 3\)",
        ),
    ],
)
def test_solve_pose_ik_path_rejects_bad_input_by_name(
    sawyer: sim_robot.Robot, positions: object, orientations: object, match: str
) -> None:
    with pytest.raises(sim_robot.InvalidRobotInput, match=match):
        solve_pose_ik_path(sawyer, positions, orientations, sawyer.q_home)  # type: ignore[arg-type]


def test_pose_ik_rejects_a_seed_outside_the_limits(sawyer: sim_robot.Robot) -> None:
    q0 = sawyer.q_home.copy()
    q0[2] = 10.0
    with pytest.raises(sim_robot.InvalidRobotInput, match=r"q0\[2\] = 10 is outside"):
        solve_pose_ik(sawyer, [0.5, 0.0, 0.5], UNIT, q0)
    with pytest.raises(sim_robot.InvalidRobotInput, match=r"q_start\[2\]"):
        solve_pose_ik_path(sawyer, [[0.5, 0.0, 0.5]], [UNIT], q0)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("orientation_tol", 0.0, "orientation_tol must be finite and > 0"),
        ("orientation_weight", -1.0, "orientation_weight must be finite and > 0"),
        ("position_tol", np.inf, "position_tol must be finite and > 0"),
        ("null_gain", 1.5, r"null_gain must be in \[0, 1\]"),
        ("path_null_travel", 0.0, "path_null_travel must be finite and > 0"),
        ("max_iter", 0, "max_iter must be >= 1"),
    ],
)
def test_pose_ik_options_reject_bad_values(
    field: str, value: float, match: str
) -> None:
    with pytest.raises(sim_robot.InvalidRobotInput, match=match):
        PoseIKOptions(**{field: value})  # type: ignore[arg-type]
