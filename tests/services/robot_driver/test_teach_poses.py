"""Teach runs and kinesthetic corrections record the end effector's orientation.

Quaternions are unit and scalar-last ``(x, y, z, w)``; angles are checked
against the forward kinematics of the recorded joints, computed independently
with scipy's ``Rotation``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import cast

import numpy as np
import pytest
import zenoh
from pydantic import ValidationError
from scipy.spatial.transform import Rotation

import sim_robot
import tlgc
from schemas import topics
from schemas.base import Array
from schemas.refinement import CorrectionPair, Refinement, RefineTarget
from schemas.robot import (
    Compliance,
    ExecuteRequest,
    ForceBump,
    JointTrajectory,
    RobotState,
    TeachRequest,
    TeachResult,
)
from schemas.skills import LearnReply, LearnRequest, ModelReply, ModelRequest
from services.common.config import free_port, loopback_config
from services.common.settings import ServiceSettings
from services.common.transport import open_client, request
from services.learner.handler import Learner
from services.learner.main import LearnerSettings, serve_learner
from services.learner.store import SqliteModelStore
from services.robot_driver import main as driver_main
from services.robot_driver.arm import Arm
from services.robot_driver.driver import Driver
from services.robot_driver.main import DriverService
from services.robot_driver.results import execute_result, teach_orientations
from sim_robot.dynamics import DEFAULT_DT
from sim_robot.limits import limits_of
from sim_robot.moves import point_to_point


@pytest.fixture(scope="module", params=["sawyer", "jaco"])
def robot(request: pytest.FixtureRequest) -> sim_robot.Robot:
    return sim_robot.load_robot(request.param)


def _guide(robot: sim_robot.Robot, q: np.ndarray, n: int = 60) -> np.ndarray:
    """A smooth guide near the arm's end effector, (n, 3) [m]."""
    x0 = sim_robot.ee_position(robot, q)
    s = np.linspace(0.0, 1.0, n)[:, None]
    smooth = 10 * s**3 - 15 * s**4 + 6 * s**5
    return x0 + np.array([0.0, 0.08, 0.0]) + smooth * np.array([0.0, -0.15, 0.05])


def _fk_rotations(robot: sim_robot.Robot, q: np.ndarray) -> Rotation:
    return Rotation.from_matrix([sim_robot.ee_pose(robot, row)[:3, :3] for row in q])


def test_a_teach_run_records_the_orientation_of_every_step(
    robot: sim_robot.Robot,
) -> None:
    arm = Arm(robot)
    guide = _guide(robot, arm.q)
    req = TeachRequest(skill="s", guide=Array.from_numpy(guide), duration=2.0)
    goal = arm.prepare_teach(req)
    outcome = arm.run_to_end(goal)
    assert outcome.code == "success"
    assert outcome.ee is not None
    assert outcome.ee_rotations is not None
    assert outcome.ee_rotations.shape == (outcome.ee.shape[0], 3, 3)
    # Each recorded step's rotation is the forward kinematics of its joints.
    every = slice(None, None, 97)
    fk = _fk_rotations(robot, outcome.q[every])
    recorded = Rotation.from_matrix(outcome.ee_rotations[every])
    assert (fk.inv() * recorded).magnitude().max() < 1e-9


def test_the_taught_demo_is_a_path_of_unit_quaternions_along_the_recording(
    robot: sim_robot.Robot,
) -> None:
    arm = Arm(robot)
    guide = _guide(robot, arm.q)
    req = TeachRequest(skill="s", guide=Array.from_numpy(guide), duration=2.0)
    goal = arm.prepare_teach(req)
    outcome = arm.run_to_end(goal)
    turns = teach_orientations(outcome, req, goal.compliant_from)
    assert turns.shape == (guide.shape[0], 4)
    np.testing.assert_allclose(np.linalg.norm(turns, axis=1), 1.0, atol=1e-12)
    assert (np.einsum("ij,ij->i", turns[1:], turns[:-1]) > 0).all()  # one sign
    # The demo's ends are the orientations at the ends of the guided part.
    start = goal.compliant_from
    stop = start + round(req.duration / outcome.dt) - 1
    ends = _fk_rotations(robot, outcome.q[[start, stop]])
    got = Rotation.from_quat(turns[[0, -1]])
    assert (ends.inv() * got).magnitude().max() < 1e-6
    # In between, within the largest turn of one step of the nearest step.
    times = np.linspace(0.0, req.duration - outcome.dt, guide.shape[0])
    nearest = start + np.rint(times / outcome.dt).astype(int)
    fk = _fk_rotations(robot, outcome.q[nearest])
    steps = _fk_rotations(robot, outcome.q[start : stop + 1])
    per_step = (steps[1:] * steps[:-1].inv()).magnitude().max()
    assert (fk.inv() * Rotation.from_quat(turns)).magnitude().max() <= per_step
    # A taught demo with its orientations is something tlgc encodes.
    model = tlgc.encode([guide, guide + 0.01], orientations=[turns, turns])
    assert model.has_orientation


