"""``tlgc inspect``'s counts are the recorder's, and long summaries report progress."""

from __future__ import annotations

import json
from pathlib import Path

from mcap.writer import Writer

from schemas.base import to_wire
from schemas.orientation import Quaternion
from schemas.robot import RobotState
from services.observation.fanout import Fanout
from services.observation.tap import Received
from services.recordings.channels import describe_counts
from services.recordings.recover import recover
from services.recordings.summary import summarize
from services.recordings.writer import McapRecording
from services.scene.viewer import Visualizer

STATE = "tlgc/v1/robots/jaco/state"


def _state(i: int) -> Received:
    executing = 50 <= i % 200 < 150
    msg = RobotState(
        robot="jaco",
        stamp_ns=i,
        sim_time=i / 100,
        joint_names=["j1"],
        positions=[0.01 * i],
        velocities=[0.0],
        ee_position=(0.001 * i, 0.0, 0.2),
        ee_orientation=Quaternion.identity(),
        mode="executing" if executing else "idle",
        goal_id=f"g{i // 200}" if executing else "",
    )
    t = 1_000_000_000 + i * 10_000_000
    encoding = f"application/msgpack;{msg.schema_name()}"
    return Received(STATE, encoding, to_wire(msg), "put", t, t)


def _record(path: Path) -> McapRecording:
    recording = McapRecording(path, chunk_size=4096)
    fanout = Fanout(recording, visualizer=Visualizer())
    fanout.record_liveliness("tlgc/v1/alive/robot_driver.jaco/x", True, 900_000_000)
    for i in range(1000):
        fanout.record(_state(i))
    fanout.record(Received("tlgc/v1/notes", "text/plain", b"hi", "put", 20 * 10**9))
    fanout.close()
    recording.close()
    return recording


def test_inspect_counts_what_the_recorder_says_it_wrote(tmp_path: Path) -> None:
    path = tmp_path / "s.mcap"
    recording = _record(path)
    seen: list[tuple[int, int]] = []
    summary = summarize(path, progress=lambda done, total: seen.append((done, total)))
    assert summary.messages == recording.messages
    assert summary.kind_counts() == recording.counts()
    counts = recording.counts()
    assert counts["received"] == 1001  # 1000 states and one raw note
    assert counts["liveliness changes"] == 1
    assert counts["Foxglove"] > 0  # joint states and frames, rate-limited
    assert describe_counts(counts) in summary.text()
    assert summary.trajectories == {"jaco": 5}
    assert summary.goals == {"jaco": ["g0", "g1", "g2", "g3", "g4"]}
    assert len(seen) > 3
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)
    assert seen[-1] == (path.stat().st_size, path.stat().st_size)


def test_a_cut_file_is_summarized_and_recovered_with_progress(tmp_path: Path) -> None:
    path = tmp_path / "s.mcap"
    _record(path)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    seen: list[int] = []
    summary = summarize(cut, progress=lambda done, _total: seen.append(done))
    assert not summary.finished
    assert 0 < summary.messages < summarize(path).messages
    assert seen[-1] == cut.stat().st_size
    assert seen == sorted(seen)
    report = recover(cut, tmp_path / "out.mcap", progress=lambda d, t: None)
    assert report.messages == summary.messages
    assert "recovered" in report.text()
    assert "cut short" in report.text()
    again = summarize(tmp_path / "out.mcap")
    assert again.trajectories == summary.trajectories


def test_robot_states_of_a_recording_before_version_2_still_count(
    tmp_path: Path,
) -> None:
    # A recording of RobotState/v1, whose orientation was a (w, x, y, z) list.
    path = tmp_path / "v1.mcap"
    with path.open("wb") as f:
        writer = Writer(f)
        writer.start()
        schema = writer.register_schema("tlgc.RobotState/v1", "jsonschema", b"{}")
        channel = writer.register_channel(STATE, "json", schema)
        for i in range(300):
            state = {
                "schema_version": 1,
                "robot": "jaco",
                "ee_orientation": [1.0, 0.0, 0.0, 0.0],
                "mode": "executing" if 50 <= i % 150 < 100 else "idle",
                "goal_id": f"g{i // 150}",
                "seq": i,
            }
            data = json.dumps(state).encode()
            writer.add_message(channel, log_time=i, data=data, publish_time=i)
        writer.finish()
    summary = summarize(path)
    assert summary.trajectories == {"jaco": 2}
    assert summary.goals == {"jaco": ["g0", "g1"]}
