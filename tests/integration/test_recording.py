"""The recorder as a real process: nothing lost, signals, kill -9, the commands.

A load generator (``benchmarks/bench_recorder.py publish``) sends ObstacleSet
messages with consecutive ``seq`` numbers through the router; the file is read
back with ``mcap``'s reader and every number is accounted for.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

import tlgc
from schemas.skills import ModelReply
from schemas.world import ObstacleSet
from services.recordings.reader import decoded_messages
from services.recordings.recover import scan_records
from services.recordings.summary import summarize

if TYPE_CHECKING:
    from conftest import Cluster, Proc

ROOT = Path(__file__).resolve().parents[2]
LOAD = ROOT / "benchmarks" / "bench_recorder.py"
OBSTACLES = "tlgc/v1/world/obstacles"


def start_recorder(cluster: Cluster, path: Path, *flags: str, **env: str) -> Proc:
    proc = cluster.spawn(
        "recorder",
        "services.recorder",
        [str(path), "--connect", cluster.endpoint, *flags],
        **env,
    )
    cluster.wait_alive("recorder")
    return proc


def publish(cluster: Cluster, rate: float, seconds: float) -> subprocess.Popen[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("TLGC_", "ZENOH_"))}
    popen = subprocess.Popen(
        [
            sys.executable,
            str(LOAD),
            "publish",
            "--connect",
            cluster.endpoint,
            "--rate",
            str(rate),
            "--seconds",
            str(seconds),
        ],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        text=True,
    )
    cluster.cli_procs.append(popen)  # type: ignore[arg-type]
    return popen


def sent_by(popen: subprocess.Popen[str], timeout: float = 60) -> dict[str, float]:
    out, _ = popen.communicate(timeout=timeout)
    assert popen.returncode == 0, out
    return json.loads(out.strip().splitlines()[-1])  # type: ignore[no-any-return]


def recorded_obstacles(path: Path) -> tuple[list[int], list[int]]:
    seqs, times = [], []
    for channel, message, msg in decoded_messages(path, [OBSTACLES]):
        assert channel.message_encoding == "json"
        assert isinstance(msg, ObstacleSet)
        seqs.append(msg.seq)
        times.append(message.log_time)
    return seqs, times


def test_nothing_is_lost_at_ten_thousand_messages_a_second(
    cluster: Cluster, tmp_path: Path
) -> None:
    cluster.router()
    path = tmp_path / "load.mcap"
    recorder = start_recorder(cluster, path)
    sent = sent_by(publish(cluster, rate=12_000, seconds=3.0))
    assert sent["rate"] >= 10_000, sent
    assert sent["seconds"] >= 2.9
    time.sleep(0.5)
    assert recorder.stop(grace=30) == 0
    seqs, _ = recorded_obstacles(path)
    assert len(seqs) == sent["sent"], f"lost {sent['sent'] - len(seqs)}"
    assert seqs == list(range(int(sent["sent"])))  # every one, once, in order
    # How fast the writer kept pace is bench_recorder's to print, not a test's:
    # on a loaded machine it lags, and loses nothing.
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    assert summary.statistics is not None
    assert summary.statistics.chunk_count >= 2


def test_sigterm_and_sigint_leave_a_finished_file(
    cluster: Cluster, tmp_path: Path
) -> None:
    cluster.router()
    cluster.perception("--rate-hz", "50")
    cluster.wait_alive("router", "perception")
    for sig in (signal.SIGTERM, signal.SIGINT):
        path = tmp_path / f"{sig.name}.mcap"
        proc = cluster.popen_cli("record", str(path), "--connect", cluster.endpoint)
        cluster.wait_alive("recorder")
        time.sleep(1.0)
        proc.send_signal(sig)
        assert proc.wait(20) == 0, proc.stderr.read() if proc.stderr else ""
        summary = summarize(path)
        assert summary.finished
        counts = {c.topic: c.count for c in summary.channels}
        assert counts["tlgc/v1/world/obstacles"] >= 20
        assert counts["/viz/obstacles"] >= 1
        assert summary.metadata["tlgc.session.end"]["reason"] == sig.name
        cluster.wait_until(
            lambda: "recorder" not in alive_services(cluster), timeout=10
        )


def alive_services(cluster: Cluster) -> set[str]:
    from services.common.health import alive

    with cluster.client() as session:
        return {e.service for e in alive(session, timeout=1.0)}


def test_after_kill_9_the_complete_chunks_are_recovered(
    cluster: Cluster, tmp_path: Path
) -> None:
    cluster.router()
    path = tmp_path / "killed.mcap"
    recorder = start_recorder(cluster, path, TLGC_FLUSH_INTERVAL_S="0.25")
    load = publish(cluster, rate=2_000, seconds=6.0)
    # Kill once the file on disk holds complete chunks of at least 500 messages
    # (how soon depends on the machine's load, not on a fixed sleep).
    on_disk = 0

    def written() -> bool:
        nonlocal on_disk
        try:
            scan = scan_records(path)
        except (FileNotFoundError, McapError):  # not yet created, or no magic yet
            return False
        ids = {i for i, c in scan.channels.items() if c.topic == OBSTACLES}
        on_disk = sum(m.channel_id in ids for m in scan.messages)
        return on_disk >= 500

    cluster.wait_until(written, timeout=30)
    recorder.kill9()
    sent_by(load)
    with path.open("rb") as f, pytest.raises(Exception):  # noqa: B017, PT011
        list(make_reader(f).iter_messages())  # no summary, no footer
    inspected = cluster.tlgc("inspect", str(path))
    assert inspected.returncode == 0, inspected.stderr
    assert "UNFINISHED" in inspected.stdout
    out = tmp_path / "recovered.mcap"
    fixed = cluster.tlgc("inspect", str(path), "--recover", str(out))
    assert fixed.returncode == 0, fixed.stderr
    assert "recovered" in fixed.stdout
    assert "finished" in fixed.stdout
    seqs, _ = recorded_obstacles(out)
    # What was complete on disk before the kill is all there; only the tail
    # after the last complete chunk is lost, never a message in between.
    assert len(seqs) >= on_disk >= 500
    assert seqs == list(range(len(seqs)))
    summary = summarize(out)
    assert summary.finished
    assert "tlgc.session" in summary.metadata


def test_tlgc_up_records_a_session_that_inspect_and_plot_show(
    cluster: Cluster, tmp_path: Path
) -> None:
    path = tmp_path / "session.mcap"
    up = cluster.popen_cli(
        "up",
        "--listen",
        cluster.endpoint,
        "--store",
        str(tmp_path / "skills.sqlite3"),
        "--record",
        str(path),
        "--log-level",
        "WARNING",
    )
    cluster.wait_alive("router", "recorder", "learner", "perception", timeout=40)
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=4, n_points=80, rng=np.random.default_rng(2)
    )
    np.savez(tmp_path / "demos.npz", demos=np.stack(demos))
    c = ["--connect", cluster.endpoint]
    learned = cluster.tlgc("learn", "reach", str(tmp_path / "demos.npz"), *c)
    assert learned.returncode == 0, learned.stderr
    figure = tmp_path / "reach.png"
    plotted = cluster.tlgc("plot", "reach", "-o", str(figure), *c)
    assert plotted.returncode == 0, plotted.stderr
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    time.sleep(1.0)  # the recorder fetches and draws the new model
    up.send_signal(signal.SIGINT)
    out, err = up.communicate(timeout=40)
    assert up.returncode == 0, err
    assert f"recorded the session to {path}" in out
    assert f"file {path}" in out  # where tlgc up lists its processes
    inspected = cluster.tlgc("inspect", str(path))
    assert inspected.returncode == 0, inspected.stderr
    assert "finished" in inspected.stdout
    assert "reach revision 1 (learned)" in inspected.stdout
    summary = summarize(path)
    topics = {c.topic for c in summary.channels}
    assert {"/viz/skills", "/viz/obstacles", "/tf", "tlgc/v1/alive"} <= topics
    (reply,) = [m for ch, _m, m in decoded_messages(path, ["tlgc/v1/skills/model"])]
    assert isinstance(reply, ModelReply)
    assert tlgc.model_from_bytes(reply.model).n_demos == 4
    as_json = json.loads(json.dumps(summary.as_dict()))  # what --json prints
    assert as_json["skills"] == [{"name": "reach", "revision": 1, "event": "learned"}]


def test_replay_republishes_a_session_time_scaled(
    cluster: Cluster, tmp_path: Path
) -> None:
    cluster.router()
    perception = cluster.perception("--rate-hz", "40")
    original = tmp_path / "original.mcap"
    first = start_recorder(cluster, original, "--no-viz")
    time.sleep(2.0)
    perception.stop()
    assert first.stop() == 0
    sent, sent_times = recorded_obstacles(original)
    assert len(sent) >= 40
    again = tmp_path / "again.mcap"
    second = start_recorder(cluster, again, "--no-viz")
    replayed = cluster.tlgc(
        "replay", str(original), "--speed", "2", "--connect", cluster.endpoint
    )
    assert replayed.returncode == 0, replayed.stderr
    assert replayed.stdout.startswith("replayed ")
    assert int(replayed.stdout.split()[1]) >= 2 * len(sent) - 2  # and landmarks
    time.sleep(0.3)
    assert second.stop() == 0
    seqs, times = recorded_obstacles(again)
    assert seqs == sent
    recorded_span = (sent_times[-1] - sent_times[0]) / 1e9
    replay_span = (times[-1] - times[0]) / 1e9
    assert replay_span == pytest.approx(recorded_span / 2, abs=0.3)
    (_, message, msg), *_ = list(decoded_messages(again, [OBSTACLES]))
    (_, _m0, msg0), *_ = list(decoded_messages(original, [OBSTACLES]))
    assert msg == msg0  # the same message, back through msgpack
    assert message.log_time > _m0.log_time


def test_tlgc_viz_serves_the_session_live_on_loopback(cluster: Cluster) -> None:
    from ws_client import FoxgloveClient, listens_only_on_loopback

    from schemas.system import ServiceStatus, StatusRequest
    from services.common.health import alive
    from services.common.transport import request

    cluster.router()
    cluster.perception("--rate-hz", "20")
    cluster.spawn(
        "viz", "services.visualizer", ["--connect", cluster.endpoint, "--port", "0"]
    )
    cluster.wait_alive("router", "perception", "viz")
    with cluster.client() as session:
        (entry,) = [e for e in alive(session) if e.service == "viz"]
        key = f"tlgc/v1/status/viz/{entry.instance}"
        status = request(session, key, StatusRequest(), ServiceStatus, timeout=5)
    url = status.details["foxglove"]
    assert url.startswith("ws://127.0.0.1:")
    port = int(url.rsplit(":", 1)[1])
    assert listens_only_on_loopback(port)
    client = FoxgloveClient(port)
    try:
        channel = client.wait_channel("/viz/obstacles")
        assert channel["schemaName"] == "foxglove.SceneUpdate"
        client.subscribe("/viz/obstacles")
        _sub, log_time, payload = client.message()
        assert payload
        assert log_time > 0
        assert "/tf" in client.channels or client.wait_channel("/tf")
    finally:
        client.close()
