"""Scene updates as Foxglove's official reader sees them: every primitive has a pose."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Schema

import tlgc
from schemas.orientation import Quaternion
from schemas.world import Landmark, LandmarkSet, Obstacle, ObstacleSet, Sphere
from services.recordings.writer import McapRecording
from services.scene.foxglove import (
    OBSTACLES_TOPIC,
    SKILLS_TOPIC,
    VizMessage,
    landmark_frames,
    obstacles_update,
)
from services.scene.viewer import Visualizer, _Skill

mcap_protobuf = pytest.importorskip("mcap_protobuf.decoder")


def _scene_updates(path: Path) -> list[object]:
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[mcap_protobuf.DecoderFactory()])
        return [
            msg
            for _s, _c, _m, msg in reader.iter_decoded_messages(
                topics=[SKILLS_TOPIC, OBSTACLES_TOPIC]
            )
        ]


def _is_identity(pose: object) -> bool:
    p, q = pose.position, pose.orientation  # type: ignore[attr-defined]
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w) == (0, 0, 0, 0, 0, 0, 1)


def test_lines_and_triangles_carry_the_identity_pose(tmp_path: Path) -> None:
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=3, n_points=60, rng=np.random.default_rng(2)
    )
    model = tlgc.encode(demos, cross_section="circle")
    viewer = Visualizer()
    skill = viewer._skill_update("reach", _Skill(model), 1_000)  # a fetched model
    ball = Obstacle(id="ball", geometry=Sphere(center=(0.1, 0.2, 0.3), radius=0.05))
    obstacles = ObstacleSet(stamp_ns=5, seq=0, obstacles=[ball])
    path = tmp_path / "scene.mcap"
    recording = McapRecording(path)
    recording.write_viz(skill)
    recording.write_viz(
        VizMessage.of(OBSTACLES_TOPIC, obstacles_update(obstacles), 2_000)
    )
    recording.close()

    skill_msg, obstacle_msg = _scene_updates(path)
    (entity,) = skill_msg.entities  # type: ignore[attr-defined]
    assert len(entity.lines) == model.n_demos + 1
    primitives = [*entity.lines, *entity.triangles]
    assert all(p.HasField("pose") for p in primitives)
    assert all(_is_identity(p.pose) for p in primitives)
    sphere = obstacle_msg.entities[0].spheres[0]  # type: ignore[attr-defined]
    assert sphere.HasField("pose")
    assert sphere.pose.position.z == pytest.approx(0.3)


def _decoded(msg: object) -> object:
    """A Foxglove message as its readers see it: decoded from its protobuf schema."""
    schema = msg.get_schema()  # type: ignore[attr-defined]
    record = Schema(id=1, name=schema.name, encoding=schema.encoding, data=schema.data)
    factory = mcap_protobuf.DecoderFactory()
    return factory.decoder_for("protobuf", record)(msg.encode())  # type: ignore[attr-defined]


def test_landmark_frames_carry_the_named_quaternion_field_by_field() -> None:
    turned = Quaternion(x=0.0, y=0.0, z=0.6, w=0.8)
    landmarks = LandmarkSet(
        stamp_ns=5,
        seq=0,
        landmarks=[
            Landmark(name="box", position=(0.1, 0.2, 0.3), orientation=turned),
            Landmark(name="cup", position=(0.0, 0.0, 0.0)),
        ],
    )
    transforms, poses = (_decoded(m) for m in landmark_frames(landmarks))
    box, cup = transforms.transforms  # type: ignore[attr-defined]
    assert box.child_frame_id == "landmark/box"
    r = box.rotation
    assert (r.x, r.y, r.z, r.w) == turned.xyzw
    assert (cup.rotation.x, cup.rotation.w) == (0.0, 1.0)  # none: the identity
    q = poses.poses[0].orientation  # type: ignore[attr-defined]
    assert (q.x, q.y, q.z, q.w) == turned.xyzw
