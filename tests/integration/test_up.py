"""``tlgc up``: every process starts, is reported, and stops on a signal."""

from __future__ import annotations

import os
import re
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from conftest import Cluster


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill 0; its state in /proc says Z
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


class Up:
    def __init__(self, cluster: Cluster) -> None:
        self.endpoint = cluster.endpoint
        self.proc = cluster.popen_cli(
            "up",
            "--listen",
            self.endpoint,
            "--store",
            str(cluster.tmp_path / "skills.sqlite3"),
            "--log-level",
            "WARNING",
        )
        self.lines: list[str] = []
        assert self.proc.stdout is not None
        deadline = time.monotonic() + 30
        while not any(line.startswith("Ctrl-C") for line in self.lines):
            assert time.monotonic() < deadline, self.lines
            line = self.proc.stdout.readline()
            assert line, "tlgc up ended early"
            self.lines.append(line)
        self.pids = {
            m[1]: int(m[2])
            for line in self.lines
            if (m := re.match(r"\s+([\w.]+)\s+pid (\d+)", line))
        }

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        for pid in self.pids.values():
            if pid_alive(pid):
                os.kill(pid, signal.SIGKILL)


@pytest.fixture
def up(cluster: Cluster) -> Iterator[Up]:
    u = Up(cluster)
    yield u
    u.stop()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_up_reports_every_process_and_stops_them_on_a_signal(
    up: Up, sig: signal.Signals, cluster: Cluster
) -> None:
    assert up.lines[0] == f"tlgc is up; clients connect to {up.endpoint}\n"
    assert set(up.pids) == {
        "router",
        "learner",
        "perception",
        "reproduction",
        "robot_driver.sawyer",
        "robot_driver.jaco",
    }
    text = "".join(up.lines)
    assert f"listen {up.endpoint}" in text
    assert f"store {cluster.tmp_path / 'skills.sqlite3'}" in text
    assert "scenario reach" in text
    up.proc.send_signal(sig)
    # The launcher stops its services together, then the recorder and the
    # router, each batch within a 10 s grace (a loose bound, not a timing test).
    assert up.proc.wait(90) == 0
    for name, pid in up.pids.items():
        assert not pid_alive(pid), f"{name} (pid {pid}) still runs"


def test_up_stops_everything_when_the_router_dies(up: Up) -> None:
    # A crashed service is restarted (test_safety_up); the router is not.
    os.kill(up.pids["router"], signal.SIGKILL)
    assert up.proc.wait(30) == 1
    assert up.proc.stderr is not None
    assert "router exited on its own" in up.proc.stderr.read()
    for pid in up.pids.values():
        assert not pid_alive(pid)


def test_the_system_walk_through(
    cluster: Cluster, caplog: pytest.LogCaptureFixture
) -> None:
    from services.showcases import system_walk as system_demo

    with caplog.at_level("INFO", logger="tlgc.demo.system"):
        assert system_demo.run(cluster.tmp_path / "out", listen=cluster.endpoint) == 0
    steps = [r.getMessage().split(".")[0] for r in caplog.records]
    assert steps == ["1", "2", "3", "4", "5", "6"]
    assert "skills: ['reach']" in caplog.text
    assert (cluster.tmp_path / "out" / "reach.npz").is_file()
