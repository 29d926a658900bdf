"""``tlgc up``: the router and every service as separate processes on this machine.

:class:`System` starts them (``python -m services.<name>``), waits for their
liveliness tokens, and stops them: the services first, all at once (SIGTERM, then
SIGKILL after a grace period), the recorder next and the router last. The
children run in their own process group, so a Ctrl-C in the terminal reaches
only ``tlgc up``, which stops them in order; on Linux they also get SIGTERM if
``tlgc up`` itself dies.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from schemas import topics
from schemas.system import ServiceStatus, StatusRequest
from schemas.vocabulary import ROBOT_MODELS
from services.common.health import alive, stop_on_signals, wait_alive
from services.common.settings import STACKS_SIGNAL, ServiceSettings
from services.common.transport import (
    RequestError,
    ServiceUnavailable,
    open_client,
    request,
)
from services.launcher.restart import supervise

log = logging.getLogger("tlgc.up")

STOP_GRACE_S = 10.0  # a learner finishes its running learns before it exits
_PR_SET_PDEATHSIG = 1
# Time a process that does not stop gets to write its stacks before SIGKILL.
_STACKS_WAIT_S = 0.5


class StartError(RuntimeError):
    """A process of the system exited while it started; the message says which."""


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    os.setpgrp()
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def connect_endpoint(listen: str) -> str:
    """Return the endpoint a local client uses for a router listening on ``listen``.

    A wildcard host (``0.0.0.0``, ``[::]``) becomes the loopback address.
    """
    return listen.replace("/0.0.0.0:", "/127.0.0.1:").replace("/[::]:", "/[::1]:")


@dataclass
class Child:
    """One process of the system."""

    service: str
    argv: list[str]
    process: subprocess.Popen[bytes] | None = None


@dataclass
class System:
    """The router and the services, started and stopped together.

    Parameters
    ----------
    listen : str
        Endpoint of the router.
    services : dict of str to list of str
        Service name -> extra flags (``--connect`` is added).
    config : Path, optional
        Passed to every process as ``--config``.
    log_level : str, optional
    stdout, stderr : file, optional
        Where the children write (default: inherited).
    """

    listen: str
    services: dict[str, list[str]]
    config: Path | None = None
    log_level: str | None = None
    stdout: IO[bytes] | None = None
    stderr: IO[bytes] | None = None
    children: list[Child] = field(default_factory=list)

    @property
    def endpoint(self) -> str:
        """Where local clients connect."""
        return connect_endpoint(self.listen)

    def _common(self) -> list[str]:
        # Processes of this machine tell its user their pid, host and files.
        flags = ["--status-identity"]
        if self.config is not None:
            flags += ["--config", str(self.config)]
        if self.log_level is not None:
            flags += ["--log-level", self.log_level]
        return flags

    def start(self, *, timeout: float = 30.0) -> None:
        """Start every process and wait until all are alive.

        Raises
        ------
        StartError
            As soon as a process exits while the others start (a router whose
            port is in use exits at once); all are stopped then.
        services.common.transport.ServiceUnavailable
            If one is not alive after ``timeout`` [s] (all are stopped then).
        """
        py = [sys.executable, "-m"]
        self.children = [
            Child(
                "router",
                [*py, "services.router", "--listen", self.listen, *self._common()],
            )
        ]
        for name, flags in self.services.items():
            argv = [
                *py,
                # "robot_driver.jaco": module robot_driver, one process per robot.
                f"services.{name.partition('.')[0]}",
                "--connect",
                self.endpoint,
                *self._common(),
            ]
            self.children.append(Child(name, [*argv, *flags]))
        # A recorder connects to a listening router (it fails fast when there is
        # none) and is alive (subscribed) before the others start: it sees all.
        router, rest = self.children[:1], self.children[1:]
        recorder = [c for c in rest if c.service == "recorder"]
        late = [c for c in rest if c not in recorder]
        batches = [router, recorder, late] if recorder else [self.children]
        try:
            for batch in batches:
                for child in batch:
                    child.process = subprocess.Popen(
                        child.argv,
                        stdout=self.stdout,
                        stderr=self.stderr,
                        preexec_fn=_die_with_parent,
                    )
                    log.debug("started %s (pid %d)", child.service, child.process.pid)
                self._wait_alive([c.service for c in batch], timeout)
        except BaseException:
            self.stop()
            raise

    def _fail_if_exited(self) -> None:
        """Raise :class:`StartError` if a started process has exited."""
        for child in self.exited():
            code = child.process.returncode if child.process else None
            hint = (
                f"is {self.listen} in use, or not an address of this machine? "
                "Choose another with --connect HOST:PORT"
                if child.service == "router"
                else "see its log above"
            )
            raise StartError(f"{child.service} exited at start (status {code}); {hint}")

    def _wait_alive(self, services: list[str], timeout: float) -> None:
        """Wait until ``services`` are alive, failing as soon as a process exits."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self._fail_if_exited()
            left = deadline - time.monotonic()
            settings = ServiceSettings(
                router=self.endpoint, timeout_s=max(0.1, min(1.0, left))
            )
            try:
                with open_client(settings) as session:
                    while time.monotonic() < deadline:
                        self._fail_if_exited()
                        try:
                            wait_alive(session, services, timeout=0.5)
                            return
                        except ServiceUnavailable:
                            continue
            except ServiceUnavailable:  # the router does not listen yet
                continue
        self._fail_if_exited()
        raise ServiceUnavailable(f"not all alive after {timeout:g} s: {services}")

    def statuses(self, timeout: float = 2.0) -> dict[str, ServiceStatus]:
        """Return the status of every live service, by service name."""
        settings = ServiceSettings(router=self.endpoint, timeout_s=timeout)
        out = {}
        with open_client(settings) as session:
            for entry in alive(session, timeout=timeout):
                key = topics.status_key(entry.service, entry.instance)
                try:
                    out[entry.service] = request(
                        session, key, StatusRequest(), ServiceStatus, timeout=timeout
                    )
                except RequestError as exc:
                    log.warning("no status from %s: %s", entry.service, exc)
        return out

    def respawn(self, child: Child) -> None:
        """Start ``child`` again (it exited), with its former command line."""
        child.process = subprocess.Popen(
            child.argv,
            stdout=self.stdout,
            stderr=self.stderr,
            preexec_fn=_die_with_parent,
        )
        log.info("restarted %s (pid %d)", child.service, child.process.pid)

    def exited(self) -> list[Child]:
        """Return the children that have exited."""
        return [
            c
            for c in self.children
            if c.process is not None and c.process.poll() is not None
        ]

    def stop(self, grace_s: float = STOP_GRACE_S) -> None:
        """Stop the services, then the recorder, then the router.

        Each batch gets SIGTERM at once and shares one deadline of ``grace_s``,
        after which what still runs gets SIGKILL; the recorder thus sees the
        others leave, and every one of them still has its router while it stops.
        """
        router, rest = self.children[:1], self.children[1:]
        recorder = [c for c in rest if c.service == "recorder"]
        late = [c for c in rest if c not in recorder]
        for batch in (late, recorder, router):
            _stop_together(batch, grace_s)

    def __enter__(self) -> System:
        self.start()
        return self

    def __exit__(self, *_: object) -> None:
        self.stop()


