"""Both MCAP writers write the same file contents, as ``mcap``'s reader reads them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from schemas.base import Array, to_wire
from schemas.orientation import Quaternion
from schemas.robot import RobotState
from schemas.world import Obstacle, ObstacleSet, PointCloud, Sphere
from services.observation.fanout import Fanout
from services.observation.tap import Received
from services.recordings.backends import WriterName
from services.recordings.recover import recover
from services.recordings.writer import McapRecording
from services.scene.viewer import Visualizer

OBSTACLES = "tlgc/v1/world/obstacles"


def _samples() -> list[Received]:
    out = []
    for i in range(300):
        cloud = PointCloud(points=Array.from_numpy(np.full((3, 3), i * 0.01)))
        msg = ObstacleSet(
            stamp_ns=i,
            seq=i,
            obstacles=[
                Obstacle(id="b", geometry=Sphere(center=(0, 0, 0.1), radius=0.05)),
                Obstacle(id="c", geometry=cloud),
            ],
        )
        t = 1_000_000_000 + i * 10_000_000
        out.append(
            Received(
                OBSTACLES,
                f"application/msgpack;{msg.schema_name()}",
                to_wire(msg),
                "put",
                t,
                t - 7,
            )
        )
        state = RobotState(
            robot="jaco",
            stamp_ns=t,
            sim_time=i / 100,
            joint_names=["j1"],
            positions=[0.1 * i],
            velocities=[0.0],
            ee_position=(0.01 * i, 0.0, 0.2),
            ee_orientation=Quaternion.identity(),
            mode="executing" if 100 <= i < 200 else "idle",
            goal_id="reach" if 100 <= i < 200 else "",
        )
        key = "tlgc/v1/robots/jaco/state"
        out.append(
            Received(
                key,
                f"application/msgpack;{state.schema_name()}",
                to_wire(state),
                "put",
                t + 1,
                t - 6,
            )
        )
    out.append(Received("tlgc/v1/notes", "text/plain", b"hello", "put", 5_000_000_000))
    out.append(
        Received(OBSTACLES, "application/msgpack", b"\xc1", "put", 5_000_000_001)
    )
    return out


def _record(path: Path, writer: WriterName) -> None:
    recording = McapRecording(path, chunk_size=8192, writer=writer)
    fanout = Fanout(recording, visualizer=Visualizer())
    recording.add_metadata("tlgc.session", {"session": "s"})
    for sample in _samples():
        fanout.record(sample)
    fanout.record_liveliness("tlgc/v1/alive/learner/abc", True, 6_000_000_000)
    fanout.close()
    recording.close()


def _contents(path: Path) -> dict[str, Any]:
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        assert summary.statistics is not None
        messages = [
            (
                c.topic,
                c.message_encoding,
                tuple(sorted(c.metadata.items())),
                (s.name, s.encoding, s.data) if s else None,
                m.log_time,
                m.data,
            )
            for s, c, m in reader.iter_messages(log_time_order=True)
        ]
        metadata = [(m.name, m.metadata) for m in reader.iter_metadata()]
    stats = summary.statistics
    return {
        "messages": messages,
        "metadata": metadata,
        "counts": (stats.message_count, stats.channel_count, stats.schema_count),
        "indexed": len(summary.chunk_indexes) == stats.chunk_count > 1,
    }


def test_both_writers_write_the_same_contents(tmp_path: Path) -> None:
    _record(tmp_path / "mcap.mcap", "mcap")
    _record(tmp_path / "foxglove.mcap", "foxglove")
    python, rust = (
        _contents(tmp_path / "mcap.mcap"),
        _contents(tmp_path / "foxglove.mcap"),
    )
    assert python["indexed"]
    assert rust["indexed"]
    assert len(python["messages"]) > 600
    assert {m[1] for m in python["messages"]} == {
        "json",
        "protobuf",
        "text/plain",
        "application/msgpack",
    }
    assert rust == python


@pytest.mark.parametrize("writer", ["mcap", "foxglove"])
def test_a_cut_file_of_either_writer_recovers(
    tmp_path: Path, writer: WriterName
) -> None:
    path = tmp_path / "s.mcap"
    _record(path, writer)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])  # what a kill -9 leaves
    report = recover(cut, tmp_path / "out.mcap")
    assert not report.was_complete
    assert 0 < report.messages < len(_contents(path)["messages"])
    recovered = _contents(tmp_path / "out.mcap")["messages"]
    assert recovered == _contents(path)["messages"][: len(recovered)]
