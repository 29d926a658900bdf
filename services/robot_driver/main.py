"""The robot driver process: settings, key bindings, run."""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import CancelledError, Future
from contextlib import ExitStack, contextmanager
from typing import Annotated, ClassVar, Final

import numpy as np
import numpy.typing as npt
import zenoh
from pydantic import Field

import sim_robot
from schemas import topics
from schemas.base import Array
from schemas.refinement import CorrectedDemo, CorrectionPair, Refinement, RefineTarget
from schemas.robot import (
    CancelReply,
    CancelRequest,
    ExecuteRequest,
    ExecuteResult,
    RobotState,
    TeachRequest,
    TeachResult,
)
from schemas.skills import LearnReply, ModelReply, ModelRequest
from schemas.vocabulary import RobotModel
from services.common.health import announce, wait_for_shutdown
from services.common.settings import (
    Flag,
    ServiceSettings,
    configure_logging,
)
from services.common.transport import (
    BoundedExecutor,
    RequestError,
    TypedPublisher,
    open_service,
    request,
    serve,
)
from services.robot_driver.arm import Arm
from services.robot_driver.driver import Driver
from services.robot_driver.goals import GoalRejected
from services.robot_driver.progress import Outcome
from services.robot_driver.results import (
    execute_result,
    rejected_result,
    teach_demo,
    teach_orientations,
)

log = logging.getLogger("tlgc.robot_driver")


FloatArray = npt.NDArray[np.float64]


SERVICE: Final = "robot_driver"


def service_name(robot: str) -> str:
    """Return the liveliness service name of the driver of ``robot``."""
    return f"{SERVICE}.{topics.check_chunk(robot, 'robot')}"


class DriverSettings(ServiceSettings):
    """Settings of a robot driver (``TLGC_*`` variables, ``[robot_driver]`` table).

    Attributes
    ----------
    robot : str
        ``sawyer`` or ``jaco`` (``TLGC_ROBOT``).
    time_scale : float
        Simulated seconds per wall second while executing (``TLGC_TIME_SCALE``).
    refine_timeout_s : float
        How long the driver waits for the learner's reply to a refinement, [s].
    """

    section: ClassVar[str] = "robot_driver"

    robot: RobotModel = "sawyer"
    time_scale: Annotated[
        float, Field(gt=0, le=1000), Flag("--time-scale", aliases=("--rate",))
    ] = 1.0
    refine_timeout_s: Annotated[float, Field(gt=0)] = 60.0


def _refine(
    session: zenoh.Session,
    refinement: Refinement,
    timeout: float,
) -> tuple[int | None, str]:
    try:
        reply = request(session, topics.REFINE, refinement, LearnReply, timeout=timeout)
    except RequestError as exc:
        log.warning("refinement of %s not applied: %s", refinement.name, exc)
        return None, str(exc)
    log.info("refined %s: revision %d", refinement.name, reply.info.revision)
    return reply.info.revision, ""


def _has_orientation(
    session: zenoh.Session, skill: str, revision: int | None, timeout: float
) -> bool | str:
    """Ask the learner whether a skill holds orientations; its error if it cannot.

    A taught demo goes to the learner with its orientations exactly when the
    skill was learnt with them (the learner refuses them otherwise).
    """
    try:
        reply = request(
            session,
            topics.MODEL,
            ModelRequest(name=skill, revision=revision),
            ModelReply,
            timeout=timeout,
        )
    except RequestError as exc:
        log.warning("demo for %s not sent: %s", skill, exc)
        return str(exc)
    return reply.info.has_orientation


