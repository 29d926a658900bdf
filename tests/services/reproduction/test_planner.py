"""Reproduction: workspace placement, the planner, and its quality on the paper's sets.

The quality tests play the plans on the simulated arms (the driver's Arm, no
network) and check the issue's tolerances: the executed end-effector path
within 2 mm RMS and 5 mm max of the reproduced path, velocity, acceleration and
jerk within the limits at every sample, and a duration at most 1.5 times
toppra's time-optimal duration under the velocity and acceleration limits.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import msgpack
import numpy as np
import pytest
from conftest import needs_paper_data

import sim_robot
import tlgc
from schemas.base import WireError, from_wire
from schemas.reproduction import (
    MAX_GAMMA,
    MAX_REGULARIZATION,
    Generalization,
    ReproduceRequest,
)
from schemas.robot import ExecuteRequest
from schemas.system import ErrorReply
from schemas.world import Landmark
from services.reproduction.planner import (
    Plan,
    Planner,
    ReproductionError,
    Scene,
    reply_of,
    reproduction_errors,
    trajectory_message,
)
from services.robot_driver.arm import Arm
from sim_robot import workspace
from sim_robot.exceptions import TimingError
from sim_robot.limits import limits_of
from sim_robot.path_smoothing import path_distances
from sim_robot.topp import toppra_duration

ROBOTS = ("sawyer", "jaco")


@cache
def planner() -> Planner:
    return Planner()


def half_way_starts(model: tlgc.GeneralizedCylinder, n: int = 2) -> np.ndarray:
    """Starts at half the first section's radius, ``n`` angles apart."""
    theta = np.arange(n) * 2 * np.pi / n
    rho = model.sections.radius_at(np.zeros(n, dtype=np.intp), theta)
    frame = model.frames[0]
    return np.asarray(
        model.directrix[0]
        + (0.5 * rho * np.cos(theta))[:, None] * frame[:, 1]
        + (0.5 * rho * np.sin(theta))[:, None] * frame[:, 2]
    )


def execute(arm: Arm, plan: Plan) -> tuple[str, np.ndarray]:
    """Run the approach and the skill on the arm; return (code, executed EE path)."""
    robot = arm.robot
    if plan.approach is not None:
        approach = ExecuteRequest(trajectory=trajectory_message(robot, plan.approach))
        assert arm.run_to_end(arm.prepare_execute(approach)).code == "success"
    goal = ExecuteRequest(trajectory=trajectory_message(robot, plan.trajectory))
    outcome = arm.run_to_end(arm.prepare_execute(goal))
    return outcome.code, arm.ee_path(outcome.q)