def _push(robot: sim_robot.Robot, arm: Arm) -> tuple[ExecuteRequest, Rotation]:
    """A compliant move pushed up by the hand, with its reference's orientations."""
    target = np.clip(arm.q + 0.3, robot.q_min, robot.q_max)
    tr = point_to_point(arm.q, target, limits_of(robot), DEFAULT_DT)
    reference = _fk_rotations(robot, tr.positions)
    x_ref = np.array([sim_robot.ee_position(robot, q) for q in tr.positions])
    req = ExecuteRequest(
        trajectory=JointTrajectory.from_arrays(
            robot.joint_names, tr.times, tr.positions, tr.velocities, tr.accelerations
        ),
        compliance=Compliance(stiffness=400.0),
        hand=ForceBump(
            peak=12.0, direction=(0.0, 0.0, 1.0), center=tr.duration / 2, width=0.2
        ),
        refine=RefineTarget(
            skill="s",
            original=Array.from_numpy(x_ref),
            original_orientations=Array.from_numpy(reference.as_quat()),
            path_times=Array.from_numpy(tr.times),
            threshold=1e-3,
            angle_threshold=0.01,
        ),
    )
    return req, reference


def test_a_kinesthetic_correction_turns_the_original_by_what_the_hand_turned(
    robot: sim_robot.Robot,
) -> None:
    arm = Arm(robot)
    req, reference = _push(robot, arm)
    outcome = arm.run_to_end(arm.prepare_execute(req))
    assert outcome.code == "success"
    result, _ = execute_result(arm, outcome, req, wall_time=0.0)
    assert result.corrected_orientations is not None
    corrected = result.corrected_orientations.to_numpy()
    times = req.trajectory.times.to_numpy()
    assert corrected.shape == (times.shape[0], 4)
    # The same compliant goal without the hand, simulated here.
    sim = sim_robot.Simulator(robot, outcome.q_start, dt=arm.dt)
    sim.set_compliant(400.0, 30.0)
    baseline_q = sim.run(outcome.q_ref).q
    # Path times fall on recorded steps (step k ends at (k + 1) dt).
    k = np.clip(np.rint(times / arm.dt).astype(int) - 1, 0, outcome.q.shape[0] - 1)
    executed = _fk_rotations(robot, outcome.q[k])
    baseline = _fk_rotations(robot, baseline_q[k])
    expected = executed * baseline.inv() * reference
    got = Rotation.from_quat(corrected)
    assert (expected.inv() * got).magnitude().max() < 1e-6
    # The hand turned the tool while it pushed, and not before.
    turned = (reference.inv() * got).magnitude()
    assert turned[0] < 1e-4
    assert turned.max() > 1e-3


def test_a_correction_without_original_orientations_has_none(
    robot: sim_robot.Robot,
) -> None:
    arm = Arm(robot)
    req, _ = _push(robot, arm)
    assert req.refine is not None
    positional = req.model_copy(
        update={"refine": req.refine.model_copy(update={"original_orientations": None})}
    )
    outcome = arm.run_to_end(arm.prepare_execute(positional))
    result, corrected = execute_result(arm, outcome, positional, wall_time=0.0)
    assert corrected is not None
    assert result.corrected_orientations is None


