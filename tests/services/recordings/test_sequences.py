"""Lost messages: counted against the senders' numbers and reported by inspect."""

from __future__ import annotations

from pathlib import Path

from schemas.base import Message, to_wire
from schemas.orientation import Quaternion
from schemas.robot import RobotState
from schemas.skills import ModelUpdate
from schemas.world import ObstacleSet
from services.observation.fanout import Fanout
from services.observation.tap import Received
from services.recordings.sequences import Sequences
from services.recordings.summary import summarize
from services.recordings.writer import McapRecording
from services.scene.viewer import Visualizer

STATE = "tlgc/v1/robots/jaco/state"
OBSTACLES = "tlgc/v1/world/obstacles"


def test_missing_numbers_count_as_lost_and_a_restart_starts_a_new_run() -> None:
    seqs = Sequences()
    for n in [0, 1, 2, 5, 6, 4, 9]:  # 3, 7, 8 lost; 4 came late
        seqs.feed("a", n)
    for n in [0, 1, 3]:  # restarted: 2 lost
        seqs.feed("a", n)
    for n in range(10):
        seqs.feed("b", n)
    counts = seqs.counts()
    assert (counts["a"].received, counts["a"].lost, counts["a"].runs) == (10, 4, 2)
    assert (counts["b"].received, counts["b"].lost, counts["b"].runs) == (10, 0, 1)


def _received(key: str, msg: Message, i: int) -> Received:
    t = 1_000_000_000 + i * 1_000_000
    return Received(
        key, f"application/msgpack;{msg.schema_name()}", to_wire(msg), "put", t, t
    )


def _state(seq: int) -> RobotState:
    return RobotState(
        robot="jaco",
        stamp_ns=seq,
        sim_time=seq / 100,
        joint_names=["j1"],
        positions=[0.0],
        velocities=[0.0],
        ee_position=(0.0, 0.0, 0.2),
        ee_orientation=Quaternion.identity(),
        seq=seq,
    )


def test_inspect_reports_the_numbers_a_publisher_skipped(tmp_path: Path) -> None:
    path = tmp_path / "gaps.mcap"
    recording = McapRecording(path, chunk_size=4096)
    fanout = Fanout(recording, visualizer=Visualizer())
    sent = range(3000)
    skipped = {s for s in sent if s % 100 == 7}  # what congestion dropped
    for i, s in enumerate(sent):
        if s not in skipped:
            fanout.record(_received(STATE, _state(s), i))
        fanout.record(_received(OBSTACLES, ObstacleSet(stamp_ns=i, seq=s), i))
    for s in (0, 1, 3):  # the learner's updates, over two skills: 2 is missing
        update = ModelUpdate(
            name=f"s{s % 2}", event="learned", revision=1, stamp_ns=s, seq=s
        )
        fanout.record(_received(f"tlgc/v1/skills/updates/s{s % 2}", update, 5000))
    fanout.close()
    recording.close()
    summary = summarize(path)
    states = summary.sequences[STATE]
    assert (states.received, states.lost) == (len(sent) - len(skipped), len(skipped))
    assert summary.sequences[OBSTACLES].lost == 0
    assert summary.sequences[ModelUpdate.schema_name()].lost == 1
    text = summary.text()
    assert f"sequence gaps: {len(skipped) + 1} messages LOST" in text
    assert f"{STATE}: {len(skipped)} lost of {len(sent)}" in text
    assert summary.as_dict()["sequences"][STATE]["lost"] == len(skipped)
