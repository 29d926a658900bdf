"""The recorder without the network: files, decoding, viz, recovery, settings."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

import tlgc
from schemas.base import Array, Message, from_json, to_json, to_wire
from schemas.codec import json_from_msgpack
from schemas.orientation import Quaternion
from schemas.reproduction import ReproduceReply
from schemas.robot import JointTrajectory, RobotState
from schemas.skills import (
    EncodeOptions,
    LearnRequest,
    ModelReply,
    ModelUpdate,
    SkillInfo,
    SkillList,
)
from schemas.system import ErrorReply, LivelinessChange
from schemas.world import (
    Landmark,
    LandmarkSet,
    Obstacle,
    ObstacleSet,
    PointCloud,
    Sphere,
)
from services.observation.fanout import Fanout
from services.observation.tap import Received
from services.recorder.main import RecorderSettings
from services.recordings.reader import JsonDecoderFactory, decoded_messages
from services.recordings.recover import recover, scan_records
from services.recordings.summary import summarize
from services.recordings.writer import McapRecording
from services.scene.foxglove import SKILLS_TOPIC
from services.scene.geometry import tube_mesh
from services.scene.viewer import Visualizer

mcap_protobuf = pytest.importorskip("mcap_protobuf.decoder")

OBSTACLES = "tlgc/v1/world/obstacles"
LANDMARKS = "tlgc/v1/world/landmarks"


# --- fixtures -----------------------------------------------------------------


@pytest.fixture(scope="module")
def model() -> tlgc.GeneralizedCylinder:
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=4, n_points=80, rng=np.random.default_rng(5)
    )
    return tlgc.encode(demos, cross_section="circle")


@pytest.fixture(scope="module")
def model_reply(model: tlgc.GeneralizedCylinder) -> ModelReply:
    blob = tlgc.model_to_bytes(model)
    info = SkillInfo(
        name="reach",
        revision=1,
        kind="learned",
        created_ns=1,
        n_demos=model.n_demos,
        n_points=model.n_points,
        options=EncodeOptions(cross_section="circle"),
        model_sha256=hashlib.sha256(blob).hexdigest(),
        model_size=len(blob),
    )
    return ModelReply(info=info, model=blob)


def obstacle_set(seq: int) -> ObstacleSet:
    cloud = PointCloud(
        points=Array.from_numpy(np.random.default_rng(seq).random((5, 3)))
    )
    return ObstacleSet(
        stamp_ns=1_000 + seq,
        seq=seq,
        obstacles=[
            Obstacle(id="ball", geometry=Sphere(center=(0.1, 0.2, 0.3), radius=0.05)),
            Obstacle(id="cloud", geometry=cloud),
        ],
    )


def landmark_set(seq: int) -> LandmarkSet:
    return LandmarkSet(
        stamp_ns=2_000 + seq,
        seq=seq,
        landmarks=[
            Landmark(name="start", position=(0.0, 0.1, 0.2)),
            Landmark(
                name="box", position=(0.3, 0.0, 0.1), orientation=Quaternion.identity()
            ),
        ],
    )


def robot_state(stamp: int, mode: str, goal: str, x: float) -> RobotState:
    return RobotState(
        robot="jaco",
        stamp_ns=stamp,
        sim_time=stamp / 1e9,
        joint_names=["j1", "j2"],
        positions=[0.1, x],
        velocities=[0.0, 0.5],
        ee_position=(x, 0.0, 0.2),
        ee_orientation=Quaternion.identity(),
        mode=mode,  # type: ignore[arg-type]
        goal_id=goal,
    )


def messages_of_every_kind(reply: ModelReply) -> list[Message]:
    demos = [np.linspace((0, 0, 0), (1, 1, 1), 7), np.linspace((0, 1, 0), (1, 0, 1), 9)]
    traj = JointTrajectory.from_arrays(
        ["a", "b"],
        np.arange(3) * 0.1,
        np.zeros((3, 2)),
        np.ones((3, 2)),
        np.zeros((3, 2)),
    )
    return [
        obstacle_set(0),
        landmark_set(0),
        LearnRequest.from_arrays(
            "reach", demos, times=[np.arange(7.0), np.arange(9.0)]
        ),
        ModelUpdate(
            name="reach", event="learned", revision=1, stamp_ns=5, info=reply.info
        ),
        reply,
        ErrorReply(code="busy", message="try again"),
        SkillList(names=["a", "b"], revisions=[1, 2], updated_ns=[3, 4]),
        robot_state(7, "executing", "g", 0.25),
        ReproduceReply(
            skill="reach",
            revision=1,
            robot="jaco",
            start=(0.0, 0.0, 0.0),
            cartesian_path=Array.from_numpy(np.zeros((3, 3))),
            path_times=Array.from_numpy(np.arange(3.0)),
            trajectory=traj,
            duration=0.2,
            time_optimal_duration=0.1,
        ),
    ]


def recorder_for(path: Path, **kwargs: object) -> Fanout:
    return Fanout(McapRecording(path, chunk_size=4096), **kwargs)  # type: ignore[arg-type]


def sample(key: str, msg: Message, t: int, *, fmt: str = "msgpack") -> Received:
    media = "application/json" if fmt == "json" else "application/msgpack"
    payload = to_json(msg) if fmt == "json" else to_wire(msg)
    return Received(key, f"{media};{msg.schema_name()}", payload, "put", t, t - 5)


def all_messages(path: Path) -> Iterator[tuple[str, str, bytes, int, int]]:
    with path.open("rb") as f:
        for _s, channel, message in make_reader(f).iter_messages(log_time_order=True):
            yield (
                channel.topic,
                channel.message_encoding,
                message.data,
                message.log_time,
                message.publish_time,
            )


# --- the JSON form ------------------------------------------------------------


def test_transcoding_gives_the_models_own_json(model_reply: ModelReply) -> None:
    for msg in messages_of_every_kind(model_reply):
        transcoded = json_from_msgpack(to_wire(msg))
        assert json.loads(transcoded) == json.loads(msg.model_dump_json())
        assert from_json(type(msg), transcoded) == msg


def test_transcoding_refuses_what_is_not_a_msgpack_map() -> None:
    from schemas.base import WireError

    with pytest.raises(WireError, match="msgpack"):
        json_from_msgpack(b"\xc1garbage")
    with pytest.raises(WireError, match="map"):
        json_from_msgpack(b"\x93\x01\x02\x03")  # a list


# --- raw channels -------------------------------------------------------------


def test_every_message_reads_back_as_it_was_sent(
    tmp_path: Path, model_reply: ModelReply
) -> None:
    path = tmp_path / "s.mcap"
    rec = recorder_for(path)
    sent = messages_of_every_kind(model_reply)
    for i, msg in enumerate(sent):
        rec.record(sample(f"tlgc/v1/test/{i}", msg, 100 + i, fmt="msgpack"))
        rec.record(sample(f"tlgc/v1/json/{i}", msg, 200 + i, fmt="json"))
    rec.recording.close()
    got: dict[str, Message] = {}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[JsonDecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None
        for schema, channel, _m, decoded in reader.iter_decoded_messages():
            assert channel.message_encoding == "json"
            assert schema is not None
            assert schema.encoding == "jsonschema"
            assert schema.name == type(decoded).schema_name()
            assert json.loads(schema.data)["$id"] == schema.name
            got[channel.topic] = decoded
    for i, msg in enumerate(sent):
        assert got[f"tlgc/v1/test/{i}"] == msg
        assert got[f"tlgc/v1/json/{i}"] == msg


@pytest.mark.parametrize("writer", ["mcap", "foxglove"])
def test_times_are_nanoseconds_as_received(tmp_path: Path, writer: str) -> None:
    path = tmp_path / "s.mcap"
    rec = Fanout(McapRecording(path, chunk_size=4096, writer=writer))  # type: ignore[arg-type]
    t = 1_797_000_000_123_456_789
    rec.record(sample(OBSTACLES, obstacle_set(1), t))
    rec.record(
        Received(
            OBSTACLES, "application/msgpack", to_wire(obstacle_set(2)), "put", t + 1
        )
    )
    rec.recording.close()
    rows = list(all_messages(path))
    # mcap's writer keeps the zenoh timestamp; foxglove-sdk's writes the log time
    stamped = t - 5 if writer == "mcap" else t
    assert [(r[3], r[4]) for r in rows] == [(t, stamped), (t + 1, t + 1)]


def test_unknown_keys_and_garbage_are_kept_as_raw_bytes(tmp_path: Path) -> None:
    path = tmp_path / "s.mcap"
    rec = recorder_for(path)
    rec.record(Received("tlgc/v1/other/thing", "text/plain", b"hello", "put", 1))
    rec.record(Received("tlgc/v1/other/thing", "zenoh/bytes", b"\x00\x01", "put", 2))
    garbage = f"application/msgpack;{ObstacleSet.schema_name()}"
    rec.record(Received(OBSTACLES, garbage, b"\xc1\xc1", "put", 3))
    rec.record(Received(OBSTACLES, garbage, b"", "delete", 4))
    rec.recording.close()
    rows = list(all_messages(path))
    assert [(r[0], r[1], r[2]) for r in rows] == [
        ("tlgc/v1/other/thing", "text/plain", b"hello"),
        ("tlgc/v1/other/thing", "zenoh/bytes", b"\x00\x01"),
        (OBSTACLES, garbage, b"\xc1\xc1"),
        (OBSTACLES, garbage, b""),
    ]
    assert rec.raw == 4
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    kinds = sorted(c.metadata["kind"] for c in summary.channels.values())
    assert kinds == ["delete", "put", "put", "put"]


def test_a_key_without_a_schema_in_its_encoding_uses_the_registry(
    tmp_path: Path,
) -> None:
    path = tmp_path / "s.mcap"
    rec = recorder_for(path)
    rec.record(
        Received(OBSTACLES, "application/msgpack", to_wire(obstacle_set(3)), "put", 1)
    )
    rec.recording.close()
    ((channel, _m, decoded),) = list(decoded_messages(path))
    assert decoded == obstacle_set(3)
    assert channel.metadata["zenoh_encoding"] == "application/msgpack"


def test_liveliness_changes_are_recorded(tmp_path: Path) -> None:
    path = tmp_path / "s.mcap"
    rec = recorder_for(path)
    rec.record_liveliness("tlgc/v1/alive/learner/abc", True, 10)
    rec.record_liveliness("tlgc/v1/alive/learner/abc", False, 20)
    rec.recording.close()
    changes = [d for _c, _m, d in decoded_messages(path)]
    assert changes == [
        LivelinessChange(
            key="tlgc/v1/alive/learner/abc",
            service="learner",
            instance="abc",
            alive=True,
        ),
        LivelinessChange(
            key="tlgc/v1/alive/learner/abc",
            service="learner",
            instance="abc",
            alive=False,
        ),
    ]


# --- visualization ------------------------------------------------------------


def viz_messages(path: Path) -> list[tuple[str, str, object]]:
    out = []
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[mcap_protobuf.DecoderFactory()])
        for schema, channel, _m, msg in reader.iter_decoded_messages(
            topics=[c for c in _viz_topics(path)]
        ):
            assert schema is not None
            out.append((channel.topic, schema.name, msg))
    return out


def _viz_topics(path: Path) -> list[str]:
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return [
        c.topic for c in summary.channels.values() if c.message_encoding == "protobuf"
    ]


def test_the_session_is_drawn_in_foxgloves_schemas(
    tmp_path: Path, model_reply: ModelReply, model: tlgc.GeneralizedCylinder
) -> None:
    path = tmp_path / "s.mcap"
    rec = recorder_for(path, visualizer=Visualizer())
    rec.record(sample(OBSTACLES, obstacle_set(0), 1_000_000_000))
    rec.record(sample(LANDMARKS, landmark_set(0), 1_000_000_001))
    rec.record_model(model_reply, 1_000_000_002)
    states = [
        ("idle", ""),
        ("executing", "g1"),
        ("executing", "g1"),
        ("executing", "g1"),
        ("idle", ""),
    ]
    for i, (mode, goal) in enumerate(states):
        t = 2_000_000_000 + i * 100_000_000
        rec.record(
            sample("tlgc/v1/robots/jaco/state", robot_state(t, mode, goal, 0.1 * i), t)
        )
    rec.recording.close()
    viz = viz_messages(path)
    by_topic: dict[str, list[object]] = {}
    for topic, schema, msg in viz:
        by_topic.setdefault(topic, []).append(msg)
        assert schema.startswith("foxglove.")
    obstacles = by_topic["/viz/obstacles"][0]
    assert [e.id for e in obstacles.entities] == ["obstacle/ball", "obstacle/cloud"]
    assert obstacles.entities[0].spheres[0].size.x == pytest.approx(0.1)
    poses = by_topic["/viz/landmarks"][0]
    assert len(poses.poses) == 2
    frames = {t.child_frame_id for m in by_topic["/tf"] for t in m.transforms}
    assert {"landmark/start", "landmark/box", "jaco/ee"} <= frames
    (skill,) = by_topic["/viz/skills"]
    entity = skill.entities[0]
    assert entity.id == "skill/reach"
    assert len(entity.lines) == model.n_demos + 1  # demonstrations and the directrix
    tube = entity.triangles[0]
    assert len(tube.indices) % 3 == 0
    assert max(tube.indices) < len(tube.points)
    joints = by_topic["/viz/robots/jaco/joint_states"][-1]
    assert [j.name for j in joints.joints] == ["j1", "j2"]
    (executed,) = by_topic["/viz/robots/jaco/executed"]
    path_points = executed.entities[0].lines[0].points
    assert [p.x for p in path_points] == pytest.approx([0.1, 0.2, 0.3])


def test_a_published_reproduction_is_drawn_with_its_skill(
    tmp_path: Path, model_reply: ModelReply
) -> None:
    viz = Visualizer()
    viz.on_message("tlgc/v1/skills/model", model_reply, 1)
    (reproduction,) = [
        m for m in messages_of_every_kind(model_reply) if isinstance(m, ReproduceReply)
    ]
    (update,) = viz.on_message("tlgc/v1/skills/reproductions", reproduction, 2)
    assert update.topic == SKILLS_TOPIC
    assert update.schema_name == "foxglove.SceneUpdate"


def test_viz_is_rate_limited_per_key_and_raw_keeps_everything(tmp_path: Path) -> None:
    path = tmp_path / "s.mcap"
    rec = recorder_for(path, visualizer=Visualizer(), viz_rate_hz=10)
    for i in range(20):  # 20 messages in 0.19 s at 10 Hz: 2 drawn
        rec.record(sample(OBSTACLES, obstacle_set(i), 1_000_000_000 + i * 10_000_000))
    rec.recording.close()
    topics = [r[0] for r in all_messages(path)]
    assert topics.count(OBSTACLES) == 20
    assert topics.count("/viz/obstacles") == 2


def test_tube_mesh_joins_neighbouring_rings() -> None:
    rings = np.random.default_rng(0).random((4, 6, 3))
    vertices, indices = tube_mesh(rings)
    assert vertices.shape == (24, 3)
    assert indices.shape == (6 * 3 * 6,)
    tris = indices.reshape(-1, 3)
    assert (np.abs(tris // 6 - tris[:, :1] // 6) <= 1).all()  # within two rings


# --- summary and recovery -----------------------------------------------------


def session_file(path: Path, reply: ModelReply, n: int = 400) -> list[int]:
    rec = Fanout(McapRecording(path, chunk_size=2048, flush_interval_s=1e9))
    rec.recording.add_metadata("tlgc.session", {"session": "unit", "robots": "jaco"})
    seqs = []
    update = ModelUpdate(
        name="reach", event="learned", revision=1, stamp_ns=5, info=reply.info
    )
    rec.record(sample("tlgc/v1/skills/updates/reach", update, 10))
    for i in range(n):
        rec.record(sample(OBSTACLES, obstacle_set(i), 1_000 + i))
        seqs.append(i)
    goals = ["", "a", "a", "", "b", "b", "c", ""]
    for i, goal in enumerate(goals):
        mode = "executing" if goal else "idle"
        rec.record(
            sample(
                "tlgc/v1/robots/jaco/state",
                robot_state(5_000 + i, mode, goal, 0.1),
                5_000 + i,
            )
        )
    rec.recording.close()
    return seqs


def test_summary_counts_channels_skills_and_executions(
    tmp_path: Path, model_reply: ModelReply
) -> None:
    path = tmp_path / "s.mcap"
    session_file(path, model_reply)
    summary = summarize(path)
    assert summary.finished
    assert summary.messages == 1 + 400 + 8
    counts = {c.topic: c.count for c in summary.channels}
    assert counts[OBSTACLES] == 400
    assert summary.skills == [("reach", 1, "learned")]
    assert summary.trajectories == {"jaco": 3}
    assert summary.goals == {"jaco": ["a", "b", "c"]}
    text = summary.text()
    assert "skills learnt: 1" in text
    assert "trajectories executed: 3" in text
    assert "robots: jaco" in text
    assert json.dumps(summary.as_dict())


@pytest.mark.parametrize("keep", [0.35, 0.7, 0.97])
def test_a_cut_file_recovers_its_complete_chunks(
    tmp_path: Path, model_reply: ModelReply, keep: float
) -> None:
    path = tmp_path / "s.mcap"
    session_file(path, model_reply)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * keep)])  # what a kill -9 leaves
    with cut.open("rb") as f, pytest.raises(Exception):  # noqa: B017, PT011
        list(make_reader(f).iter_messages())
    scan = scan_records(cut)
    assert not scan.complete
    assert scan.chunks >= 1
    assert summarize(cut).finished is False
    out = tmp_path / "recovered.mcap"
    report = recover(cut, out)
    assert report.messages == len(scan.messages) > 0
    recovered = [d.seq for c, _m, d in decoded_messages(out) if c.topic == OBSTACLES]
    assert recovered == list(range(len(recovered)))  # a prefix, nothing invented
    summary = summarize(out)
    assert summary.finished
    assert "tlgc.session" in summary.metadata
    assert "tlgc.recovered" in summary.metadata


def test_recovering_a_finished_file_keeps_everything(
    tmp_path: Path, model_reply: ModelReply
) -> None:
    path = tmp_path / "s.mcap"
    session_file(path, model_reply)
    report = recover(path, tmp_path / "copy.mcap")
    assert report.was_complete
    assert report.messages == 1 + 400 + 8
    with pytest.raises(ValueError, match="differ"):
        recover(path, path)


# --- settings -----------------------------------------------------------------


def test_settings_from_environment(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    for name in ("TLGC_CONFIG", "TLGC_ROUTER"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("TLGC_RECORD_DIR", str(tmp_path))
    monkeypatch.setenv("TLGC_ROBOTS", "jaco, sawyer")
    monkeypatch.setenv("TLGC_VIZ", "false")
    monkeypatch.setenv("TLGC_SESSION", "lab-1")
    settings = RecorderSettings.from_flags()
    assert settings.robots == ["jaco", "sawyer"]
    assert settings.viz is False
    assert settings.output_path(settings.session_name()) == tmp_path / "lab-1.mcap"
    assert RecorderSettings.from_flags(output=tmp_path / "x.mcap").output_path("s") == (
        tmp_path / "x.mcap"
    )
    assert RecorderSettings(session=None).session_name(0) == "tlgc-19700101T000000Z"
