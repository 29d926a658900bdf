"""The learner process: settings, key bindings, run."""

from __future__ import annotations

import argparse
import itertools
import logging
import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Annotated, ClassVar, Final

import zenoh
from pydantic import Field

from schemas import topics
from schemas.refinement import Refinement
from schemas.skills import (
    DeleteRequest,
    LearnRequest,
    ListSkillsRequest,
    ModelRequest,
    ModelUpdate,
)
from services.common.health import announce, wait_for_shutdown
from services.common.settings import ServiceSettings, configure_logging
from services.common.transport import (
    BoundedExecutor,
    error_reply,
    open_service,
    publish,
    serve,
    subscribe,
)
from services.learner.handler import Learner, learner_errors
from services.learner.singleton import (
    EXIT_ANOTHER_LEARNER,
    other_instances,
    watch_for_others,
)
from services.learner.store import (
    SqliteModelStore,
    StoreError,
    default_store_path,
)

log = logging.getLogger("tlgc.learner")


SERVICE = "learner"
MAX_PAYLOAD: Final = 16 * 2**20  # [bytes]


class LearnerSettings(ServiceSettings):
    """Settings of the learner (``TLGC_*`` variables, ``[learner]`` table).

    Attributes
    ----------
    store : Path
        SQLite file of the skills (``TLGC_STORE``); default
        ``$XDG_DATA_HOME/tlgc/skills.sqlite3``.
    create_store : bool
        Create an empty store if the file does not exist (``TLGC_CREATE_STORE``);
        off where a store must already be there. A file that exists is never
        replaced, whatever this says.
    workers : int
        Threads that learn and refine (``TLGC_WORKERS``).
    max_pending : int
        Learns and refinements running or queued; more get a ``busy`` error
        (``TLGC_MAX_PENDING``).
    max_payload_bytes : int
        Largest request accepted (``TLGC_MAX_PAYLOAD_BYTES``); the largest learn
        within the limits of :mod:`services.learner.limits` is under 10 MB, and
        decoding a payload of this size costs at most about 1 s and 200 MB.
    """

    section: ClassVar[str] = "learner"

    store: Path = Field(default_factory=default_store_path)
    create_store: bool = True
    workers: Annotated[int, Field(ge=1)] = 2
    max_pending: Annotated[int, Field(ge=1)] = 64
    max_payload_bytes: Annotated[int, Field(ge=1024)] = MAX_PAYLOAD


@contextmanager
def serve_learner(
    session: zenoh.Session, learner: Learner, settings: LearnerSettings
) -> Iterator[BoundedExecutor]:
    """Declare the learner's queryables and its refinement subscriber.

    On exit, stops taking requests and lets the running learns finish.

    Yields
    ------
    BoundedExecutor
        The pool that learns and refines.
    """
    pool = BoundedExecutor(settings.workers, settings.max_pending, "learn")
    limit = settings.max_payload_bytes

    def refine_event(req: Refinement) -> None:
        try:
            reply = learner.refine(req)
        except Exception as exc:
            err = error_reply(exc, Refinement.schema_name(), learner_errors)
            log.warning(
                "refinement of %s rejected (%s): %s", req.name, err.code, err.message
            )
            return
        log.info("refined %s: revision %d", req.name, reply.info.revision)

    with ExitStack() as stack:
        stack.callback(pool.shutdown, True)
        for entity in (
            serve(
                session,
                topics.LEARN,
                LearnRequest,
                learner.learn,
                executor=pool,
                errors=learner_errors,
                max_payload_bytes=limit,
            ),
            serve(
                session,
                topics.REFINE,
                Refinement,
                learner.refine,
                executor=pool,
                errors=learner_errors,
                max_payload_bytes=limit,
            ),
            serve(
                session,
                topics.SKILLS,
                ListSkillsRequest,
                learner.list_skills,
                errors=learner_errors,
                max_payload_bytes=limit,
                allow_empty=True,
            ),
            serve(
                session,
                topics.MODEL,
                ModelRequest,
                learner.get_model,
                errors=learner_errors,
                max_payload_bytes=limit,
            ),
            serve(
                session,
                topics.DELETE,
                DeleteRequest,
                learner.delete,
                errors=learner_errors,
                max_payload_bytes=limit,
            ),
            subscribe(
                session,
                topics.REFINE,
                Refinement,
                refine_event,
                executor=pool,
                max_payload_bytes=limit,
            ),
        ):
            stack.callback(entity.undeclare)  # type: ignore[no-untyped-call]
        yield pool


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add a flag for each setting of :class:`LearnerSettings` to ``parser``."""
    LearnerSettings.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Run the learner until SIGINT or SIGTERM; return the exit status.

    1 if the store cannot be served (locked, empty, truncated, corrupt, of
    another schema, missing); :data:`EXIT_ANOTHER_LEARNER` if another learner
    serves the same key space.
    """
    settings = LearnerSettings.from_args(args)
    configure_logging(settings.log_level)
    try:
        store = SqliteModelStore(settings.store, create=settings.create_store)
    except StoreError as exc:
        log.error("refusing to serve: %s", exc)
        return 1
    with store, open_service(settings) as session:
        others = other_instances(session, SERVICE)
        if others:
            log.error(
                "refusing to serve: another learner (instance %s) already answers "
                "on router %s; stop it, or give this one its own router",
                others[0],
                settings.router,
            )
            return EXIT_ANOTHER_LEARNER
        updates = itertools.count()  # seq of the published updates, from 0

        def on_update(update: ModelUpdate) -> None:
            numbered = update.model_copy(update={"seq": next(updates)})
            publish(session, topics.update_key(update.name), numbered)

        learner = Learner(store, on_update=on_update)

        def details() -> dict[str, str]:
            return {
                "store": str(settings.store),
                "skills": str(len(learner.list_skills(ListSkillsRequest()).names)),
                "router": settings.router,
            }

        stop = threading.Event()
        with (
            watch_for_others(session, SERVICE, stop) as yielded_to,
            serve_learner(session, learner, settings),
            announce(session, SERVICE, details, identity=settings.status_identity),
        ):
            log.info(
                "learner ready: store %s, router %s", settings.store, settings.router
            )
            reason = wait_for_shutdown(stop)
            if yielded_to:
                log.error(
                    "stopping: another learner (instance %s) started on router %s "
                    "at the same time; it serves, this one does not",
                    yielded_to[0],
                    settings.router,
                )
            else:
                log.info("stopping (%s); finishing the running learns", reason)
    log.info("stopped")
    return EXIT_ANOTHER_LEARNER if yielded_to else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tlgc-learner`` and ``python -m services.learner``."""
    parser = argparse.ArgumentParser(
        prog="tlgc-learner", description=__doc__.split("\n")[0]
    )
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
