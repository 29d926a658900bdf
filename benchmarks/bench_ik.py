"""Benchmark 6-D (pose) inverse kinematics against position IK; print a markdown table.

Run: ``.venv/bin/python benchmarks/bench_ik.py [--repeats N] [--n-points N]``.

Rows, for each arm (Jaco 6-DOF, Sawyer 7-DOF):

* a pose path: the end-effector poses along the forward kinematics of a smooth
  joint motion (about 1 rad per joint), ``--n-points`` of them, solved from its
  first configuration by ``sim_robot.solve_ik_path`` (positions only) and by
  ``sim_robot.pose_ik.solve_pose_ik_path`` (positions and orientations; the
  Sawyer with and without its null-space pull away from the limits): time per
  point, the largest position and orientation errors against the poses (for the
  position solver the orientation it happened to find), the largest joint step,
  and the nearest joint limit along the path in half ranges (1 = every joint at
  mid-range, 0 = one at a limit);
* single poses: 20 random reachable targets (FK of random configurations near
  the seed) solved from the same seed by ``solve_ik`` and ``solve_pose_ik``.

Each time is the best of ``--repeats`` runs: the machine is shared and noisy, the
minimum is the least disturbed run. Accuracy figures do not depend on the run.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

import sim_robot
from sim_robot.pose_ik import PoseIKOptions, solve_pose_ik, solve_pose_ik_path

# Jaco's home points straight up (singular); start its path from a bent pose.
JACO_READY = np.array([0.0, 3.6, 1.9, 0.0, 2.3, 0.0])
N_SINGLE = 20

Row = tuple[str, str, str]


def best(fn: Callable[[], object], repeats: int) -> float:
    """Return the smallest wall time [s] of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def poses_of(robot: sim_robot.Robot, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return positions (n, 3) [m] and quaternions (n, 4) xyzw along a joint path."""
    world_T_ee = np.array([sim_robot.ee_pose(robot, q) for q in path])
    return world_T_ee[:, :3, 3], Rotation.from_matrix(world_T_ee[:, :3, :3]).as_quat()


def accuracy(
    robot: sim_robot.Robot,
    path: np.ndarray,
    positions: np.ndarray,
    orientations: np.ndarray,
) -> str:
    """Describe a joint path's errors against the poses, its steps and margin."""
    reached_x, reached_q = poses_of(robot, path)
    dx = np.linalg.norm(reached_x - positions, axis=1).max()
    angle = (
        (Rotation.from_quat(reached_q).inv() * Rotation.from_quat(orientations))
        .magnitude()
        .max()
    )
    step = np.abs(np.diff(path, axis=0)).max() if len(path) > 1 else 0.0
    half = (robot.q_max - robot.q_min) / 2.0
    margin = (1.0 - np.abs(path - (robot.q_min + half)) / half).min()
    return (
        f"max error {dx * 1e3:.4f} mm, {np.degrees(angle):.3g}°; "
        f"max joint step {step * 1e3:.1f} mrad; nearest limit {margin:.3f}"
    )


def bench_path(robot: sim_robot.Robot, n_points: int, repeats: int) -> list[Row]:
    q0 = JACO_READY if robot.name == "jaco" else robot.q_home.copy()
    s = np.linspace(0.0, 1.0, n_points)[:, None]
    generator = np.clip(
        q0 + np.sin(np.pi * s) * np.linspace(0.9, -0.9, robot.nq),
        robot.q_min,
        robot.q_max,
    )
    positions, orientations = poses_of(robot, generator)
    solvers: list[tuple[str, Callable[[], np.ndarray]]] = [
        (
            "`solve_ik_path` (position)",
            lambda: sim_robot.solve_ik_path(robot, positions, q0),
        ),
        (
            "`solve_pose_ik_path` (pose)",
            lambda: solve_pose_ik_path(robot, positions, orientations, q0),
        ),
    ]
    if robot.nv > 6:
        no_pull = PoseIKOptions(null_gain=0.0)
        solvers.append(
            (
                "`solve_pose_ik_path`, no null-space pull",
                lambda: solve_pose_ik_path(robot, positions, orientations, q0, no_pull),
            )
        )
    rows = []
    for label, solve in solvers:
        wall = best(solve, repeats)
        rows.append(
            (
                f"{robot.name}: {label}, {n_points} points",
                f"{wall * 1e3:.1f} ms ({wall / n_points * 1e6:.0f} µs/point)",
                accuracy(robot, solve(), positions, orientations),
            )
        )
    return rows


def bench_single(robot: sim_robot.Robot, repeats: int) -> list[Row]:
    seed = JACO_READY if robot.name == "jaco" else robot.q_home.copy()
    rng = np.random.default_rng(7)
    targets = np.clip(
        seed + rng.uniform(-0.6, 0.6, (N_SINGLE, robot.nq)), robot.q_min, robot.q_max
    )
    positions, orientations = poses_of(robot, targets)

    def position_only() -> np.ndarray:
        return np.array([sim_robot.solve_ik(robot, x, seed) for x in positions])

    def pose() -> np.ndarray:
        return np.array(
            [
                solve_pose_ik(robot, x, o, seed)
                for x, o in zip(positions, orientations, strict=True)
            ]
        )

    rows = []
    for label, solve in (("`solve_ik`", position_only), ("`solve_pose_ik`", pose)):
        wall = best(solve, repeats)
        solutions = solve()
        reached_x, reached_q = poses_of(robot, solutions)
        angle = (
            Rotation.from_quat(reached_q).inv() * Rotation.from_quat(orientations)
        ).magnitude()
        half = (robot.q_max - robot.q_min) / 2.0
        margins = (1.0 - np.abs(solutions - (robot.q_min + half)) / half).min(axis=1)
        rows.append(
            (
                f"{robot.name}: {label}, {N_SINGLE} random poses from one seed",
                f"{wall / N_SINGLE * 1e3:.2f} ms/pose",
                f"max error "
                f"{np.linalg.norm(reached_x - positions, axis=1).max() * 1e3:.4f} mm, "
                f"{np.degrees(angle.max()):.3g}°; nearest limit {margins.mean():.3f} "
                "on average",
            )
        )
    return rows


def cpu_name() -> str:
    """Return the CPU model (platform.processor() is often empty on Linux)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            for line in info:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--n-points", type=int, default=500)
    args = parser.parse_args()
    rows: list[Row] = []
    for name in sim_robot.ROBOTS:
        robot = sim_robot.load_robot(name)  # type: ignore[arg-type]
        rows.extend(bench_path(robot, args.n_points, args.repeats))
        rows.extend(bench_single(robot, args.repeats))
    machine = (
        f"{cpu_name()}, {os.cpu_count()} cores (nproc), Python "
        f"{platform.python_version()}, pin {pin.__version__}, load average "
        f"{os.getloadavg()[0]:.2f}"
    )
    print(f"Machine: {machine}; best of {args.repeats} runs.\n")
    print("| what | time | result |")
    print("|---|---|---|")
    for what, wall, result in rows:
        print(f"| {what} | {wall} | {result} |")


if __name__ == "__main__":
    main()
