"""How ``tlgc up`` stops its children: in batches, each batch at once.

The children here are small Python processes that note their SIGTERM in a
shared file. A child then waits for the SIGTERM of every peer of its batch
before it exits (0 if they all came, 3 if not within 5 s), so stopping a batch
one by one shows as exit 3; a stubborn child ignores SIGTERM altogether (and,
as every service does, writes its threads' stacks on the stacks signal).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import IO

from services.launcher.system import Child, System

CHILD = """
import signal, sys, time
from services.common.settings import configure_logging
log, name, peers, stubborn = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4] == "1"
configure_logging("WARNING")
def on_term(*_):
    with open(log, "a") as f:
        f.write(name + "\\n")
    if stubborn:
        return
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        with open(log) as f:
            if set(peers.split(",")) <= set(f.read().split()):
                sys.exit(0)
        time.sleep(0.02)
    sys.exit(3)
signal.signal(signal.SIGTERM, on_term)
open(log + "." + name, "w").close()
while True:
    time.sleep(0.05)
"""


def child(
    service: str,
    log: Path,
    peers: str = "",
    *,
    stubborn: bool = False,
    stderr: IO[bytes] | None = None,
) -> Child:
    argv = [
        sys.executable,
        "-c",
        CHILD,
        str(log),
        service,
        peers or service,
        "1" if stubborn else "0",
    ]
    return Child(service, argv, subprocess.Popen(argv, stderr=stderr))


def wait_ready(log: Path, children: list[Child]) -> None:
    deadline = time.monotonic() + 60
    while not all(Path(f"{log}.{c.service}").exists() for c in children):
        assert time.monotonic() < deadline, "children did not start"
        time.sleep(0.05)


def exit_codes(system: System) -> dict[str, int | None]:
    return {c.service: c.process.returncode for c in system.children if c.process}


def test_services_stop_together_then_the_recorder_then_the_router(
    tmp_path: Path,
) -> None:
    log = tmp_path / "terms"
    services = "learner,perception,reproduction"
    system = System(listen="tcp/127.0.0.1:1", services={})
    system.children = [
        child("router", log),
        child("learner", log, services),
        child("recorder", log),
        child("perception", log, services),
        child("reproduction", log, services),
    ]
    wait_ready(log, system.children)
    system.stop(grace_s=30)
    # Every service saw the others' SIGTERM before it exited: they stopped together.
    assert set(exit_codes(system).values()) == {0}
    order = log.read_text().split()
    assert sorted(order[:3]) == services.split(",")
    assert order[3:] == ["recorder", "router"]


def test_a_child_that_ignores_sigterm_is_killed_and_the_rest_still_stop(
    tmp_path: Path,
) -> None:
    log = tmp_path / "terms"
    system = System(listen="tcp/127.0.0.1:1", services={})
    with (tmp_path / "learner.err").open("wb") as err:
        system.children = [
            child("router", log),
            child("learner", log, stubborn=True, stderr=err),
            child("perception", log, "learner,perception"),
        ]
        wait_ready(log, system.children)
        system.stop(grace_s=3.0)
    assert exit_codes(system) == {"router": 0, "learner": -9, "perception": 0}
    assert log.read_text().split()[-1] == "router"
    # Before the kill it wrote where it was: its main thread, in the sleep loop.
    stacks = (tmp_path / "learner.err").read_text()
    assert "Current thread" in stacks
    assert 'File "<string>", line' in stacks