def check_quality(robot: sim_robot.Robot, plan: Plan, executed: np.ndarray) -> float:
    """Assert the issue's tolerances; return the duration ratio to toppra."""
    dist = path_distances(plan.path, executed)
    assert np.sqrt(np.mean(dist**2)) <= 2e-3
    assert dist.max() <= 5e-3
    tr = plan.trajectory
    assert (np.abs(tr.velocities) <= robot.v_max * (1 + 1e-6)).all()
    assert (np.abs(tr.accelerations) <= robot.a_max * (1 + 1e-6)).all()
    jerk = np.diff(tr.accelerations, axis=0) / np.diff(tr.times)[:, None]
    assert (np.abs(jerk) <= robot.j_max * (1 + 1e-6)).all()
    q_path = tr.positions
    reference = toppra_duration(
        q_path[:: max(1, q_path.shape[0] // 400)], limits_of(robot)
    )
    ratio = tr.duration / reference
    assert ratio <= 1.5
    return ratio


# --- workspace --------------------------------------------------------------------


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_every_box_is_reachable_from_the_ready_configuration(robot_name: str) -> None:
    robot = sim_robot.load_robot(robot_name)  # type: ignore[arg-type]
    q_ready = np.array(workspace.READY[robot_name])
    np.testing.assert_array_less(robot.q_min, q_ready)
    np.testing.assert_array_less(q_ready, robot.q_max)
    ready = sim_robot.ee_position(robot, q_ready)
    for box in (workspace.REACHABLE_BOXES[robot_name], workspace.COMMON_BOX):
        assert box.contains(ready)
        for point in box.grid(7):
            sim_robot.solve_ik(robot, point, q_ready)  # raises if unreachable


def test_placement_fits_the_skill_into_the_box_keeping_its_shape() -> None:
    rng = np.random.default_rng(3)
    demos = rng.normal(size=(3, 50, 3)) * np.array([2.0, 0.5, 0.1]) + 7.0
    placed, placement = workspace.place_demos(demos, "jaco", fill=0.8)
    box = workspace.box_of("jaco")
    assert box.contains(placed)
    np.testing.assert_allclose(placed, placement.apply(demos))
    extent = placed.reshape(-1, 3).max(0) - placed.reshape(-1, 3).min(0)
    assert np.max(extent / box.size) == pytest.approx(0.8)
    ratios = extent / (demos.reshape(-1, 3).max(0) - demos.reshape(-1, 3).min(0))
    np.testing.assert_allclose(ratios, placement.scale)
    center = (placed.reshape(-1, 3).max(0) + placed.reshape(-1, 3).min(0)) / 2
    np.testing.assert_allclose(center, box.center, atol=1e-12)


def test_placement_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="unknown robot 'ur5'"):
        workspace.box_of("ur5")
    with pytest.raises(ValueError, match="coincide"):
        workspace.placement_into(np.ones((4, 3)), workspace.COMMON_BOX)
    with pytest.raises(ValueError, match="fill"):
        workspace.placement_into(np.eye(3), workspace.COMMON_BOX, fill=1.5)


# --- the planner -----------------------------------------------------------------


@cache
def reach_model() -> tlgc.GeneralizedCylinder:
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=5, n_points=300, rng=np.random.default_rng(5)
    )
    placed, _ = workspace.place_demos(np.stack(demos), "common")
    return tlgc.encode(list(placed), cross_section="circle")


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_a_synthetic_skill_is_executed_on_its_path(robot_name: str) -> None:
    model = reach_model()
    arm = Arm(sim_robot.load_robot(robot_name))  # type: ignore[arg-type]
    req = ReproduceRequest(skill="reach", robot=robot_name)
    plan = planner().plan(model, req, arm.q)
    assert plan.approach is not None  # the ready pose is not on the skill
    here = sim_robot.ee_position(arm.robot, arm.q)
    np.testing.assert_allclose(
        plan.path, tlgc.reproduce(model, here, outside="clamp"), atol=1e-12
    )
    code, executed = execute(arm, plan)
    assert code == "success"
    check_quality(arm.robot, plan, executed)
    # path_times: the trajectory passes each reproduced point at its time.
    times = plan.trajectory.times
    at = np.minimum(np.searchsorted(times, plan.path_times), times.size - 1)
    ee = arm.ee_path(plan.trajectory.positions[at[::10]])
    assert np.linalg.norm(ee - plan.path[::10], axis=1).max() < 3e-3
    reply = reply_of(arm.robot, req, 1, plan)
    assert reply.cartesian_path.shape == plan.path.shape
    assert reply.trajectory.n_samples == plan.trajectory.times.size


def test_the_demos_correspondence_runs_by_default_and_the_reply_says_which_ran() -> (
    None
):
    model = reach_model()
    arm = Arm(sim_robot.load_robot("jaco"))
    start = tuple(float(c) for c in model.trimmed_demos[1, 0])
    at = np.array(start)
    default = ReproduceRequest(skill="reach", robot="jaco", start=start)
    assert default.correspondence is None
    plan = planner().plan(model, default, arm.q)
    np.testing.assert_allclose(
        plan.path, tlgc.reproduce(model, at, correspondence="demos"), atol=1e-12
    )
    # From a demonstration's own start, the extension follows that demonstration.
    polar_path = tlgc.reproduce(model, at, correspondence="polar")
    assert not np.allclose(plan.path, polar_path)
    assert reply_of(arm.robot, default, 1, plan).correspondence == "demos"
    asked = ReproduceRequest(
        skill="reach", robot="jaco", start=start, correspondence="polar"
    )
    plan = planner().plan(model, asked, arm.q)
    np.testing.assert_allclose(plan.path, polar_path, atol=1e-12)
    assert reply_of(arm.robot, asked, 1, plan).correspondence == "polar"
    # A skill of the reference profile has only the paper's.
    authors = tlgc.encode(
        list(model.demos), cross_section="circle", profile="reference"
    )
    plan = planner().plan(authors, default, arm.q)
    assert reply_of(arm.robot, default, 1, plan).correspondence == "polar"


