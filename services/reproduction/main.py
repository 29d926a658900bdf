"""The reproduction process: settings, key bindings, run.

The handler (:class:`services.reproduction.handler.Reproduction`) is bound here
to the world's and the robots' keys, to the learner's model key and to each
driver's execute key.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, contextmanager
from typing import Annotated, ClassVar, Final

import zenoh
from pydantic import Field

from schemas import topics
from schemas.reproduction import ReproduceRequest
from schemas.robot import ExecuteRequest, ExecuteResult, RobotState, deadline_after
from schemas.skills import ModelReply, ModelRequest, ModelUpdate
from schemas.system import ErrorReply
from schemas.world import LandmarkSet, ObstacleSet
from services.common.health import announce, wait_for_shutdown
from services.common.settings import (
    ServiceSettings,
    configure_logging,
)
from services.common.transport import (
    BoundedExecutor,
    RemoteError,
    RequestError,
    ServiceUnavailable,
    open_service,
    request,
    serve,
    subscribe,
)
from services.reproduction.handler import Reproduction
from services.reproduction.planner import (
    Planner,
    ReproductionError,
    reproduction_errors,
)

log = logging.getLogger("tlgc.reproduction")


SERVICE: Final = "reproduction"


class ReproductionSettings(ServiceSettings):
    """Settings of the reproduction service (``[reproduction]`` table).

    Attributes
    ----------
    workers : int
        Requests served at once (``TLGC_WORKERS``); an executing request holds
        one for the length of the motion.
    execute_timeout_s : float
        Longest wait for a driver's result beyond the motion's own duration.
    """

    section: ClassVar[str] = "reproduction"

    workers: Annotated[int, Field(ge=1)] = 2
    execute_timeout_s: Annotated[float, Field(gt=0)] = 60.0


def reproduction_over(
    session: zenoh.Session, planner: Planner, settings: ReproductionSettings
) -> Reproduction:
    """Return the handler, fetching models from the learner and executing on drivers."""

    def fetch_model(req: ModelRequest) -> ModelReply:
        return request(
            session, topics.MODEL, req, ModelReply, timeout=settings.timeout_s
        )

    def execute(robot: str, goal: ExecuteRequest, timeout: float) -> ExecuteResult:
        key = topics.robot_execute_key(robot)
        # Past this service's own wait, the goal must not start either.
        own = deadline_after(timeout)
        if goal.deadline_ns is None or goal.deadline_ns > own:
            goal = goal.model_copy(update={"deadline_ns": own})
        try:
            return request(session, key, goal, ExecuteResult, timeout=timeout)
        except RequestError as exc:
            raise ReproductionError(
                "not_found", f"the driver did not answer: {exc}"
            ) from exc

    return Reproduction(
        planner,
        fetch_model,
        execute,
        execute_timeout_s=settings.execute_timeout_s,
    )


def serve_errors(exc: BaseException) -> ErrorReply | None:
    """Map the handler's and the transport's exceptions to error replies."""
    if isinstance(exc, RemoteError):
        return ErrorReply(code=exc.code, message=exc.reply.message)  # type: ignore[arg-type]
    if isinstance(exc, ServiceUnavailable):
        return ErrorReply(code="not_found", message=str(exc))
    return reproduction_errors(exc)


@contextmanager
def serve_reproduction(
    session: zenoh.Session, service: Reproduction, workers: int
) -> Iterator[BoundedExecutor]:
    """Subscribe to the world and the robots' states; serve the reproduce key."""
    pool = BoundedExecutor(workers, 16, "reproduce")
    with ExitStack() as stack:
        stack.callback(pool.shutdown, False)
        entities: list[zenoh.Subscriber[None] | zenoh.Queryable[None]] = [
            subscribe(session, topics.OBSTACLES, ObstacleSet, service.on_obstacles),
            subscribe(session, topics.LANDMARKS, LandmarkSet, service.on_landmarks),
            subscribe(session, topics.ROBOT_STATE_ALL, RobotState, service.on_state),
            subscribe(session, topics.UPDATES_ALL, ModelUpdate, service.on_update),
            serve(
                session,
                topics.REPRODUCE,
                ReproduceRequest,
                service.reproduce,
                executor=pool,
                errors=serve_errors,
            ),
        ]
        for entity in entities:
            stack.callback(entity.undeclare)  # type: ignore[no-untyped-call]
        yield pool


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add a flag for each setting of :class:`ReproductionSettings` to ``parser``."""
    ReproductionSettings.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Run the reproduction service until SIGINT or SIGTERM."""
    settings = ReproductionSettings.from_args(args)
    configure_logging(settings.log_level)
    planner = Planner()
    with open_service(settings) as session:
        service = reproduction_over(session, planner, settings)

        def details() -> dict[str, str]:
            kept = planner.generalized
            return {
                "robots": ",".join(sorted(planner.robots)),
                "router": settings.router,
                "generalized": f"{kept.hits} reused, {kept.misses} computed",
            }

        with (
            serve_reproduction(session, service, settings.workers),
            announce(session, SERVICE, details, identity=settings.status_identity),
        ):
            log.info("reproduction ready: robots %s", sorted(planner.robots))
            reason = wait_for_shutdown()
            log.info("stopping (%s)", reason)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tlgc-reproduction`` and ``python -m services.reproduction``."""
    parser = argparse.ArgumentParser(
        prog="tlgc-reproduction", description=__doc__.split("\n")[0]
    )
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
