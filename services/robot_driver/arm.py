"""The simulated arm of a robot driver: it holds position and steps its goals.

A goal (:class:`~services.robot_driver.goals.GoalSpec`) runs in three phases:
track its reference, then (after a cancel or a path-tolerance violation) follow a
jerk-limited stop, then settle at the end; its result is an
:class:`~services.robot_driver.progress.Outcome`. Joint vectors are in the robot's
joint order, ``q`` [rad], ``v`` [rad/s]; the arm steps at ``dt``.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

import sim_robot
from schemas.orientation import Quaternion
from schemas.robot import ExecuteRequest, RobotState, TeachRequest
from services.robot_driver.goals import GoalSpec, Reference, execute_spec, teach_spec
from services.robot_driver.hand import Guide, guide_force
from services.robot_driver.progress import Outcome, Run, outcome_of
from sim_robot import workspace
from sim_robot.dynamics import DEFAULT_DT
from sim_robot.exceptions import TimingError
from sim_robot.limits import limits_of
from sim_robot.moves import stop_trajectory
from sim_robot.rotations import quaternion_xyzw

FloatArray = npt.NDArray[np.float64]


# The driver's state period, in simulation steps: the loop simulates this many
# steps between two RobotState messages (10 ms at the 1 ms step).
STATE_PERIOD_STEPS: Final = 10


SETTLED_VELOCITY: Final = 0.02  # [rad/s]: "at rest" when settling


class Arm:
    """A simulated arm that holds position and executes goals, chunk by chunk.

    Not thread-safe: one thread (the driver's loop, or a test) calls
    :meth:`advance`; :meth:`cancel` may be called from any thread.

    Parameters
    ----------
    robot : sim_robot.Robot
    q0 : array-like, shape (nq,), optional
        Initial positions; the ready configuration of :mod:`sim_robot.workspace`
        if the robot has one, else its home.
    dt : float
        Simulation step [s].
    """

    def __init__(
        self,
        robot: sim_robot.Robot,
        q0: npt.ArrayLike | None = None,
        dt: float = DEFAULT_DT,
    ) -> None:
        if q0 is None:
            q0 = workspace.READY.get(robot.name, tuple(robot.q_home.tolist()))
        self.robot = robot
        self.dt = dt
        self.sim = sim_robot.Simulator(robot, q0, dt=dt)
        self.sim_time = 0.0
        self.stop_limits = limits_of(robot, positions=False)
        self._run: Run | None = None
        self._hold = np.array(self.sim.state.q)
        self._cancel = threading.Event()
        self._data = robot.create_data()

    # --- state ---------------------------------------------------------------

    @property
    def q(self) -> FloatArray:
        """Current joint positions [rad]."""
        return np.array(self.sim.state.q)

    @property
    def v(self) -> FloatArray:
        """Current joint velocities [rad/s]."""
        return np.array(self.sim.state.v)

    @property
    def goal(self) -> GoalSpec | None:
        """The running goal, or None."""
        return None if self._run is None else self._run.spec

    @property
    def busy(self) -> bool:
        """True while a goal runs."""
        return self._run is not None

    def state_message(self, time_scale: float, seq: int | None = None) -> RobotState:
        """Return the current :class:`RobotState` (numbered ``seq``)."""
        pose = self.sim.ee_pose()
        run = self._run
        if run is None:
            mode: Literal["idle", "executing", "stopping", "teaching"] = "idle"
        elif run.progress.phase == "stop":
            mode = "stopping"
        elif run.spec.kind == "teach":
            mode = "teaching"
        else:
            mode = "executing"
        state = self.sim.state
        return RobotState(
            robot=self.robot.name,
            stamp_ns=time.time_ns(),
            sim_time=self.sim_time,
            joint_names=list(self.robot.joint_names),
            positions=state.q.tolist(),
            velocities=state.v.tolist(),
            effort=self.sim.last_tau.tolist(),
            ee_position=(float(pose[0, 3]), float(pose[1, 3]), float(pose[2, 3])),
            ee_orientation=Quaternion.from_xyzw(quaternion_xyzw(pose[:3, :3])),
            mode=mode,
            goal_id=run.spec.goal_id if run else "",
            progress=run.fraction_done if run else 0.0,
            tracking_error=run.progress.max_error if run else 0.0,
            time_scale=time_scale,
            seq=seq,
        )

    # --- goals ---------------------------------------------------------------

    def prepare_execute(
        self,
        req: ExecuteRequest,
        q: FloatArray | None = None,
        v: FloatArray | None = None,
    ) -> GoalSpec:
        """Validate an execute request against a state; return its goal.

        ``q``, ``v`` (nq,) [rad], [rad/s]: the state the goal starts from
        (default the current one).

        Raises
        ------
        GoalRejected
        """
        q_now = self.q if q is None else q
        v_now = self.v if v is None else v
        return execute_spec(self.robot, req, q_now, v_now, self.dt)

    def prepare_teach(self, req: TeachRequest, q: FloatArray | None = None) -> GoalSpec:
        """Plan a teach run: approach the guide's start, then the guided motion.

        ``q`` (nq,) [rad]: the positions the run starts from (default the
        current ones).

        Raises
        ------
        GoalRejected
            If the guide is unreachable or the approach cannot be planned.
        """
        return teach_spec(self.robot, req, self.q if q is None else q, self.dt)

    def start(self, goal: GoalSpec) -> None:
        """Start ``goal`` (the arm must be idle)."""
        if self._run is not None:
            raise RuntimeError("a goal is already running")
        self._cancel.clear()
        self._run = Run(goal, np.array(self.sim.state.q))
        if goal.compliance is not None and goal.compliant_from == 0:
            self.sim.set_compliant(goal.compliance.stiffness, goal.compliance.damping)

    def cancel(self) -> bool:
        """Ask the running goal to stop (jerk-limited); False if none runs."""
        if self._run is None:
            return False
        self._cancel.set()
        return True

    def run_to_end(self, goal: GoalSpec, max_steps: int = 10_000_000) -> Outcome:
        """Start ``goal`` and simulate until it ends, unpaced (tests, benchmarks)."""
        self.start(goal)
        for _ in range(0, max_steps, STATE_PERIOD_STEPS):
            outcome = self.advance(STATE_PERIOD_STEPS)
            if outcome is not None:
                return outcome
        raise RuntimeError("the goal did not end")

    def ee_path(self, q: FloatArray) -> FloatArray:
        """Return the end-effector positions (n, 3) of joint positions (n, nq)."""
        return np.array(
            [sim_robot.ee_position(self.robot, row, self._data) for row in q]
        ).reshape(-1, 3)

    def ee_rotations(self, q: FloatArray) -> FloatArray:
        """Return the end-effector rotations ``world_R_ee`` (n, 3, 3) of q (n, nq)."""
        poses = [sim_robot.ee_pose(self.robot, row, self._data) for row in q]
        return np.array(poses).reshape(-1, 4, 4)[:, :3, :3]

    # --- stepping ------------------------------------------------------------

    def advance(self, n_steps: int = STATE_PERIOD_STEPS) -> Outcome | None:
        """Simulate ``n_steps`` steps; return the outcome when a goal ends in them.

        A goal that ends early in the chunk ends the chunk.
        """
        done = 0
        while done < n_steps:
            run = self._run
            if run is None:
                self.hold(n_steps - done)
                return None
            progress = run.progress
            if self._cancel.is_set() and progress.phase == "track":
                self._cancel.clear()
                self._begin_stop(run, "canceled", "canceled by request")
            left = n_steps - done
            if run.spec.kind == "teach":
                self._step_teach(run)  # the hand's force needs the state
                done += 1
            elif progress.phase == "track":
                done += self._track_rows(run, left)
            elif progress.phase == "stop":
                done += self._stop_rows(run, left)
            else:
                done += self._settle_rows(run, left)
            if progress.phase == "done":
                return self._finish(run)
        return None

    def hold(self, n_steps: int) -> None:
        """Simulate ``n_steps`` steps holding position (no goal may run)."""
        rows = np.broadcast_to(self._hold, (n_steps, self.robot.nq))
        self.sim.run(rows, validate=False)
        self.sim_time += n_steps * self.dt

    def _run_rows(
        self, run: Run, ref: Reference, rows: slice, forces: FloatArray | None
    ) -> FloatArray:
        """Track rows of a validated reference and record them; return q (m, nq)."""
        q_ref = ref.q[rows]
        rollout = self.sim.run(q_ref, ref.v[rows], ref.a[rows], forces, validate=False)
        self.sim_time += q_ref.shape[0] * self.dt
        run.recording.add(rollout.q, q_ref)
        return rollout.q

    def _track_rows(self, run: Run, n: int) -> int:
        """Track up to ``n`` reference rows at once (execute goals); return how many."""
        spec, progress = run.spec, run.progress
        k = progress.step
        m = min(n, spec.n_steps - k)
        rows = slice(k, k + m)
        forces = spec.forces[rows] if spec.forces is not None else None
        q = self._run_rows(run, spec.reference, rows, forces)
        progress.step += m
        if spec.compliance is None:
            errors = np.abs(q - spec.reference.q[rows])
            worst = float(errors.max())
            progress.max_error = max(progress.max_error, worst)
            if worst > spec.path_tolerance:
                over = errors.max(axis=1) > spec.path_tolerance
                i = int(np.argmax(over))
                j = int(np.argmax(errors[i]))
                self._begin_stop(
                    run,
                    "path_tolerance_violated",
                    f"{self.robot.joint_names[j]} is {errors[i, j]:.4g} rad off its "
                    f"reference at t = {(k + i + 1) * self.dt:.3f} s (path_tolerance "
                    f"{spec.path_tolerance:g} rad)",
                )
                return m
        if progress.step >= spec.n_steps:
            progress.phase = "settle"
        return m

    def _begin_stop(self, run: Run, code: str, message: str) -> None:
        spec, progress = run.spec, run.progress
        progress.code, progress.message = code, message
        if spec.kind == "teach":
            progress.phase = "settle"  # the hand lets go; the arm comes to rest
            return
        k = min(progress.step, spec.n_steps - 1)
        ref = spec.reference
        try:
            stop = stop_trajectory(
                ref.q[k], ref.v[k], ref.a[k], self.stop_limits, self.dt
            )
        except TimingError as exc:
            progress.code = "aborted"
            progress.message = f"{message}; the stop could not be planned ({exc})"
            self._hold = np.array(self.sim.state.q)
            self.sim.set_tracking()
            progress.phase = "settle"
            return
        run.stop = Reference(
            stop.positions[1:], stop.velocities[1:], stop.accelerations[1:]
        )
        progress.stop_step = 0
        progress.phase = "stop" if run.stop.n_steps > 0 else "settle"

    def _stop_rows(self, run: Run, n: int) -> int:
        """Follow up to ``n`` rows of the stop; return how many."""
        stop, progress = run.stop, run.progress
        assert stop is not None  # the phase is "stop" only with a stop planned
        k = progress.stop_step
        m = min(n, stop.n_steps - k)
        self._run_rows(run, stop, slice(k, k + m), None)
        progress.stop_step += m
        if progress.stop_step >= stop.n_steps:
            progress.phase = "settle"
        return m

    def _settle_target(self, run: Run) -> FloatArray:
        if run.stop is not None and run.stop.n_steps:
            return run.stop.q[-1]
        return run.spec.reference.q[min(run.progress.step, run.spec.n_steps) - 1]

    def _settle_rows(self, run: Run, n: int) -> int:
        """Hold the end for up to ``n`` steps (execute goals); return how many."""
        progress = run.progress
        target = self._settle_target(run)
        left = max(
            1, math.ceil(run.spec.goal_time / self.dt - 1e-9) - progress.settle_steps
        )
        m = min(n, left)
        rows = np.broadcast_to(target, (m, self.robot.nq))
        rollout = self.sim.run(rows, validate=False)
        self.sim_time += m * self.dt
        run.recording.add(rollout.q, rows)
        progress.settle_steps += m
        self._check_settled(run, rollout.q[-1], rollout.v[-1], target)
        return m

    def _step_teach(self, run: Run) -> None:
        """Simulate one step of a teach goal: the hand's force needs the state."""
        spec, progress = run.spec, run.progress
        guide = spec.guide
        assert guide is not None  # teach goals have one
        if progress.phase == "track":
            k = progress.step
            if spec.compliance is not None and k == spec.compliant_from and k > 0:
                self.sim.set_compliant(
                    spec.compliance.stiffness, spec.compliance.damping
                )
            ref = spec.reference
            q_ref = ref.q[k]
            force = None
            if k >= spec.compliant_from:
                force = self._hand_force(guide, (k - spec.compliant_from + 1) * self.dt)
            state = self.sim.step(q_ref, ref.v[k], ref.a[k], force)
            self._record_teach(run, q_ref)
            progress.step += 1
            if k < spec.compliant_from:
                error = float(np.max(np.abs(state.q - q_ref)))
                progress.max_error = max(progress.max_error, error)
            if progress.step >= spec.n_steps:
                progress.phase = "settle"
        else:
            target = self._settle_target(run)
            force = None
            if progress.code == "success":  # the hand holds the guide's end
                force = self._hand_force(guide, float(guide.times[-1]))
            state = self.sim.step(target, None, None, force)
            self._record_teach(run, target)
            progress.settle_steps += 1
            self._check_settled(run, state.q, state.v, target)
        self.sim_time += self.dt

    def _record_teach(self, run: Run, q_ref: FloatArray) -> None:
        pose = self.sim.ee_pose()  # a taught demo is a path of poses
        run.recording.add(self.sim.state.q[None], q_ref[None])
        run.recording.ee.append(pose[None, :3, 3])
        run.recording.ee_rotations.append(pose[None, :3, :3])

    def _hand_force(self, guide: Guide, t: float) -> FloatArray:
        x = self.sim.ee_position()
        xd = self.sim.jacobian()[:3] @ self.sim.state.v
        return guide_force(guide, t, x, xd)

    def _check_settled(
        self, run: Run, q: FloatArray, v: FloatArray, target: FloatArray
    ) -> None:
        spec, progress = run.spec, run.progress
        elapsed = progress.settle_steps * self.dt
        at_rest = float(np.max(np.abs(v))) <= SETTLED_VELOCITY
        if spec.compliance is not None:
            if elapsed >= spec.goal_time - 1e-9 or (at_rest and spec.kind == "execute"):
                progress.phase = "done"
            return
        error = float(np.max(np.abs(q - target)))
        if error <= spec.goal_tolerance and at_rest:
            progress.phase = "done"
        elif elapsed >= spec.goal_time - 1e-9:
            if progress.code == "success":
                j = int(np.argmax(np.abs(q - target)))
                progress.code = "goal_tolerance_violated"
                progress.message = (
                    f"{self.robot.joint_names[j]} is {error:.4g} rad from its goal "
                    f"{spec.goal_time:g} s after the end (goal_tolerance "
                    f"{spec.goal_tolerance:g} rad)"
                )
            progress.phase = "done"

    def _finish(self, run: Run) -> Outcome:
        self._run = None
        self._cancel.clear()
        if self.sim.compliance is not None:
            self.sim.set_tracking()
        self._hold = np.array(self.sim.state.q)
        return outcome_of(run, self._hold, self.dt)