class DriverService:
    """The driver's query handlers over a running :class:`Driver`.

    Parameters
    ----------
    driver : Driver
    session : zenoh.Session, optional
        For refinements (None: refinements are refused, e.g. in tests).
    refine_timeout_s : float
    """

    def __init__(
        self,
        driver: Driver,
        session: zenoh.Session | None = None,
        refine_timeout_s: float = 60.0,
    ) -> None:
        self.driver = driver
        self.session = session
        self.refine_timeout_s = refine_timeout_s

    @property
    def arm(self) -> Arm:
        """The simulated arm."""
        return self.driver.arm

    def _wait(self, future: Future[Outcome], n_steps: int) -> Outcome | None:
        """Wait for a goal's outcome; None if it was canceled before it started."""
        timeout = 30.0 + 3.0 * n_steps * self.arm.dt / min(1.0, self.driver.time_scale)
        try:
            return future.result(timeout=timeout)
        except CancelledError:
            return None

    def execute(self, req: ExecuteRequest) -> ExecuteResult:
        """Validate and execute a trajectory; return its result when it is over."""
        start = time.monotonic()
        try:
            goal, future = self.driver.submit(
                lambda q, v: self.arm.prepare_execute(req, q, v),
                deadline_ns=req.deadline_ns,
            )
        except GoalRejected as exc:
            log.warning("rejected goal %r: %s", req.goal_id, exc)
            return rejected_result(self.arm, req.goal_id, exc)
        outcome = self._wait(future, goal.n_steps)
        if outcome is None:
            return ExecuteResult(
                code="canceled",
                message="canceled before it started",
                goal_id=req.goal_id,
                robot=self.arm.robot.name,
                final_positions=self.arm.q.tolist(),
            )
        result, corrected = execute_result(
            self.arm, outcome, req, wall_time=time.monotonic() - start
        )
        if req.refine is not None:
            result = self._send_correction(result, req.refine, corrected)
        log.info(
            "goal %r: %s after %.2f s (%.2f s wall)%s",
            req.goal_id,
            result.code,
            result.duration,
            result.wall_time,
            f": {result.message}" if result.message else "",
        )
        return result

    def _send_correction(
        self,
        result: ExecuteResult,
        target: RefineTarget,
        corrected: FloatArray | None,
    ) -> ExecuteResult:
        if corrected is None:
            why = f"no correction sent: the goal ended with {result.code}"
            return result.model_copy(update={"refine_error": why})
        if self.session is None:
            return result.model_copy(update={"refine_error": "no learner connected"})
        # With the original's orientations, the pair carries the turned ones
        # too (ExecuteResult.corrected_orientations): a correction of poses.
        turned = result.corrected_orientations
        posed = target.original_orientations is not None and turned is not None
        pair = CorrectionPair(
            original=target.original,
            corrected=Array.from_numpy(corrected),
            original_orientations=target.original_orientations if posed else None,
            corrected_orientations=turned if posed else None,
            threshold=target.threshold,
            angle_threshold=target.angle_threshold,
            label=target.label or f"kinesthetic correction on {self.arm.robot.name}",
        )
        refinement = Refinement(
            name=target.skill, base_revision=target.base_revision, correction=pair
        )
        revision, error = _refine(self.session, refinement, self.refine_timeout_s)
        return result.model_copy(
            update={"refined_revision": revision, "refine_error": error}
        )

    def cancel(self, req: CancelRequest) -> CancelReply:
        """Cancel the running goal (with a jerk-limited stop)."""
        running = self.arm.goal
        running_id = running.goal_id if running is not None else ""
        if req.goal_id and running is not None and req.goal_id != running_id:
            return CancelReply(
                canceled=False,
                goal_id=req.goal_id,
                message=f"goal {req.goal_id!r} is not running ({running_id!r} is)",
            )
        canceled = self.driver.cancel()
        return CancelReply(
            canceled=canceled,
            goal_id=running_id,
            message="stopping" if canceled else "no goal is running",
        )

    def teach(self, req: TeachRequest) -> TeachResult:
        """Record a guided demonstration and (by default) send it to the learner."""
        try:
            goal, future = self.driver.submit(
                lambda q, _v: self.arm.prepare_teach(req, q),
                deadline_ns=req.deadline_ns,
            )
        except GoalRejected as exc:
            log.warning("rejected teach %r: %s", req.goal_id, exc)
            return TeachResult(
                code="invalid_goal", message=str(exc), robot=self.arm.robot.name
            )
        outcome = self._wait(future, goal.n_steps)
        if outcome is None:
            return TeachResult(
                code="canceled",
                message="canceled before it started",
                robot=self.arm.robot.name,
            )
        code = outcome.code if outcome.code in ("success", "canceled") else "aborted"
        if outcome.ee is None or outcome.ee.shape[0] <= goal.compliant_from:
            return TeachResult(
                code=code,  # type: ignore[arg-type]
                message=outcome.message or "nothing was recorded",
                robot=self.arm.robot.name,
                duration=outcome.duration,
            )
        demo = teach_demo(outcome, req, goal.compliant_from)
        turns = Array.from_numpy(teach_orientations(outcome, req, goal.compliant_from))
        guide = req.guide.to_numpy()
        err = np.linalg.norm(demo - guide, axis=1)
        result = TeachResult(
            code=code,  # type: ignore[arg-type]
            message=outcome.message,
            robot=self.arm.robot.name,
            demo=Array.from_numpy(demo),
            orientation=turns,
            guide_rms_error=float(np.sqrt(np.mean(err**2))),
            guide_max_error=float(err.max()),
            duration=outcome.duration,
        )
        if req.action != "add_demo" or code != "success":
            return result
        if self.session is None:
            return result.model_copy(update={"refine_error": "no learner connected"})
        posed = _has_orientation(
            self.session, req.skill, req.base_revision, self.refine_timeout_s
        )
        if isinstance(posed, str):
            return result.model_copy(update={"refine_error": posed})
        refinement = Refinement(
            name=req.skill,
            base_revision=req.base_revision,
            correction=CorrectedDemo(
                demo=Array.from_numpy(demo),
                orientation=turns if posed else None,
                replace_index=req.replace_index,
            ),
        )
        revision, error = _refine(self.session, refinement, self.refine_timeout_s)
        return result.model_copy(
            update={"refined_revision": revision, "refine_error": error}
        )