@pytest.mark.parametrize("posed", [True, False], ids=["poses", "positions"])
def test_the_driver_sends_the_correction_with_its_orientations(
    robot: sim_robot.Robot, posed: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    sent: list[Refinement] = []

    def refine(
        session: object, refinement: Refinement, timeout: float
    ) -> tuple[int | None, str]:
        sent.append(refinement)
        return 2, ""

    monkeypatch.setattr(driver_main, "_refine", refine)
    arm = Arm(robot)
    req, _ = _push(robot, arm)
    assert req.refine is not None
    if not posed:
        req = req.model_copy(
            update={
                "refine": req.refine.model_copy(update={"original_orientations": None})
            }
        )
    assert req.refine is not None
    driver = Driver(arm, lambda _state: None, time_scale=20.0)
    learner = cast(zenoh.Session, object())  # never used: _refine is the stand-in
    service = DriverService(driver, learner)
    driver.start()
    try:
        result = service.execute(req)
    finally:
        driver.close()
    assert result.code == "success", result.message
    assert (result.refined_revision, result.refine_error) == (2, "")
    (refinement,) = sent
    pair = refinement.correction
    assert isinstance(pair, CorrectionPair)
    assert pair.original == req.refine.original
    assert pair.corrected == result.corrected
    # The original's orientations, and the ones the hand turned them to.
    assert pair.original_orientations == req.refine.original_orientations
    assert pair.corrected_orientations == result.corrected_orientations
    assert pair.has_orientation is posed
    # The target's thresholds are the pair's.
    assert (pair.threshold, pair.angle_threshold) == (1e-3, 0.01)


def test_a_refine_target_refuses_orientations_that_do_not_fit_its_path() -> None:
    path = Array.from_numpy(np.zeros((3, 3)))
    times = Array.from_numpy(np.arange(3.0))
    turns = Rotation.identity(2).as_quat()
    with pytest.raises(ValidationError, match="original_orientations 2 quaternions"):
        RefineTarget(
            skill="s",
            original=path,
            original_orientations=Array.from_numpy(turns),
            path_times=times,
        )
    with pytest.raises(ValidationError, match="angle_threshold"):
        RefineTarget(skill="s", original=path, path_times=times, angle_threshold=-1.0)
    with pytest.raises(ValidationError, match="norm 1"):
        RefineTarget(
            skill="s",
            original=path,
            original_orientations=Array.from_numpy(np.full((3, 4), 0.6)),
            path_times=times,
        )


# --- through a learner ------------------------------------------------------


@pytest.fixture(scope="module")
def learner_session(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[zenoh.Session]:
    """A router and a learner in this process; yields a client session."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    store_path: Path = tmp_path_factory.mktemp("teach") / "skills.sqlite3"
    settings = LearnerSettings(router=endpoint, store=store_path)
    with (
        zenoh.open(loopback_config("router", listen=[endpoint])),
        open_client(ServiceSettings(router=endpoint)) as server,
        SqliteModelStore(store_path) as store,
        serve_learner(server, Learner(store), settings),
        open_client(ServiceSettings(router=endpoint)) as client,
    ):
        time.sleep(0.2)
        yield client


def _learn(session: zenoh.Session, name: str, posed: bool, guide: np.ndarray) -> int:
    positions, orientations = tlgc.data.synthetic_poses(
        "pour", n_demos=4, n_points=60, rng=np.random.default_rng(7)
    )
    shift = guide[0] - positions[0][0]  # near the guide: one skill, one place
    demos = [p + shift for p in positions]
    reply = request(
        session,
        topics.LEARN,
        LearnRequest.from_arrays(
            name, demos, orientations=orientations if posed else None
        ),
        LearnReply,
        timeout=60,
    )
    assert reply.info.has_orientation is posed
    return reply.info.n_demos


@pytest.mark.parametrize("posed", [True, False], ids=["poses", "positions"])
def test_a_taught_demo_reaches_the_learner_with_orientations_if_the_skill_has_them(
    learner_session: zenoh.Session, posed: bool
) -> None:
    robot = sim_robot.load_robot("jaco")
    states: list[RobotState] = []
    driver = Driver(Arm(robot), states.append, time_scale=20.0)
    service = DriverService(driver, learner_session, refine_timeout_s=60.0)
    guide = _guide(robot, driver.arm.q, n=60)
    name = f"taught-{'poses' if posed else 'positions'}"
    n_demos = _learn(learner_session, name, posed, guide)
    driver.start()
    try:
        out: list[TeachResult] = []
        worker = threading.Thread(
            target=lambda: out.append(
                service.teach(
                    TeachRequest(
                        skill=name, guide=Array.from_numpy(guide), duration=1.0
                    )
                )
            )
        )
        worker.start()
        worker.join(120)
    finally:
        driver.close()
    (taught,) = out
    assert taught.code == "success", taught.message
    assert taught.refine_error == ""
    assert taught.orientation is not None
    model = request(
        learner_session, topics.MODEL, ModelRequest(name=name), ModelReply, timeout=10
    )
    assert model.info.n_demos == n_demos + 1
    assert model.info.has_orientation is posed
    if posed:
        tube = tlgc.model_from_bytes(model.model).orientations
        assert tube is not None
        sent = Rotation.from_quat(taught.orientation.to_numpy()[[0, -1]])
        # The learner's last demo is the taught one, resampled to the skill.
        last = Rotation.from_quat(tube.demos[-1][[0, -1]])
        assert (sent.inv() * last).magnitude().max() < 1e-6