def _stop_together(children: Sequence[Child], grace_s: float) -> None:
    """SIGTERM the running ``children`` at once; SIGKILL those left at ``grace_s``.

    One left is first asked for its threads' stacks (:data:`STACKS_SIGNAL`),
    which it writes to its stderr: what it was stuck in, before it is killed.
    """
    running = [
        (c, c.process)
        for c in children
        if c.process is not None and c.process.poll() is None
    ]
    for _, proc in running:
        proc.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for child, proc in running:
        try:
            proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            log.warning(
                "%s (pid %d) did not stop in %g s; its threads' stacks are on "
                "its stderr; killing it",
                child.service,
                proc.pid,
                grace_s,
            )
            proc.send_signal(STACKS_SIGNAL)
            # The dump is written by the process's own C handler, at once.
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(_STACKS_WAIT_S)
            proc.kill()
            proc.wait()


def describe(statuses: dict[str, ServiceStatus], system: System) -> str:
    """Return the lines ``tlgc up`` prints: each process, pid and where it listens."""
    lines = []
    width = max((len(c.service) for c in system.children), default=0)
    for child in system.children:
        st = statuses.get(child.service)
        pid = child.process.pid if child.process else 0
        facts = (
            ", ".join(f"{k} {v}" for k, v in sorted(st.details.items())) if st else "?"
        )
        lines.append(f"  {child.service:<{width}}  pid {pid:<7} {facts}")
    return "\n".join(lines)


def run_up(system: System, out: IO[str]) -> int:
    """Start ``system``, print where it listens, and stop it on SIGINT/SIGTERM.

    Returns
    -------
    int
        0 after a signal; 1 if the router exited, or a service crashed too
        often to be restarted (:mod:`services.launcher.restart`); all are
        stopped then.
    """
    stop = threading.Event()
    received: list[str] = []
    with stop_on_signals(stop, received):
        try:
            system.start()
            out.write(f"tlgc is up; clients connect to {system.endpoint}\n")
            out.write(describe(system.statuses(), system) + "\n")
            out.write("Ctrl-C or SIGTERM stops it.\n")
            out.flush()
            if supervise(system, out, stop) != 0:  # restarts crashed services
                return 1
            log.info("stopping (%s)", received[0] if received else "stop")
            return 0
        finally:
            system.stop()


def service_flags(
    *,
    store: str | None,
    scenario: str | None,
    perception: bool,
    record: str | None = None,
    robots: Sequence[str] = ROBOT_MODELS,
    time_scale: float | None = None,
) -> dict[str, list[str]]:
    """Return the services ``tlgc up`` starts, with their flags.

    With ``record`` (an MCAP file) the recorder comes first: it starts before
    the others and stops after them, so it sees all they send. Each robot gets
    a driver process (``robot_driver.ROBOT``, simulating ``time_scale`` times
    faster than real time while it executes), and with any robot the
    reproduction service runs too.
    """
    services: dict[str, list[str]] = {"recorder": [record]} if record else {}
    services["learner"] = ["--store", store] if store else []
    if perception:
        services["perception"] = ["--scenario", scenario] if scenario else []
    for robot in robots:
        scale = ["--time-scale", f"{time_scale:g}"] if time_scale else []
        services[f"robot_driver.{robot}"] = ["--robot", robot, *scale]
    if robots:
        services["reproduction"] = []
    return services
