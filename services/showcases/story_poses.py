"""The story's full-pose step: a pour, learnt with the tool's orientation, on both arms.

The demonstrations are :func:`tlgc.data.synthetic_poses` ``"pour"`` (the tool
tilts by about 100 degrees as it arrives), placed into the box both arms reach.
Their tool frame is the Jaco's flange at its ready pose (``tool_R_flange`` =
identity there), a tool orientation both arms can hold over the whole pour.
Each arm reproduces the skill from where its end effector is, with its own
orientation there clamped into the demonstrated spread, and executes it. The
executed orientation is measured from outside: from the ``RobotState`` messages
the driver publishes during the execution (``ee_orientation``, scalar-last
``x, y, z, w``), each compared with the reproduced orientation at the nearest
point of the reproduced path.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, Final

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

import sim_robot
import tlgc
from schemas import topics
from schemas.reproduction import ReproduceReply, ReproduceRequest
from schemas.robot import RobotState
from schemas.skills import LearnReply, LearnRequest
from schemas.vocabulary import ROBOT_MODELS
from services.common.transport import request, subscribe
from services.showcases.story_setup import StoryFailed
from sim_robot import workspace
from sim_robot.path_smoothing import orientation_errors, path_distances

FloatArray = npt.NDArray[np.float64]

SKILL: Final = "pour"
REQUEST_TIMEOUT_S: Final = 120.0


def pour_demos() -> tuple[list[FloatArray], list[FloatArray]]:
    """Return the pour's positions (placed into the common box) and orientations."""
    positions, orientations = tlgc.data.synthetic_poses(
        "pour", n_points=300, rng=np.random.default_rng(2018)
    )
    jaco = sim_robot.load_robot("jaco")
    ready = sim_robot.ee_pose(jaco, np.array(workspace.READY["jaco"]))
    mount = Rotation.from_quat(orientations[0][0]).inv() * Rotation.from_matrix(
        ready[:3, :3]
    )
    turned = [(Rotation.from_quat(q) * mount).as_quat() for q in orientations]
    placed, _ = workspace.place_demos(np.stack(positions), "common")
    return list(placed), turned


def _executed_orientation_errors(
    reply: ReproduceReply, states: list[RobotState]
) -> FloatArray:
    """Angle [rad] of each executing state's orientation from the reproduced one."""
    path = reply.cartesian_path.to_numpy()
    assert reply.orientations is not None
    planned = reply.orientations.to_numpy()
    seen = [s for s in states if s.mode == "executing" and s.goal_id == SKILL]
    if not seen:
        raise StoryFailed("no robot state was published during the pour")
    where = np.array([s.ee_position for s in seen])
    turns = np.array([s.ee_orientation.xyzw for s in seen])
    return orientation_errors(path, planned, where, turns)


def pour_on_both_arms(session: Any, say: Callable[[str], None]) -> None:
    """Learn the pour with orientations, reproduce and execute it on both arms."""
    positions, orientations = pour_demos()
    learned = request(
        session,
        topics.LEARN,
        LearnRequest.from_arrays(SKILL, positions, orientations=orientations),
        LearnReply,
        timeout=REQUEST_TIMEOUT_S,
    )
    say(
        f"3b. learned {SKILL!r} with the tool's orientation from {len(positions)} "
        f"demonstrations (synthetic: the tool tilts by about 100 degrees as it "
        f"arrives): revision {learned.info.revision}, has orientation "
        f"{learned.info.has_orientation}"
    )
    for robot in ROBOT_MODELS:
        states: list[RobotState] = []
        lock = threading.Lock()

        def keep(
            msg: RobotState,
            box: list[RobotState] = states,
            guard: threading.Lock = lock,
        ) -> None:
            with guard:
                box.append(msg)

        sub = subscribe(session, topics.robot_state_key(robot), RobotState, keep)
        try:
            reply = request(
                session,
                topics.REPRODUCE,
                ReproduceRequest(
                    skill=SKILL, robot=robot, execute=True, outside="clamp"
                ),
                ReproduceReply,
                timeout=REQUEST_TIMEOUT_S,
            )
        finally:
            sub.undeclare()  # type: ignore[no-untyped-call]
        if reply.result is None or reply.result.code != "success":
            code = reply.result.code if reply.result else "no result"
            raise StoryFailed(f"the pour on the {robot}: {code}")
        with lock:
            angles = np.rad2deg(_executed_orientation_errors(reply, states))
        executed = reply.result.executed_path
        dist = (
            path_distances(reply.cartesian_path.to_numpy(), executed.to_numpy())
            if executed is not None
            else np.zeros(1)
        )
        say(
            f"    {robot}: the pour (6-D inverse kinematics) executed within "
            f"{float(np.sqrt(np.mean(angles**2))):.2f} deg RMS, "
            f"{float(angles.max()):.2f} deg max of the reproduced orientation "
            f"({len(angles)} published states) and "
            f"{1e3 * float(np.sqrt(np.mean(dist**2))):.2f} mm RMS of its path; "
            f"{reply.duration:.2f} s = "
            f"{reply.duration / max(reply.time_optimal_duration, 1e-9):.2f} x "
            "toppra's time-optimal"
        )
