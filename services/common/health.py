"""Health of every process: liveliness, status replies, orderly shutdown."""

from __future__ import annotations

import importlib.metadata
import os
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from types import FrameType
from typing import Final

import zenoh

from schemas import topics
from schemas.system import ServiceStatus, StatusRequest
from services.common.transport import ServiceUnavailable, serve

PATH_DETAILS: Final = frozenset({"store", "file"})
"""Status details that name a file, shown only with ``status_identity``."""
TRUE: Final = frozenset({"1", "on", "t", "true", "y", "yes"})


@dataclass(frozen=True)
class AliveEntry:
    """One live process: its service name and instance (zenoh session id)."""

    service: str
    instance: str


def instance_id(session: zenoh.Session) -> str:
    """Return the instance chunk of this process: its zenoh session id."""
    return str(session.zid())


def alive(session: zenoh.Session, *, timeout: float = 2.0) -> list[AliveEntry]:
    """Return every live process, from the liveliness tokens, sorted."""
    entries = set()
    prefix = topics.ALIVE + "/"
    for reply in session.liveliness().get(topics.ALIVE_ALL, timeout=timeout):
        if reply.ok is None:
            continue
        rest = str(reply.ok.key_expr).removeprefix(prefix)
        service, _, instance = rest.partition("/")
        entries.add(AliveEntry(service, instance))
    return sorted(entries, key=lambda e: (e.service, e.instance))


def wait_alive(
    session: zenoh.Session, services: Iterable[str], *, timeout: float
) -> None:
    """Wait until every service in ``services`` has a liveliness token.

    Raises
    ------
    ServiceUnavailable
        Naming the services still missing after ``timeout`` [s].
    """
    wanted = set(services)
    deadline = time.monotonic() + timeout
    while True:
        missing = wanted - {e.service for e in alive(session, timeout=1.0)}
        if not missing:
            return
        if time.monotonic() > deadline:
            raise ServiceUnavailable(
                f"not alive after {timeout:g} s: {sorted(missing)}"
            )
        time.sleep(0.05)


@contextmanager
def announce(
    session: zenoh.Session,
    service: str,
    details: Callable[[], dict[str, str]] | None = None,
    *,
    identity: bool | None = None,
) -> Iterator[None]:
    """Serve the status of this process and declare its liveliness token.

    Call it once the service has declared everything else: the token says
    "ready". Both go away when the block ends (or when the process dies).

    Parameters
    ----------
    identity : bool, optional
        The status carries the pid, the host and the file paths of ``details``
        (:data:`PATH_DETAILS`); without it, pid 0, host ``""`` and no paths.
        None reads the setting ``status_identity`` from ``TLGC_STATUS_IDENTITY``.
    """
    instance = instance_id(session)
    started = time.time_ns()
    if identity is None:
        identity = os.environ.get("TLGC_STATUS_IDENTITY", "").lower() in TRUE

    def status(_: StatusRequest) -> ServiceStatus:
        facts = details() if details else {}
        return ServiceStatus(
            service=service,
            instance=instance,
            version=project_version(),
            pid=os.getpid() if identity else 0,
            host=socket.gethostname() if identity else "",
            started_ns=started,
            details={
                k: v for k, v in facts.items() if identity or k not in PATH_DETAILS
            },
        )

    queryable = serve(
        session,
        topics.status_key(service, instance),
        StatusRequest,
        status,
        allow_empty=True,
    )
    token = session.liveliness().declare_token(topics.alive_key(service, instance))
    try:
        yield
    finally:
        token.undeclare()  # type: ignore[no-untyped-call]
        queryable.undeclare()  # type: ignore[no-untyped-call]


def project_version() -> str:
    """Return the installed version of the project, or ``"unknown"``."""
    try:
        return importlib.metadata.version("tlgc")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


#: The signals that stop a process.
STOP_SIGNALS: Final = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def stop_on_signals(event: threading.Event, received: list[str]) -> Iterator[None]:
    """While inside, SIGINT and SIGTERM set ``event``; their names go to ``received``.

    A handler that set the event itself could deadlock the process: the signal
    can land while this (the main) thread holds the event's lock, inside
    ``event.wait``, and the handler runs in this thread. So the handler only
    notes the signal; the interpreter also writes its number to a wakeup pipe
    (:func:`signal.set_wakeup_fd`), and a thread that reads the pipe sets the
    event. Restores the old handlers on the way out. Must run in the main thread.
    """

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        received.append(signal.Signals(signum).name)  # no lock: see above

    read, write = os.pipe()
    os.set_blocking(write, False)
    old = {sig: signal.signal(sig, on_signal) for sig in STOP_SIGNALS}
    old_fd = signal.set_wakeup_fd(write)

    def watch() -> None:
        stops = {int(sig) for sig in STOP_SIGNALS}
        while chunk := os.read(read, 64):  # b"" once the pipe is closed
            if stops & set(chunk):
                event.set()

    watcher = threading.Thread(target=watch, name="stop-signals", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        signal.set_wakeup_fd(old_fd)
        for sig, handler in old.items():
            signal.signal(sig, handler)
        os.close(write)
        watcher.join(1.0)
        os.close(read)


def wait_for_shutdown(stop: threading.Event | None = None) -> str:
    """Block until SIGINT or SIGTERM (or ``stop`` is set); return what ended it.

    The signals set the event from a thread (:func:`stop_on_signals`), never
    from their handler. Must run in the main thread.
    """
    event = stop or threading.Event()
    received: list[str] = []
    with stop_on_signals(event, received):
        while not event.wait(0.2) and not received:
            pass
    return received[0] if received else "stop"
