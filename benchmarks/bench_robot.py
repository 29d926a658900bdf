"""Benchmark the robot loop: simulation speed, planning time, execution quality.

Run: ``.venv/bin/python benchmarks/bench_robot.py [--repeats N] [--quick] [--poses]``
(``--poses``: table 4 only).

Tables (markdown):

1. Simulated real-time factor at 1 kHz, per robot, in the same run: a bare
   Pinocchio loop (``aba`` + semi-implicit Euler, constant torque: the floor of a
   Python-driven simulation), ``sim_robot.Simulator.run`` with its
   computed-torque controller, and the driver's arm
   (:class:`services.robot_driver.arm.Arm`:
   the simulator and controller, executed in 10 ms chunks with recording and
   tolerance checks), also with a ``RobotState`` built every 10 ms.
2. Reproduce (tlgc), IK and time parameterization of a 1500-point skill:
   p50 / p90 over ``--repeats`` runs of :meth:`services.reproduction.Planner.plan`;
   then the same generalized to a moved landmark, for new landmarks and for the
   same landmarks again (the service keeps the generalized skill).
3. Per dataset and robot (the paper's five sets placed into each robot's box,
   two starts half-way out of the first section): the executed end-effector
   path against the reproduction (RMS / max distance), and the duration over
   toppra's time-optimal duration under the same velocity and acceleration
   limits.
4. Full poses, per robot: tlgc's synthetic skills with orientation
   (``tlgc.data.synthetic_poses``: ``pour`` tilts the tool by about 100 degrees,
   ``pick`` turns it about the vertical), the tool frame mounted on the flange
   as the arm holds it at its ready configuration, from the mean start pose and
   one half-way out (position and orientation). Measured from the recording:
   the executed joint states (the arm's 1 kHz recording) through Pinocchio's
   forward kinematics, not the driver's reported poses; against the reproduced
   poses: orientation RMS / max angle [deg]
   (:func:`sim_robot.path_smoothing.orientation_errors`, at the nearest point
   of the path), position RMS / max [mm], whether the trajectory held the joint
   limits (position, velocity, acceleration, jerk), and the duration over
   toppra's. The last column is the orientation error of the same positions
   planned by position IK alone (the skill learnt without orientations), what
   the arm did before 6-D IK.

Figures are from this machine (2 shared cores; runs differ by up to 2-3x).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation, Slerp

import sim_robot
import tlgc
from schemas.orientation import Quaternion
from schemas.reproduction import Generalization, ReproduceRequest
from schemas.robot import ExecuteRequest
from services.reproduction.generalized import GeneralizedModels
from services.reproduction.planner import Plan, Planner, Scene, trajectory_message
from services.robot_driver.arm import STATE_PERIOD_STEPS, Arm
from sim_robot import workspace
from sim_robot.moves import point_to_point
from sim_robot.path_smoothing import orientation_errors
from sim_robot.path_timing import path_distances, toppra_duration
from sim_robot.trajectory import TimedTrajectory

DT = sim_robot.DEFAULT_DT  # [s], the simulation step
ROBOTS = ("sawyer", "jaco")


def skill(name: str, robot: str) -> tlgc.GeneralizedCylinder:
    demos, trim = tlgc.data.load_paper_dataset(name)
    placed, _ = workspace.place_demos(demos, robot)
    return tlgc.encode(list(placed), trim=trim, cross_section="spline")


def synthetic_skill(robot: str) -> tlgc.GeneralizedCylinder:
    demos = tlgc.data.synthetic_demos(
        "arc", n_demos=4, n_points=1500, rng=np.random.default_rng(2)
    )
    placed, _ = workspace.place_demos(np.stack(demos), robot)
    return tlgc.encode(list(placed), cross_section="spline")


def half_way(model: tlgc.GeneralizedCylinder, n: int = 2) -> np.ndarray:
    theta = np.arange(n) * 2 * np.pi / n
    rho = model.sections.radius_at(np.zeros(n, dtype=np.intp), theta)
    frame = model.frames[0]
    return np.asarray(
        model.directrix[0]
        + (0.5 * rho * np.cos(theta))[:, None] * frame[:, 1]
        + (0.5 * rho * np.sin(theta))[:, None] * frame[:, 2]
    )


def start_request(
    model: tlgc.GeneralizedCylinder, robot: str, start: np.ndarray
) -> ReproduceRequest:
    return ReproduceRequest(
        skill="bench",
        robot=robot,
        start=(float(start[0]), float(start[1]), float(start[2])),
    )


def _loops(
    robot: sim_robot.Robot, q0: np.ndarray, tr: TimedTrajectory
) -> list[tuple[str, Callable[[], float]]]:
    """The loops to time; each runs once and returns the simulated time [s]."""
    n_steps = tr.times.size - 1
    model_pin, data = robot.model, robot.create_data()
    tau = pin.computeGeneralizedGravity(model_pin, data, q0).copy()
    req = ExecuteRequest(trajectory=trajectory_message(robot, tr))

    def bare() -> float:
        q, v = q0.copy(), np.zeros(robot.nv)
        for _ in range(n_steps):
            v = v + DT * pin.aba(model_pin, data, q, v, tau)
            q = q + DT * v
        return n_steps * DT

    def simulator() -> float:
        sim = sim_robot.Simulator(robot, q0)
        sim.run(tr.positions[1:], tr.velocities[1:], tr.accelerations[1:])
        return n_steps * DT

    def driver_arm(states: bool) -> Callable[[], float]:
        arm = Arm(robot, q0)
        goals = [arm.prepare_execute(req) for _ in range(64)]  # validated up front

        def run() -> float:
            arm.sim.reset(q0)
            arm.start(goals.pop())
            while True:
                outcome = arm.advance(STATE_PERIOD_STEPS)
                if states:
                    arm.state_message(1.0)
                if outcome is not None:
                    return outcome.duration

        return run

    return [
        ("bare Pinocchio loop (aba, constant torque)", bare),
        ("sim_robot.Simulator.run + computed torque", simulator),
        (
            "driver arm (services.robot_driver.arm.Arm): goal and settling",
            driver_arm(False),
        ),
        ("driver arm + a RobotState every 10 ms", driver_arm(True)),
    ]


def realtime_rows(
    planner: Planner,
    model_of: Callable[[str], tlgc.GeneralizedCylinder],
    repeats: int,
) -> list[str]:
    rows = []
    for name in ROBOTS:
        robot = planner.robot(name)
        model = model_of(name)
        arm = Arm(robot)
        plan = planner.plan(
            model, start_request(model, name, model.directrix[0]), arm.q
        )
        if plan.approach is not None:
            arm.run_to_end(
                arm.prepare_execute(
                    ExecuteRequest(trajectory=trajectory_message(robot, plan.approach))
                )
            )
        for label, fn in _loops(robot, arm.q, plan.trajectory):
            best_ratio, per_step = 0.0, 0.0
            for _ in range(repeats):
                start = time.perf_counter()
                simulated = fn()
                wall = time.perf_counter() - start
                if simulated / wall > best_ratio:
                    best_ratio, per_step = simulated / wall, wall / (simulated / DT)
            rows.append(
                f"| {name} | {label} | {1e6 * per_step:.1f} µs/step | "
                f"**{best_ratio:.0f}x** |"
            )
    return rows


def planning_case(
    planner: Planner,
    model_of: Callable[[str], tlgc.GeneralizedCylinder],
    name: str,
) -> tuple[tlgc.GeneralizedCylinder, np.ndarray, ReproduceRequest]:
    """The skill on robot ``name``, the arm at a start half-way out, its request."""
    model = model_of(name)
    start = half_way(model, 1)[0]
    robot = planner.robot(name)
    q = sim_robot.solve_ik(robot, start, np.array(workspace.READY[name]))
    return model, q, start_request(model, name, start)


def planning_rows(
    planner: Planner,
    model_of: Callable[[str], tlgc.GeneralizedCylinder],
    repeats: int,
) -> list[str]:
    """Plan from a start where the arm already is (the approach is timed apart)."""
    rows = []
    for name in ROBOTS:
        robot = planner.robot(name)
        model, q, req = planning_case(planner, model_of, name)
        planner.plan(model, req, q)  # warm-up
        parts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            plan = planner.plan(model, req, q)
            total = 1e3 * (time.perf_counter() - t0)
            parts.append((plan.reproduce_ms, plan.ik_ms, plan.timing_ms, total))
        assert plan.approach is None
        arr = np.array(parts)
        p50 = np.percentile(arr, 50, axis=0)
        p90 = np.percentile(arr, 90, axis=0)
        ready = np.array(workspace.READY[name])
        approach = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            point_to_point(
                ready, plan.trajectory.positions[0], sim_robot.limits_of(robot), DT
            )
            approach.append(1e3 * (time.perf_counter() - t0))
        rows.append(
            f"| {name} | {model.n_points} | {p50[0]:.1f} | {p50[1]:.1f} | "
            f"{p50[2]:.1f} | **{p50[3]:.1f}** | {p90[3]:.1f} | "
            f"{np.percentile(approach, 50):.1f} |"
        )
    return rows


def landmark_rows(
    planner: Planner,
    model_of: Callable[[str], tlgc.GeneralizedCylinder],
    repeats: int,
) -> list[str]:
    """Plan generalized to a moved landmark: new landmarks, then the same again.

    The box (the skill's end) moved 5 cm sideways. New landmarks generalize the
    skill (two landmarks: a similarity, so the generalized model shares the
    skill's blend factors, :mod:`tlgc._similar`); the same landmarks again reuse
    the generalized model (:mod:`services.reproduction.generalized`). The two kinds
    of request alternate, so the ratio compares calls of one run.
    """
    rows = []
    for name in ROBOTS:
        model, q, req = planning_case(planner, model_of, name)
        a, b = model.directrix[0], model.directrix[-1]
        scene = Scene(
            landmarks={"object": a, "box": b + np.array([0.0, 0.05, 0.0])},
            reference={"object": a, "box": b},
        )
        req = req.model_copy(update={"generalize": Generalization()})
        planner.plan(model, req, q, scene=scene)  # warm-up
        times: dict[str, list[tuple[float, float]]] = {"new": [], "same": []}
        for _ in range(repeats):
            for kind in ("new", "same"):
                if kind == "new":
                    planner.generalized = GeneralizedModels()
                t0 = time.perf_counter()
                plan = planner.plan(model, req, q, scene=scene)
                total = 1e3 * (time.perf_counter() - t0)
                times[kind].append((plan.reproduce_ms, total))
        new, same = (np.median(np.array(times[k]), axis=0) for k in ("new", "same"))
        rows.append(
            f"| {name} | {model.n_points} | {new[0]:.1f} | {new[1]:.1f} | "
            f"{same[0]:.1f} | **{same[1]:.1f}** | {new[1] / same[1]:.1f}x |"
        )
    return rows


def quality_rows(planner: Planner) -> list[str]:
    rows = []
    for dataset in tlgc.data.PAPER_DATASETS:
        for name in ROBOTS:
            robot = planner.robot(name)
            model = skill(dataset, name)
            arm = Arm(robot)
            for k, start in enumerate(half_way(model)):
                plan = planner.plan(model, start_request(model, name, start), arm.q)
                if plan.approach is not None:
                    arm.run_to_end(
                        arm.prepare_execute(
                            ExecuteRequest(
                                trajectory=trajectory_message(robot, plan.approach)
                            )
                        )
                    )
                goal = ExecuteRequest(
                    trajectory=trajectory_message(robot, plan.trajectory)
                )
                outcome = arm.run_to_end(arm.prepare_execute(goal))
                dist = path_distances(plan.path, arm.ee_path(outcome.q))
                tr = plan.trajectory
                reference = toppra_duration(
                    tr.positions[:: max(1, tr.times.size // 400)],
                    sim_robot.limits_of(robot),
                )
                rows.append(
                    f"| {dataset} | {name} | {k} | {outcome.code} | "
                    f"{1e3 * np.sqrt(np.mean(dist**2)):.2f} | {1e3 * dist.max():.2f} | "
                    f"{1e3 * plan.smoothing_deviation:.2f} | {tr.duration:.2f} | "
                    f"{reference:.2f} | **{tr.duration / reference:.2f}** |"
                )
    return rows


def pose_skill(
    kind: str, robot: sim_robot.Robot
) -> tuple[tlgc.GeneralizedCylinder, tlgc.GeneralizedCylinder]:
    """Return the skill learnt with and without orientations, placed for ``robot``.

    The synthetic tool frame is mounted on the flange: ``tool_R_ee`` makes the
    first demo's first orientation the arm's own at its ready configuration.
    """
    positions, orientations = tlgc.data.synthetic_poses(
        kind,  # type: ignore[arg-type]
        rng=np.random.default_rng(0),
    )
    ready = sim_robot.ee_pose(robot, np.array(workspace.READY[robot.name]))
    mount = Rotation.from_quat(orientations[0][0]).inv() * Rotation.from_matrix(
        ready[:3, :3]
    )
    mounted = [(Rotation.from_quat(o) * mount).as_quat() for o in orientations]
    placed, _ = workspace.place_demos(np.stack(positions), robot.name)
    return tlgc.encode(list(placed), orientations=mounted), tlgc.encode(list(placed))


def _executed(arm: Arm, robot: sim_robot.Robot, plan: Plan) -> tuple[str, np.ndarray]:
    """Run a plan's approach and skill; return the code and the joint recording."""
    approach = plan.approach
    if approach is not None:
        arm.run_to_end(
            arm.prepare_execute(
                ExecuteRequest(trajectory=trajectory_message(robot, approach))
            )
        )
    goal = ExecuteRequest(trajectory=trajectory_message(robot, plan.trajectory))
    outcome = arm.run_to_end(arm.prepare_execute(goal))
    return outcome.code, outcome.q


def _limits_held(robot: sim_robot.Robot, tr: TimedTrajectory) -> bool:
    jerk = np.diff(tr.accelerations, axis=0) / np.diff(tr.times)[:, None]
    slack = 1 + 1e-6
    return bool(
        (tr.positions >= robot.q_min).all()
        and (tr.positions <= robot.q_max).all()
        and (np.abs(tr.velocities) <= robot.v_max * slack).all()
        and (np.abs(tr.accelerations) <= robot.a_max * slack).all()
        and (np.abs(jerk) <= robot.j_max * slack).all()
    )


def pose_rows(planner: Planner) -> list[str]:
    rows = []
    for kind in ("pour", "pick"):
        for name in ROBOTS:
            robot = planner.robot(name)
            model, positions_only = pose_skill(kind, robot)
            assert model.orientations is not None
            # The mean start pose, and one half-way out in position and in
            # orientation (half-way from the mean to a demonstration's start).
            mean = tlgc.reproduce(model, model.directrix[0])
            assert isinstance(mean, tlgc.Poses)
            ends = Rotation.from_quat(
                [mean.orientations[0], model.orientations.demos[1][0]]
            )
            halfway_turn = Slerp([0.0, 1.0], ends)(0.5).as_quat()
            starts = {
                "mean": (model.directrix[0], None),
                "half-way": (half_way(model, 1)[0], halfway_turn),
            }
            for label, (start, turn) in starts.items():
                req = start_request(model, name, start)
                if turn is not None:
                    req = req.model_copy(
                        update={"start_orientation": Quaternion.from_xyzw(turn)}
                    )
                arm = Arm(robot)
                plan = planner.plan(model, req, arm.q)
                assert plan.orientations is not None
                code, q_rec = _executed(arm, robot, plan)
                # From the recording: forward kinematics of the executed joints.
                poses = np.array([sim_robot.ee_pose(robot, q) for q in q_rec])
                x_rec = poses[:, :3, 3]
                turns = Rotation.from_matrix(poses[:, :3, :3]).as_quat()
                angle = np.degrees(
                    orientation_errors(plan.path, plan.orientations, x_rec, turns)
                )
                dist = path_distances(plan.path, x_rec)
                tr = plan.trajectory
                reference = toppra_duration(
                    tr.positions[:: max(1, tr.times.size // 400)],
                    sim_robot.limits_of(robot),
                )
                plain = start_request(model, name, start)
                before = planner.plan(positions_only, plain, Arm(robot).q)
                arm_before = Arm(robot)
                _, q_before = _executed(arm_before, robot, before)
                poses_b = np.array([sim_robot.ee_pose(robot, q) for q in q_before])
                angle_b = np.degrees(
                    orientation_errors(
                        plan.path,
                        plan.orientations,
                        poses_b[:, :3, 3],
                        Rotation.from_matrix(poses_b[:, :3, :3]).as_quat(),
                    )
                )
                rows.append(
                    f"| {kind} | {name} | {label} | {code} | "
                    f"**{np.sqrt(np.mean(angle**2)):.3f}** | **{angle.max():.3f}** | "
                    f"{1e3 * np.sqrt(np.mean(dist**2)):.2f} | {1e3 * dist.max():.2f} | "
                    f"{'yes' if _limits_held(robot, tr) else 'NO'} | "
                    f"{tr.duration:.2f} | {reference:.2f} | "
                    f"**{tr.duration / reference:.2f}** | {plan.ik_ms:.0f} | "
                    f"{before.ik_ms:.0f} | {np.sqrt(np.mean(angle_b**2)):.1f} / "
                    f"{angle_b.max():.1f} |"
                )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument(
        "--poses", action="store_true", help="only table 4, the full poses"
    )
    args = parser.parse_args()
    repeats = 5 if args.quick else args.repeats
    have_data = tlgc.data.paper_data_dir() is not None
    planner = Planner()

    def model_of(robot: str) -> tlgc.GeneralizedCylinder:
        return skill("pick_place", robot) if have_data else synthetic_skill(robot)

    load = os.getloadavg()[0]
    print(
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} "
        f"cores, Python {platform.python_version()}, load average {load:.2f}; "
        f"skill {'pick_place (paper)' if have_data else 'synthetic arc'}."
    )
    if not args.poses:
        print()
        print("| robot | loop | per step | real-time factor |")
        print("|---|---|---|---|")
        for row in realtime_rows(planner, model_of, max(3, repeats // 5)):
            print(row)
        print()
        print(
            "| robot | points | reproduce ms (p50) | IK ms (p50) | timing ms (p50) | "
            "total ms (p50) | total ms (p90) | approach ms (p50, ruckig, when needed) |"
        )
        print("|---|---|---|---|---|---|---|---|")
        for row in planning_rows(planner, model_of, repeats):
            print(row)
        print()
        print(
            "| robot | points | new landmarks: reproduce ms (p50) | total ms (p50) | "
            "same landmarks again: reproduce ms (p50) | total ms (p50) | ratio |"
        )
        print("|---|---|---|---|---|---|---|")
        for row in landmark_rows(planner, model_of, repeats):
            print(row)
    print()
    print(
        "| skill | robot | start | code | orientation RMS deg | orientation max deg "
        "| position RMS mm | position max mm | limits held | duration s | "
        "toppra T0 s | ratio | pose IK ms | position IK ms | position IK alone: "
        "orientation RMS / max deg |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for row in pose_rows(planner):
        print(row)
    if args.poses:
        return
    if not have_data:
        print("\n(the paper's datasets are absent: no quality table)")
        return
    print()
    print(
        "| dataset | robot | start | code | path RMS mm | path max mm | smoothing mm | "
        "duration s | toppra T0 s | ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for row in quality_rows(planner):
        print(row)


if __name__ == "__main__":
    main()
