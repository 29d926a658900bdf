"""The robot loop through the real router: drivers, reproduction, the CLI, the story.

Real processes on a free loopback port, stopped by PID at teardown (conftest).
The drivers simulate 50 times faster than real time while they execute.
"""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

import sim_robot
import tlgc
from schemas import topics
from schemas.base import Array
from schemas.reproduction import ReproduceReply, ReproduceRequest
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
)
from schemas.skills import (
    EncodeOptions,
    LearnReply,
    LearnRequest,
    ModelReply,
    ModelRequest,
)
from services.common.config import free_port
from services.common.transport import RemoteError, request, subscribe
from sim_robot import workspace
from sim_robot.limits import limits_of
from sim_robot.moves import point_to_point

if TYPE_CHECKING:
    import zenoh
    from conftest import Cluster

SKILL = "loop-reach"
TIME_SCALE = "50"


@pytest.fixture(scope="module")
def robots(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    """Router, learner, both drivers and the reproduction service, with one skill."""
    c = _cluster_class()(tmp_path_factory.mktemp("robots"), free_port())
    c.router()
    c.learner()
    for robot in ("sawyer", "jaco"):
        c.spawn(
            f"driver-{robot}",
            "services.robot_driver",
            ["--connect", c.endpoint, "--robot", robot, "--time-scale", TIME_SCALE],
        )
    c.spawn("reproduction", "services.reproduction", ["--connect", c.endpoint])
    try:
        c.wait_alive(
            "router",
            "learner",
            "robot_driver.sawyer",
            "robot_driver.jaco",
            "reproduction",
            timeout=60,
        )
        demos = tlgc.data.synthetic_demos(
            "reach", n_demos=5, n_points=300, rng=np.random.default_rng(4)
        )
        placed, _ = workspace.place_demos(np.stack(demos), "common")
        with c.client(timeout_s=30) as session:
            req = LearnRequest.from_arrays(
                SKILL, list(placed), options=EncodeOptions(cross_section="circle")
            )
            request(session, topics.LEARN, req, LearnReply, timeout=60)
        yield c
    finally:
        c.stop_all()


def _cluster_class() -> type[Cluster]:
    # The integration conftest is not importable by name (tests/conftest.py is
    # "conftest"); load the class from its file for this module's own cluster.
    import importlib.util
    import sys

    path = Path(__file__).with_name("conftest.py")
    for module in list(sys.modules.values()):
        if getattr(module, "__file__", None) == str(path) and hasattr(
            module, "Cluster"
        ):
            found: type[Cluster] = module.Cluster
            return found
    spec = importlib.util.spec_from_file_location("_robot_loop_conftest", path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    cls: type[Cluster] = module.Cluster
    return cls


def latest_state(session: zenoh.Session, robot: str) -> RobotState:
    got: list[RobotState] = []
    ready = threading.Event()

    def on_state(msg: RobotState) -> None:
        got.append(msg)
        ready.set()

    sub = subscribe(session, topics.robot_state_key(robot), RobotState, on_state)
    try:
        assert ready.wait(5), f"no state from {robot}"
    finally:
        sub.undeclare()  # type: ignore[no-untyped-call]
    return got[-1]


def test_drivers_publish_their_state_at_100_hz(robots: Cluster) -> None:
    states: list[RobotState] = []
    with robots.client() as session:
        sub = subscribe(session, topics.ROBOT_STATE_ALL, RobotState, states.append)
        time.sleep(1.0)
        sub.undeclare()  # type: ignore[no-untyped-call]
    for robot in ("sawyer", "jaco"):
        mine = [s for s in states if s.robot == robot]
        # Idle, the simulation runs at real time: 100 states per second.
        assert len(mine) >= 80, len(mine)
        times = np.array([s.sim_time for s in mine])
        assert np.median(np.diff(times)) == pytest.approx(0.01, abs=1e-6)
        assert mine[-1].mode == "idle"


def test_cli_reproduces_and_executes_on_both_robots(robots: Cluster) -> None:
    for robot in ("sawyer", "jaco"):
        done = robots.tlgc(
            "reproduce",
            SKILL,
            "--robot",
            robot,
            "--execute",
            "--connect",
            robots.endpoint,
        )
        assert done.returncode == 0, done.stderr
        assert f"{SKILL} revision 1 on {robot} (demos correspondence)" in done.stdout
        assert "skill: success" in done.stdout
        assert "executed path within" in done.stdout
    # The paper's, when asked: the reply over the wire says which one ran.
    asked = robots.tlgc(
        "reproduce",
        SKILL,
        "--robot",
        "jaco",
        "--correspondence",
        "polar",
        "--connect",
        robots.endpoint,
    )
    assert asked.returncode == 0, asked.stderr
    assert f"{SKILL} revision 1 on jaco (polar correspondence)" in asked.stdout


def test_cli_refuses_bad_requests_and_nothing_moves(robots: Cluster) -> None:
    c = ["--connect", robots.endpoint]
    with robots.client() as session:
        before = latest_state(session, "jaco").positions
        missing = robots.tlgc("reproduce", "no-such-skill", "--robot", "jaco", *c)
        assert missing.returncode == 1
        assert "not_found" in missing.stderr
        outside = robots.tlgc(
            "reproduce",
            SKILL,
            "--robot",
            "jaco",
            "--start",
            "1.5,0,0.3",
            "--execute",
            *c,
        )
        assert outside.returncode == 1
        # Refused by whichever of tlgc's start checks it fails first.
        assert "start [1.5, 0.0, 0.3] must lie" in outside.stderr
        usage = robots.tlgc("reproduce", SKILL, "--robot", "ur5", *c)
        assert usage.returncode == 2
        after = latest_state(session, "jaco").positions
    np.testing.assert_allclose(after, before, atol=1e-6)


def test_an_invalid_goal_is_refused_with_its_reason(robots: Cluster) -> None:
    robot = sim_robot.load_robot("sawyer")
    with robots.client() as session:
        state = latest_state(session, "sawyer")
        q_now = np.array(state.positions)
        away = point_to_point(q_now + 0.1, q_now + 0.2, limits_of(robot), 1e-3)
        traj = JointTrajectory.from_arrays(
            robot.joint_names,
            away.times,
            away.positions,
            away.velocities,
            away.accelerations,
        )
        result = request(
            session,
            topics.robot_execute_key("sawyer"),
            ExecuteRequest(trajectory=traj, goal_id="away"),
            ExecuteResult,
            timeout=10,
        )
        assert result.code == "invalid_goal"
        assert "starts away from the current state" in result.message
        reversed_times = traj.model_copy(
            update={"times": Array.from_numpy(away.times[::-1].copy())}
        )
        result = request(
            session,
            topics.robot_execute_key("sawyer"),
            ExecuteRequest(trajectory=reversed_times),
            ExecuteResult,
            timeout=10,
        )
        assert result.code == "invalid_goal"
        assert "times" in result.message
        after = latest_state(session, "sawyer")
    np.testing.assert_allclose(after.positions, q_now, atol=1e-6)


def test_cancel_stops_a_running_goal(robots: Cluster) -> None:
    robot = sim_robot.load_robot("jaco")
    with robots.client() as session:
        q_now = np.array(latest_state(session, "jaco").positions)
        # A 10 s move (simulated): 0.2 s of wall time at 50x.
        long = point_to_point(
            q_now, q_now + np.array([0.8, 0.2, 0.2, 0.8, 0.8, 0.8]), limits_of(robot)
        )
        traj = JointTrajectory.from_arrays(
            robot.joint_names,
            long.times,
            long.positions,
            long.velocities,
            long.accelerations,
        )
        out: list[ExecuteResult] = []
        worker = threading.Thread(
            target=lambda: out.append(
                request(
                    session,
                    topics.robot_execute_key("jaco"),
                    ExecuteRequest(trajectory=traj, goal_id="long"),
                    ExecuteResult,
                    timeout=30,
                )
            )
        )
        worker.start()
        deadline = time.monotonic() + 5
        while latest_state(session, "jaco").mode != "executing":
            assert time.monotonic() < deadline
        reply = request(
            session,
            topics.robot_cancel_key("jaco"),
            CancelRequest(goal_id="long"),
            CancelReply,
            timeout=5,
        )
        assert reply.canceled
        worker.join(30)
        assert out[0].code == "canceled"
        assert out[0].duration < long.duration
        state = latest_state(session, "jaco")
        assert np.abs(state.velocities).max() < 0.05


def test_teach_and_correction_reach_the_learner(robots: Cluster) -> None:
    with robots.client(timeout_s=30) as session:
        x = np.array(latest_state(session, "sawyer").ee_position)
        s = np.linspace(0.0, 1.0, 50)[:, None]
        guide = x + s * np.array([0.0, 0.1, 0.03])
        taught = request(
            session,
            topics.robot_teach_key("sawyer"),
            TeachRequest(
                skill=SKILL,
                guide=Array.from_numpy(guide),
                duration=1.5,
                action="record",
            ),
            TeachResult,
            timeout=60,
        )
        assert taught.code == "success", taught.message
        assert taught.guide_rms_error < 0.01
        assert taught.refined_revision is None  # "record" sends nothing
        model = request(
            session, topics.MODEL, ModelRequest(name=SKILL), ModelReply, timeout=10
        )
        before = model.info.revision
        reply = request(
            session,
            topics.REPRODUCE,
            ReproduceRequest(
                skill=SKILL,
                robot="sawyer",
                execute=True,
                compliance=Compliance(stiffness=400.0),
                hand=ForceBump(
                    peak=12.0, direction=(0.0, 0.0, 1.0), center=1.0, width=0.2
                ),
                refine=True,
            ),
            ReproduceReply,
            timeout=60,
        )
        assert reply.result is not None
        assert reply.result.code == "success", reply.result.message
        assert reply.result.refined_revision == before + 1
        after = request(
            session, topics.MODEL, ModelRequest(name=SKILL), ModelReply, timeout=10
        )
        assert after.info.n_corrections == model.info.n_corrections + 1
        # The correction is applied when the skill is reproduced from that start.
        again = request(
            session,
            topics.REPRODUCE,
            ReproduceRequest(skill=SKILL, robot="sawyer", start=reply.start),
            ReproduceReply,
            timeout=30,
        )
        assert again.n_corrections == 1
        np.testing.assert_allclose(
            again.cartesian_path.to_numpy(),
            reply.result.corrected.to_numpy(),  # type: ignore[union-attr]
            atol=1e-3,
        )
        with pytest.raises(RemoteError, match="unknown robot 'ur5'"):
            request(
                session,
                topics.REPRODUCE,
                ReproduceRequest(skill=SKILL, robot="ur5"),
                ReproduceReply,
                timeout=10,
            )


def test_a_kinesthetic_correction_of_poses_turns_the_next_reproduction(
    robots: Cluster,
) -> None:
    from services.showcases.story_poses import pour_demos

    def angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.asarray(tlgc.quaternions.angle_between(a, b))

    positions, orientations = pour_demos()
    with robots.client(timeout_s=30) as session:
        learned = request(
            session,
            topics.LEARN,
            LearnRequest.from_arrays("loop-pour", positions, orientations=orientations),
            LearnReply,
            timeout=60,
        )
        assert learned.info.has_orientation
        ask = ReproduceRequest(skill="loop-pour", robot="sawyer", outside="clamp")
        dry = request(session, topics.REPRODUCE, ask, ReproduceReply, timeout=60)
        # The teacher pushes the tool up halfway through the pour, turning it.
        hand = ForceBump(
            peak=12.0, direction=(0.0, 0.0, 1.0), center=dry.duration / 2, width=0.3
        )
        reply = request(
            session,
            topics.REPRODUCE,
            ask.model_copy(
                update={
                    "execute": True,
                    "compliance": Compliance(stiffness=400.0),
                    "hand": hand,
                    "refine": True,
                }
            ),
            ReproduceReply,
            timeout=60,
        )
        result = reply.result
        assert result is not None
        assert result.code == "success", result.message
        assert result.refine_error == ""
        assert result.refined_revision == learned.info.revision + 1
        assert reply.orientations is not None
        assert result.corrected is not None
        assert result.corrected_orientations is not None
        played = reply.orientations.to_numpy()
        taught = result.corrected_orientations.to_numpy()
        turn = angles(played, taught)
        assert np.rad2deg(turn.max()) > 1.0  # the hand turned the tool by degrees
        # The learner keeps the pair with both orientations.
        model = request(
            session,
            topics.MODEL,
            ModelRequest(name="loop-pour"),
            ModelReply,
            timeout=10,
        )
        assert model.info.has_orientation
        (pair,) = model.corrections
        assert pair.original_orientations == reply.orientations
        assert pair.corrected_orientations == result.corrected_orientations
        # The next reproduction from that start holds the taught orientation
        # where the teacher turned the tool (beyond tlgc's default threshold, 1 %
        # of the largest turn) and the played-back one elsewhere.
        again = request(
            session,
            topics.REPRODUCE,
            ask.model_copy(update={"start": reply.start}),
            ReproduceReply,
            timeout=60,
        )
    assert (again.revision, again.n_corrections) == (result.refined_revision, 1)
    assert again.orientations is not None
    got = again.orientations.to_numpy()
    turned = turn > 0.01 * turn.max()
    assert 0 < turned.sum() < turned.size
    assert not turned[0]
    assert angles(got[turned], taught[turned]).max() < 1e-9
    assert angles(got[~turned], played[~turned]).max() < 1e-6
    np.testing.assert_allclose(
        again.cartesian_path.to_numpy(), result.corrected.to_numpy(), atol=1e-3
    )


@pytest.mark.parametrize("paper_data", [True, False], ids=["paper-set", "synthetic"])
def test_the_story_runs_end_to_end(
    cluster: Cluster, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, paper_data: bool
) -> None:
    import io

    import tlgc
    from services.showcases import story

    if paper_data and tlgc.data.paper_data_dir() is None:
        pytest.skip("the paper's datasets are absent")
    if not paper_data:
        # A user's fresh machine: the story learns synthetic reaches instead.
        monkeypatch.setattr(tlgc.data, "paper_data_dir", lambda: None)
    printed = io.StringIO()
    # An earlier run's store (here not even a database) does not carry over.
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "skills.sqlite3").write_bytes(b"an earlier run's")
    code = story.run(tmp_path / "out", listen=cluster.endpoint, out=printed)
    text = printed.getvalue()
    assert code == 0, text
    assert "): revision 1, " in text  # step 2: the skill learnt afresh
    steps = [line.split("] ")[1][:2] for line in text.splitlines() if "] " in line]
    numbered = list(dict.fromkeys(s for s in steps if s[0].isdigit()))
    assert numbered == ["1.", "2.", "3.", "3b", *(f"{i}." for i in range(4, 10))]
    assert text.count("] 3. ") == 2  # the Sawyer and the Jaco
    assert "executed path within" in text
    # The pour with the tool's orientation, on both arms, measured from the
    # published robot states: within 1 deg RMS and 3 deg max.
    pours = re.findall(
        r"(\w+): the pour \(6-D inverse kinematics\) executed within "
        r"([\d.]+) deg RMS, ([\d.]+) deg max",
        text,
    )
    assert sorted(robot for robot, _, _ in pours) == ["jaco", "sawyer"], text
    for _, rms, peak in pours:
        assert float(rms) <= 1.0
        assert float(peak) <= 3.0
    assert (tmp_path / "out" / "refined_skill.png").stat().st_size > 10_000