def test_the_start_is_solved_once_and_seeds_the_path(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    model = reach_model()
    robot = planner().robot("jaco")
    q = np.array(workspace.READY["jaco"])
    starts: list[np.ndarray] = []
    seeds: list[np.ndarray] = []
    solve_ik, solve_ik_path = sim_robot.solve_ik, sim_robot.solve_ik_path

    def counting_ik(*args: Any) -> np.ndarray:
        starts.append(np.asarray(args[1]))
        return solve_ik(*args)

    def counting_path(*args: Any) -> np.ndarray:
        seeds.append(np.asarray(args[2]))
        return solve_ik_path(*args)

    monkeypatch.setattr(sim_robot, "solve_ik", counting_ik)
    monkeypatch.setattr(sim_robot, "solve_ik_path", counting_path)
    plan = planner().plan(model, ReproduceRequest(skill="r", robot="jaco"), q)
    first = sim_robot.ee_position(robot, plan.trajectory.positions[0])
    at_start = [p for p in starts if np.linalg.norm(p - first) < 1e-4]
    assert len(at_start) == 1  # the start; the other solve is the goal's
    assert len(starts) == 2
    assert len(seeds) == 1
    assert plan.approach is not None
    np.testing.assert_allclose(seeds[0], plan.approach.positions[-1], atol=1e-12)
    np.testing.assert_allclose(plan.trajectory.positions[0], seeds[0], atol=1e-12)


def test_the_robots_own_start_needs_no_approach() -> None:
    model = reach_model()
    robot = planner().robot("sawyer")
    start = tlgc.reproduce(model, model.directrix[0])[0]
    q = sim_robot.solve_ik(robot, start, np.array(workspace.READY["sawyer"]))
    plan = planner().plan(model, ReproduceRequest(skill="r", robot="sawyer"), q)
    assert plan.approach is None
    np.testing.assert_allclose(plan.trajectory.positions[0], q, atol=1e-6)


def test_bad_requests_are_refused_with_a_clear_error() -> None:
    model = reach_model()
    q = np.array(workspace.READY["sawyer"])
    p = planner()
    with pytest.raises(ReproductionError, match="unknown robot 'ur5'") as info:
        p.plan(model, ReproduceRequest(skill="r", robot="ur5"), q)
    assert info.value.code == "not_found"
    outside = ReproduceRequest(skill="r", robot="sawyer", start=(0.0, 0.0, 2.0))
    with pytest.raises(tlgc.InvalidInput, match=r"start \[0\.0, 0\.0, 2\.0\] must lie"):
        p.plan(model, outside, q)
    far = tlgc.encode(
        [d + np.array([1.5, 0.0, 0.0]) for d in model.trimmed_demos],
        cross_section="circle",
    )
    with pytest.raises(
        ReproductionError, match=r"start .* outside the sawyer's workspace"
    ):
        p.plan(far, ReproduceRequest(skill="r", robot="sawyer"), q)
    reach = model.trimmed_demos
    stretched = reach.copy()
    stretched[:, :, 0] += np.linspace(0.0, 1.2, reach.shape[1])[None, :]
    goal_far = tlgc.encode(list(stretched), cross_section="circle")
    with pytest.raises(ReproductionError, match=r"goal .* outside") as info:
        p.plan(goal_far, ReproduceRequest(skill="r", robot="sawyer"), q)
    err = reproduction_errors(info.value)
    assert isinstance(err, ErrorReply)
    assert err.code == "infeasible"
    assert reproduction_errors(tlgc.InvalidInput("x")).code == "invalid_input"  # type: ignore[union-attr]
    assert reproduction_errors(TimingError("x")).code == "infeasible"  # type: ignore[union-attr]
    assert reproduction_errors(KeyError("x")) is None
    generalize = ReproduceRequest(
        skill="r", robot="sawyer", generalize=Generalization()
    )
    with pytest.raises(ReproductionError, match="needs landmarks"):
        p.plan(model, generalize, q)
    elsewhere = Scene(landmarks={"cup": np.zeros(3)}, reference={"box": np.ones(3)})
    with pytest.raises(tlgc.InvalidInput, match="no perceived landmark") as bad:
        p.plan(model, generalize, q, scene=elsewhere)
    assert reproduction_errors(bad.value).code == "invalid_input"  # type: ignore[union-attr]


def test_it_generalizes_to_a_moved_landmark_and_avoids_an_obstacle() -> None:
    model = reach_model()
    robot_name = "sawyer"
    q = np.array(workspace.READY[robot_name])
    start_lm, goal_lm = model.directrix[0], model.directrix[-1]
    moved = goal_lm + np.array([0.0, 0.06, 0.0])
    mid = model.directrix[model.n_points // 2]
    radius = 0.3 * float(
        model.sections.radius_at(np.array([model.n_points // 2]), np.zeros(1))[0]
    )
    sphere = tlgc.Sphere(mid + np.array([0.0, 0.0, 0.2 * radius]), radius)
    scene = Scene(
        obstacles=[("ball", sphere)],
        landmarks={"object": start_lm, "box": moved},
        reference={"object": start_lm, "box": goal_lm},
    )
    req = ReproduceRequest(
        skill="r",
        robot=robot_name,
        start=tuple(float(c) for c in model.directrix[0]),  # type: ignore[arg-type]
        generalize=Generalization(),
        clearance=0.005,
    )
    plan = planner().plan(model, req, q, scene=scene)
    assert plan.moved_landmarks == ["box"]
    assert plan.landmark_error is not None
    assert plan.landmark_error < 1e-3
    assert np.linalg.norm(plan.path[-1] - moved) < 0.01
    assert plan.obstacles == ["ball"]
    assert plan.min_clearance is not None
    assert plan.min_clearance >= 0.005 - 1e-9
    # Unmoved landmarks (an explicit source equal to the scene): the skill as is.
    still = req.model_copy(
        update={
            "generalize": Generalization(
                source=[
                    Landmark(name="object", position=tuple(start_lm)),  # type: ignore[arg-type]
                    Landmark(name="box", position=tuple(moved)),  # type: ignore[arg-type]
                ]
            ),
            "avoid_obstacles": False,
        }
    )
    plain = planner().plan(model, still, q, scene=scene)
    assert plain.moved_landmarks == []
    np.testing.assert_allclose(plain.path, tlgc.reproduce(model, model.directrix[0]))


def test_reproduce_ik_and_timing_of_a_1500_point_skill_are_fast() -> None:
    # A guard against slow paths, not the benchmark (benchmarks/bench_robot.py).
    demos = tlgc.data.synthetic_demos(
        "arc", n_demos=4, n_points=1500, rng=np.random.default_rng(2)
    )
    placed, _ = workspace.place_demos(np.stack(demos), "common")
    model = tlgc.encode(list(placed), cross_section="circle")
    robot = planner().robot("jaco")
    start = model.directrix[0]
    q = sim_robot.solve_ik(robot, start, np.array(workspace.READY["jaco"]))
    req = ReproduceRequest(skill="arc", robot="jaco")
    planner().plan(model, req, q)
    plan = planner().plan(model, req, q)
    assert plan.path.shape == (1500, 3)
    assert plan.reproduce_ms + plan.ik_ms + plan.timing_ms < 250.0


# --- quality on the paper's datasets -----------------------------------------------


@cache
def paper_model(name: str, robot_name: str) -> tlgc.GeneralizedCylinder:
    demos, trim = tlgc.data.load_paper_dataset(name)
    placed, _ = workspace.place_demos(demos, robot_name)
    return tlgc.encode(list(placed), trim=trim, cross_section="spline")


@needs_paper_data
@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("name", tlgc.data.PAPER_DATASETS)
def test_paper_skills_are_executed_within_tolerance_and_near_time_optimal(
    name: str, robot_name: str
) -> None:
    model = paper_model(name, robot_name)
    arm = Arm(sim_robot.load_robot(robot_name))  # type: ignore[arg-type]
    for start in half_way_starts(model):
        req = ReproduceRequest(
            skill=name,
            robot=robot_name,
            start=tuple(float(c) for c in start),  # type: ignore[arg-type]
        )
        plan = planner().plan(model, req, arm.q)
        code, executed = execute(arm, plan)
        assert code == "success"
        check_quality(arm.robot, plan, executed)


# --- numbers beyond the maths: a specific error, never internal ------------------


def _refusal(exc: BaseException) -> ErrorReply:
    err = reproduction_errors(exc)
    assert err is not None, f"{type(exc).__name__} would answer internal: {exc}"
    assert err.code in ("invalid_input", "infeasible")
    assert err.message
    return err


@pytest.mark.parametrize("cross_section", ["spline", "circle"])
def test_a_far_clamped_start_is_served_or_refused_by_name(cross_section: str) -> None:
    placed = reach_model().demos
    model = tlgc.encode(list(placed), cross_section=cross_section)  # type: ignore[arg-type]
    q = np.array(workspace.READY["sawyer"])
    ball = tlgc.Sphere(model.directrix[model.n_points // 2], 0.02)
    for scene in (Scene(), Scene(obstacles=[("ball", ball)])):
        req = ReproduceRequest(
            skill="r", robot="sawyer", start=(5.0, 5.0, 5.0), outside="clamp"
        )
        try:
            plan = planner().plan(model, req, q, scene=scene)
        except Exception as exc:  # the mapping is what is tested
            _refusal(exc)
        else:  # clamped onto the skill, far from (5, 5, 5)
            assert np.isfinite(plan.path).all()
            gap = np.linalg.norm(model.directrix - plan.path[0], axis=1).min()
            assert gap <= 2 * model.sections.max_radius().max()


@pytest.mark.parametrize(
    ("fields", "named"),
    [
        ({"strategy": "adaptive", "eta_f": 0.5, "gamma": 1e308}, "gamma"),
        ({"strategy": "adaptive", "eta_f": 1e308, "gamma": 1.0}, "eta_f"),
        ({"generalize": {"regularization": 1e308}}, "generalize.regularization"),
        ({"generalize": {"min_shift": 1e308}}, "generalize.min_shift"),
        ({"clearance": -1.0}, "clearance"),
    ],
)
def test_numbers_beyond_the_maths_are_refused_at_decoding(
    fields: dict[str, Any], named: str
) -> None:
    payload = msgpack.packb(
        {"schema_version": 1, "skill": "r", "robot": "sawyer", **fields}
    )
    with pytest.raises(WireError, match=rf"{named}: Input should be") as info:
        from_wire(ReproduceRequest, payload)
    assert info.value.code == "invalid_request"


def test_the_largest_accepted_gamma_and_regularization_are_served() -> None:
    model = reach_model()
    q = np.array(workspace.READY["sawyer"])
    lm = model.directrix[-1]
    scene = Scene(landmarks={"cup": lm + 0.05}, reference={"cup": lm})
    for method in ("lte", "tps"):
        req = ReproduceRequest(
            skill="r",
            robot="sawyer",
            strategy="adaptive",
            eta_f=0.5,
            gamma=MAX_GAMMA,
            generalize=Generalization(method=method, regularization=MAX_REGULARIZATION),
        )
        plan = planner().plan(model, req, q, scene=scene)
        assert np.isfinite(plan.path).all()
        assert plan.moved_landmarks == ["cup"]


@pytest.mark.parametrize(
    "exc",
    [
        np.linalg.LinAlgError("SVD did not converge in Linear Least Squares"),
        FloatingPointError("overflow encountered in multiply"),
        OverflowError("math range error"),
    ],
)
def test_numerical_failures_are_infeasible_not_internal(exc: Exception) -> None:
    err = _refusal(exc)
    assert err.code == "infeasible"
    assert type(exc).__name__ in err.message