@contextmanager
def serve_driver(session: zenoh.Session, service: DriverService) -> Iterator[None]:
    """Declare the driver's queryables (execute, cancel, teach) on zenoh."""
    robot = service.arm.robot.name
    # Execute and teach block until the motion is over: one runs, one may wait to
    # be told "busy"; cancel answers on zenoh's own thread.
    pool = BoundedExecutor(2, 4, f"goal-{robot}")
    with ExitStack() as stack:
        stack.callback(pool.shutdown, False)
        for entity in (
            serve(
                session,
                topics.robot_execute_key(robot),
                ExecuteRequest,
                service.execute,
                executor=pool,
            ),
            serve(
                session,
                topics.robot_teach_key(robot),
                TeachRequest,
                service.teach,
                executor=pool,
            ),
            serve(
                session,
                topics.robot_cancel_key(robot),
                CancelRequest,
                service.cancel,
                allow_empty=True,
            ),
        ):
            stack.callback(entity.undeclare)  # type: ignore[no-untyped-call]
        yield


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add a flag for each setting of :class:`DriverSettings` to ``parser``."""
    DriverSettings.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Run one driver until SIGINT or SIGTERM; return the exit status."""
    settings = DriverSettings.from_args(args)
    configure_logging(settings.log_level)
    arm = Arm(sim_robot.load_robot(settings.robot))
    stop = threading.Event()
    with open_service(settings) as session:
        states = TypedPublisher(
            session, topics.robot_state_key(settings.robot), RobotState
        )
        driver = Driver(arm, states.put, settings.time_scale)
        service = DriverService(driver, session, settings.refine_timeout_s)

        def details() -> dict[str, str]:
            return {
                "robot": settings.robot,
                "time_scale": f"{settings.time_scale:g}",
                "sim_time": f"{arm.sim_time:.1f}",
                "busy": str(driver.busy).lower(),
            }

        driver.start()
        try:
            with (
                serve_driver(session, service),
                announce(
                    session,
                    service_name(settings.robot),
                    details,
                    identity=settings.status_identity,
                ),
            ):
                log.info(
                    "%s driver ready: time scale %g, state on %s",
                    settings.robot,
                    settings.time_scale,
                    topics.robot_state_key(settings.robot),
                )

                def watch() -> None:  # a failed simulation loop ends the process
                    driver.stopped.wait()
                    stop.set()

                watchdog = threading.Thread(target=watch, daemon=True)
                watchdog.start()
                reason = wait_for_shutdown(stop)
                log.info("stopping (%s)", reason)
        finally:
            driver.close()
    return 1 if driver.failure is not None else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tlgc-robot-driver`` and ``python -m services.robot_driver``."""
    parser = argparse.ArgumentParser(
        prog="tlgc-robot-driver", description=__doc__.split("\n")[0]
    )
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
