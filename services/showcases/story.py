"""The story: the whole system on this machine, from teaching to a refined skill.

:func:`run` starts the router, the learner, a driver for the simulated Sawyer
and one for the Jaco, and the reproduction service (separate processes on a
free loopback port, :class:`services.launcher.system.System`), then:

1. teaches a skill: the paper's pick-and-place demonstrations (synthetic
   reaches where the datasets are absent), placed into the box both arms
   reach (:data:`sim_robot.workspace.COMMON_BOX`), and one more demonstration
   recorded kinesthetically on the Sawyer (a scripted hand guides the
   compliant arm);
2. reproduces it on the Sawyer and on the Jaco, from where each end effector
   is, and executes it there; then learns a pour with the tool's orientation
   and executes it on both arms by 6-D inverse kinematics
   (:mod:`services.showcases.story_poses`);
3. starts the perception scenario: the box moves and an obstacle drops onto the
   skill's way;
4. reproduces again, generalized to the moved box and around the obstacle;
5. applies a kinesthetic correction: a compliant execution during which the
   scripted hand pushes the arm further from the obstacle, sent to the
   learner as a correction pair;
6. shows the refined skill (``refined_skill.png``) and stops everything.

Each step prints what happened, with the measured errors. ``tlgc demo`` runs it
after the core walkthrough (:mod:`services.showcases.main_job`).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Final

import numpy as np

import tlgc
from schemas import topics
from schemas.base import Array
from schemas.reproduction import Generalization, ReproduceReply, ReproduceRequest
from schemas.robot import Compliance, ForceBump, TeachRequest, TeachResult
from schemas.skills import (
    EncodeOptions,
    LearnReply,
    LearnRequest,
    ModelReply,
    ModelRequest,
)
from schemas.vocabulary import ROBOT_MODELS
from schemas.world import Landmark, LandmarkSet, ObstacleSet
from services.common.config import free_port
from services.common.settings import ServiceSettings
from services.common.transport import open_client, request, subscribe
from services.launcher.system import System
from services.showcases.story_poses import pour_on_both_arms
from services.showcases.story_setup import (
    StoryFailed,
    fresh_store,
    perception_process,
    scenario_file,
    skill_demos,
    story_start,
)
from sim_robot.path_smoothing import path_distances

SKILL: Final = "pick_place"


TIME_SCALE: Final = 10.0  # simulated seconds per wall second while executing


REQUEST_TIMEOUT_S: Final = 120.0


# The scripted teacher's hand of the correction: a push of about 4 cm.
CORRECTION_STIFFNESS: Final = 400.0  # [N/m]


CORRECTION_PEAK: Final = 16.0  # [N]


CLEARANCE: Final = 0.01  # [m] asked of the reproduction around the obstacle


def _mm(x: float | None) -> str:
    return "n/a" if x is None else f"{1e3 * x:.2f} mm"


def _execution_line(reply: ReproduceReply) -> str:
    result = reply.result
    if result is None:
        return "not executed"
    ratio = reply.duration / max(reply.time_optimal_duration, 1e-9)
    approach = (
        f"approach {reply.approach_result.duration:.2f} s, "
        if reply.approach_result is not None
        else ""
    )
    tracking = result.tracking
    joint = f"{1e3 * tracking.joint_max_error:.2f} mrad" if tracking else "n/a"
    return (
        f"{result.code}; {approach}skill {reply.duration:.2f} s = {ratio:.2f} x "
        f"toppra's time-optimal {reply.time_optimal_duration:.2f} s "
        f"(in {result.wall_time:.2f} s wall); executed path within "
        f"{_mm(reply.path_rms_error)} RMS, {_mm(reply.path_max_error)} max of the "
        f"reproduction; joint tracking {joint} max; plan "
        f"{reply.reproduce_ms + reply.ik_ms + reply.timing_ms:.0f} ms"
    )


def _check(reply: ReproduceReply, what: str) -> None:
    if reply.result is None or reply.result.code != "success":
        code = reply.result.code if reply.result else "no result"
        message = reply.result.message if reply.result else ""
        raise StoryFailed(f"{what}: {code} {message}")


def run(
    out_dir: str | Path = "out",
    *,
    listen: str | None = None,
    out: IO[str] = sys.stdout,
    time_scale: float = TIME_SCALE,
) -> int:
    """Run the story; return 0 on success, 1 if a step failed.

    Parameters
    ----------
    out_dir : str or Path
        Receives the learner's store (a fresh one each run), the processes'
        log (appended to), the perception scenario, the recording and
        ``refined_skill.png``.
    listen : str, optional
        Router endpoint; default a free port on 127.0.0.1.
    out : file
        Where the steps are printed.
    time_scale : float
        The drivers' simulated seconds per wall second while executing.
    """
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    listen = listen or f"tcp/127.0.0.1:{free_port()}"
    scale = f"{time_scale:g}"
    recording = folder / "session.mcap"
    store = folder / "skills.sqlite3"
    services = {
        # The recorder starts first and stops last, so it sees every message.
        "recorder": [str(recording)],
        "learner": ["--store", str(store)],
        "robot_driver.sawyer": ["--robot", "sawyer", "--time-scale", scale],
        "robot_driver.jaco": ["--robot", "jaco", "--time-scale", scale],
        "reproduction": [],
    }
    started = time.monotonic()

    def say(text: str) -> None:
        out.write(f"[{time.monotonic() - started:5.1f} s] {text}\n")
        out.flush()

    try:
        fresh_store(store)
    except StoryFailed as exc:
        say(f"FAILED: {exc}")
        return 1
    with (folder / "processes.log").open("ab") as log:
        system = System(
            listen=listen,
            services=services,
            log_level="WARNING",
            stdout=log,
            stderr=log,
        )
        try:
            system.start(timeout=60.0)
            pids = ", ".join(
                f"{c.service} {c.process.pid}" for c in system.children if c.process
            )
            say(f"1. started the system on {system.endpoint}: {pids}")
            _story(system.endpoint, folder, log, say)
        except StoryFailed as exc:
            say(f"FAILED: {exc}")
            return 1
        finally:
            system.stop()
    from services.recordings.summary import summarize

    summary = summarize(recording)
    trajectories = ", ".join(
        f"{r} {n}" for r, n in sorted(summary.trajectories.items())
    )
    say(
        f"9. stopped every process; the session is recorded in {recording} "
        f"({summary.messages} messages on {len(summary.channels)} channels over "
        f"{summary.duration_s:.1f} s; trajectories executed: {trajectories}): "
        f"`tlgc inspect {recording}` summarizes it, Foxglove shows it"
    )
    return 0


def _story(
    endpoint: str,
    folder: Path,
    log: IO[bytes],
    say: Callable[[str], None],
) -> None:
    settings = ServiceSettings(router=endpoint, timeout_s=30.0)
    with open_client(settings) as session:

        def reproduce(**fields: object) -> ReproduceReply:
            req = ReproduceRequest(skill=SKILL, **fields)  # type: ignore[arg-type]
            return request(
                session,
                topics.REPRODUCE,
                req,
                ReproduceReply,
                timeout=REQUEST_TIMEOUT_S,
            )

        # --- 2. teach ---------------------------------------------------------
        demos, trim, label = skill_demos()
        learned = request(
            session,
            topics.LEARN,
            LearnRequest.from_arrays(SKILL, demos, options=EncodeOptions(trim=trim)),
            LearnReply,
            timeout=REQUEST_TIMEOUT_S,
        )
        info = learned.info
        say(
            f"2. learned {SKILL!r} from {len(demos)} demonstrations ({label}, placed "
            f"into the box both arms reach): revision {info.revision}, "
            f"{info.n_points} points, encoded in {learned.encode_s:.2f} s"
        )
        guide = demos[1][trim[0] : len(demos[1]) - trim[1] : 4]
        taught = request(
            session,
            topics.robot_teach_key("sawyer"),
            TeachRequest(
                skill=SKILL,
                guide=Array.from_numpy(np.ascontiguousarray(guide)),
                duration=4.0,
                base_revision=info.revision,
            ),
            TeachResult,
            timeout=REQUEST_TIMEOUT_S,
        )
        if taught.code != "success" or taught.refined_revision is None:
            raise StoryFailed(
                f"kinesthetic demonstration: {taught.code} {taught.message} "
                f"{taught.refine_error}"
            )
        say(
            f"   recorded a kinesthetic demonstration on the Sawyer (the scripted "
            f"hand guided the compliant arm along demo 1 in 4 s): within "
            f"{_mm(taught.guide_rms_error)} RMS, {_mm(taught.guide_max_error)} max "
            f"of the guide; the learner added it: revision {taught.refined_revision}"
        )

        # --- 3. reproduce on both arms ----------------------------------------
        for robot in ROBOT_MODELS:
            reply = reproduce(robot=robot, execute=True)
            _check(reply, f"reproduction on the {robot}")
            x, y, z = reply.start
            say(
                f"3. {robot}: reproduced revision {reply.revision} from its end "
                f"effector (clamped onto the first section at ({x:.3f}, {y:.3f}, "
                f"{z:.3f}) m): {_execution_line(reply)}"
            )

        pour_on_both_arms(session, say)

        # --- 4. perception ----------------------------------------------------
        model_reply = request(
            session, topics.MODEL, ModelRequest(name=SKILL), ModelReply, timeout=30.0
        )
        model = tlgc.model_from_bytes(model_reply.model)
        scenario = folder / "story_scenario.json"
        start = story_start(model)
        x0 = (float(start[0]), float(start[1]), float(start[2]))
        marks, radius = scenario_file(scenario, model, start)
        moved_seen = threading.Event()
        obstacle_seen = threading.Event()
        last: dict[str, object] = {}

        def on_landmarks(msg: LandmarkSet) -> None:
            box = next((lm for lm in msg.landmarks if lm.name == "box"), None)
            if box and np.allclose(box.position, marks["box_moved"], atol=1e-6):
                moved_seen.set()

        def on_obstacles(msg: ObstacleSet) -> None:
            if msg.obstacles:
                last["obstacles"] = msg
                obstacle_seen.set()

        subs = [
            subscribe(session, topics.LANDMARKS, LandmarkSet, on_landmarks),
            subscribe(session, topics.OBSTACLES, ObstacleSet, on_obstacles),
        ]
        with perception_process(endpoint, scenario, log) as pid:
            if not (moved_seen.wait(20.0) and obstacle_seen.wait(20.0)):
                raise StoryFailed("perception did not report the scenario's events")
            for sub in subs:
                sub.undeclare()  # type: ignore[no-untyped-call]
            shift = np.linalg.norm(marks["box_moved"] - marks["box"])
            say(
                f"4. perception (pid {pid}) reports the box moved by "
                f"{1e3 * shift:.0f} mm and an obstacle 'dropped' (a 64-point cloud, "
                f"radius {1e3 * radius:.0f} mm) on the skill's way"
            )

            # --- 5. reproduce in the new scene ------------------------------------
            source = [
                Landmark(name=n, position=tuple(marks[n].tolist()))  # type: ignore[arg-type]
                for n in ("object", "box")
            ]
            reply = reproduce(
                robot="sawyer",
                start=x0,
                generalize=Generalization(source=source),
                # 10 mm, or the obstacle's radius where the skill is narrower.
                clearance=min(CLEARANCE, radius),
                execute=True,
            )
            _check(reply, "the generalized reproduction")
            executed = reply.result.executed_path.to_numpy()  # type: ignore[union-attr]
            sphere = tlgc.bounding_sphere(
                last["obstacles"].obstacles[0].geometry.points.to_numpy()  # type: ignore[attr-defined]
            )
            clearance = float(np.min(sphere.distance(executed)))
            end_error = float(
                np.linalg.norm(reply.cartesian_path.to_numpy()[-1] - marks["box_moved"])
            )
            say(
                f"5. sawyer, generalized to the moved "
                f"{', '.join(reply.moved_landmarks)} "
                f"(the directrix meets it within {_mm(reply.landmark_error)}; the "
                f"reproduction ends {_mm(end_error)} from it) and around "
                f"{', '.join(reply.obstacles)} (planned clearance "
                f"{_mm(reply.min_clearance)}, executed {_mm(clearance)}): "
                f"{_execution_line(reply)}"
            )

            # --- 6. kinesthetic correction ----------------------------------------
            duration = reply.duration
            # The teacher pushes the arm further from the obstacle, at its height.
            avoided = reply.cartesian_path.to_numpy()
            nearest = avoided[int(np.argmin(sphere.distance(avoided)))]
            away = nearest - sphere.center
            push = tuple(float(c) for c in away / np.linalg.norm(away))
            t_near = float(
                reply.path_times.to_numpy()[int(np.argmin(sphere.distance(avoided)))]
            )
            corrected = reproduce(
                robot="sawyer",
                start=x0,
                generalize=Generalization(source=source),
                # 10 mm, or the obstacle's radius where the skill is narrower.
                clearance=min(CLEARANCE, radius),
                execute=True,
                compliance=Compliance(stiffness=CORRECTION_STIFFNESS),
                hand=ForceBump(
                    peak=CORRECTION_PEAK,
                    direction=push,  # type: ignore[arg-type]
                    center=t_near,
                    width=0.12 * duration,
                ),
                refine=True,
            )
            result = corrected.result
            if result is None or result.corrected is None:
                raise StoryFailed("the correction was not recorded")
            if result.refined_revision is None:
                raise StoryFailed(
                    f"the learner refused the correction: {result.refine_error}"
                )
            original = corrected.cartesian_path.to_numpy()
            pushed = result.corrected.to_numpy()
            lift = pushed - original
            say(
                f"6. kinesthetic correction on the Sawyer: compliant "
                f"({CORRECTION_STIFFNESS:g} N/m) while the scripted hand pushed it "
                f"further from the obstacle ({CORRECTION_PEAK:g} N pulse): the path "
                f"moved by up to {1e3 * float(np.linalg.norm(lift, axis=1).max()):.1f}"
                f" mm; sent as a correction pair, the learner made revision "
                f"{result.refined_revision}"
            )

            # --- 7. the refined skill ---------------------------------------------
            refined = reproduce(
                robot="sawyer",
                start=x0,
                generalize=Generalization(source=source),
                clearance=min(CLEARANCE, radius),
            )
            path = refined.cartesian_path.to_numpy()
            gap = np.linalg.norm(path - pushed, axis=1)
            dist = path_distances(path, pushed)
            say(
                f"7. the refined skill (revision {refined.revision}, "
                f"{refined.n_corrections} correction) from the same start follows the "
                f"corrected path within {_mm(float(np.sqrt(np.mean(dist**2))))} RMS "
                f"(point to point {_mm(float(gap.max()))} max), up to "
                f"{1e3 * float(np.linalg.norm(path - original, axis=1).max()):.1f} mm "
                "from the uncorrected one"
            )
    from services.scene.figures import plot_skill

    shown = tlgc.generalize(
        model,
        np.stack((marks["object"], marks["box"])),
        np.stack((marks["object"], marks["box_moved"])),
    )
    png = plot_skill(
        shown,
        folder / "refined_skill.png",
        reproductions=[original, pushed, path],
        labels=["reproduction", "kinesthetic correction", "refined skill"],
        title=f"{SKILL}: reproduction, kinesthetic correction, refined skill",
        obstacles=[(sphere.center, sphere.radius)],
    )
    say(
        "8. drew the generalized skill with the reproduction, the correction and "
        f"the refined reproduction: {png}"
    )


def main() -> int:
    """Run the story into ``out/`` (``python -m services.showcases.story``)."""
    return run("out")


if __name__ == "__main__":
    sys.exit(main())
