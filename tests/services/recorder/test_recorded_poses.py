"""Reproduced and executed poses in a recording, as Foxglove's own reader sees them.

The recorder's logic (:class:`Fanout` with a :class:`Visualizer`) writes an MCAP
file; the ``mcap`` library with ``mcap-protobuf-support``'s decoder reads it
back. Tool poses are arrows along the tool's x, y and z axes: the x arrow's
orientation is the tool's, a unit quaternion ``(x, y, z, w)``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from scipy.spatial.transform import Rotation

import tlgc
from schemas.base import Array, Message, to_wire
from schemas.orientation import Quaternion
from schemas.reproduction import ReproduceReply
from schemas.robot import JointTrajectory, RobotState
from schemas.skills import EncodeOptions, ModelReply, SkillInfo
from services.observation.fanout import Fanout
from services.observation.tap import Received
from services.recordings.writer import McapRecording
from services.scene.foxglove import SKILLS_TOPIC, robot_topic
from services.scene.geometry import MAX_POSES, mean_orientations, pose_samples
from services.scene.viewer import Visualizer

mcap_protobuf = pytest.importorskip("mcap_protobuf.decoder")

SKILL = "pour"


@pytest.fixture(scope="module")
def posed() -> tlgc.GeneralizedCylinder:
    positions, orientations = tlgc.data.synthetic_poses(
        "pour", n_demos=4, n_points=80, rng=np.random.default_rng(3)
    )
    return tlgc.encode(positions, orientations=orientations)


def _model_reply(model: tlgc.GeneralizedCylinder) -> ModelReply:
    blob = tlgc.model_to_bytes(model)
    info = SkillInfo(
        name=SKILL,
        revision=1,
        kind="learned",
        created_ns=1,
        n_demos=model.n_demos,
        n_points=model.n_points,
        has_orientation=model.has_orientation,
        options=EncodeOptions(),
        model_sha256=hashlib.sha256(blob).hexdigest(),
        model_size=len(blob),
    )
    return ModelReply(info=info, model=blob)


def _reproduction(positions: np.ndarray, orientations: np.ndarray) -> ReproduceReply:
    n = positions.shape[0]
    traj = JointTrajectory.from_arrays(
        ["a"], np.arange(n) * 0.01, np.zeros((n, 1)), np.zeros((n, 1)), np.zeros((n, 1))
    )
    return ReproduceReply(
        skill=SKILL,
        revision=1,
        robot="jaco",
        start=tuple(positions[0]),  # type: ignore[arg-type]
        cartesian_path=Array.from_numpy(positions),
        orientations=Array.from_numpy(orientations),
        path_times=Array.from_numpy(np.arange(n) * 0.01),
        trajectory=traj,
        duration=0.01 * (n - 1),
        time_optimal_duration=0.01 * (n - 1),
    )


def _state(t: int, mode: str, position: np.ndarray, turn: np.ndarray) -> RobotState:
    return RobotState(
        robot="jaco",
        stamp_ns=t,
        sim_time=t / 1e9,
        joint_names=["j1"],
        positions=[0.0],
        velocities=[0.0],
        ee_position=tuple(position),  # type: ignore[arg-type]
        ee_orientation=Quaternion.from_xyzw(turn.tolist()),
        mode=mode,  # type: ignore[arg-type]
        goal_id=SKILL if mode == "executing" else "",
    )


def _sample(key: str, msg: Message, t: int) -> Received:
    encoding = f"application/msgpack;{msg.schema_name()}"
    return Received(key, encoding, to_wire(msg), "put", t, t)


def _decoded(path: Path, topic: str) -> list[Any]:
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[mcap_protobuf.DecoderFactory()])
        return [m for _s, _c, _m, m in reader.iter_decoded_messages(topics=[topic])]


def _poses(arrows: list[Any]) -> tuple[np.ndarray, np.ndarray]:
    """Tails (m, 3) and orientations (m, 4) x, y, z, w of decoded arrows."""
    tails = [(a.pose.position.x, a.pose.position.y, a.pose.position.z) for a in arrows]
    turns = [
        (
            a.pose.orientation.x,
            a.pose.orientation.y,
            a.pose.orientation.z,
            a.pose.orientation.w,
        )
        for a in arrows
    ]
    return np.array(tails), np.array(turns)


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (Rotation.from_quat(a).inv() * Rotation.from_quat(b)).magnitude()


def test_reproduced_and_executed_poses_are_recorded_as_tool_axes(
    tmp_path: Path, posed: tlgc.GeneralizedCylinder
) -> None:
    poses = tlgc.reproduce(posed, posed.directrix[0] + 0.005)
    assert isinstance(poses, tlgc.Poses)
    executed = Rotation.from_euler("x", np.linspace(0.0, 1.2, 40)[:, None]).as_quat()
    line = np.linspace((0.3, 0.0, 0.2), (0.3, 0.2, 0.2), 40)
    path = tmp_path / "poses.mcap"
    recording = McapRecording(path, chunk_size=4096)
    # Every state drawn (the recorder draws 30 a second).
    rec = Fanout(recording, visualizer=Visualizer(), viz_rate_hz=1e6)
    rec.record_model(_model_reply(posed), 1_000)
    rec.record(
        _sample(
            "tlgc/v1/skills/reproductions",
            _reproduction(poses.positions, poses.orientations),
            2_000,
        )
    )
    t = 3_000_000_000
    for i in range(40):
        t += 10_000_000
        rec.record(
            _sample(
                "tlgc/v1/robots/jaco/state",
                _state(t, "executing", line[i], executed[i]),
                t,
            )
        )
    t += 10_000_000
    rec.record(
        _sample(
            "tlgc/v1/robots/jaco/state", _state(t, "idle", line[-1], executed[-1]), t
        )
    )
    recording.close()

    # The executed path's entity: 3 arrows at each of MAX_POSES states.
    (update,) = _decoded(path, robot_topic("jaco", "executed"))
    (entity,) = update.entities
    keep = pose_samples(40)
    assert len(entity.arrows) == 3 * len(keep) == 3 * MAX_POSES
    tails, turns = _poses(entity.arrows)
    np.testing.assert_allclose(np.linalg.norm(turns, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(tails[::3], line[keep], atol=1e-12)
    assert _angles(turns[::3], executed[keep]).max() < 1e-9
    # The y and z arrows point along the tool's y and z axes.
    tool = Rotation.from_quat(executed[keep]).as_matrix()
    for axis in (1, 2):
        along = Rotation.from_quat(turns[axis::3]).apply([1.0, 0.0, 0.0])
        np.testing.assert_allclose(along, tool[:, :, axis], atol=1e-12)

    # The skill's last scene: its mean axes, the reproduction's, the execution's.
    last = _decoded(path, SKILLS_TOPIC)[-1]
    (skill,) = last.entities
    k = len(pose_samples(posed.n_points))
    assert len(skill.arrows) == 3 * (k + k + len(keep))
    tails, turns = _poses(skill.arrows)
    np.testing.assert_allclose(np.linalg.norm(turns, axis=1), 1.0, atol=1e-12)
    mean = mean_orientations(posed)
    assert mean is not None
    at = pose_samples(posed.n_points)
    assert _angles(turns[: 3 * k : 3], mean[at]).max() < 1e-9
    reproduced = slice(3 * k, 6 * k, 3)
    np.testing.assert_allclose(tails[reproduced], poses.positions[at], atol=1e-12)
    assert _angles(turns[reproduced], poses.orientations[at]).max() < 1e-9
    assert _angles(turns[6 * k :: 3], executed[keep]).max() < 1e-9
    # Reproduced axes are opaque, executed ones fainter.
    alphas = [a.color.a for a in skill.arrows]
    assert min(alphas[3 * k : 6 * k]) > max(alphas[6 * k :])


def test_a_skill_without_orientation_draws_no_axes(tmp_path: Path) -> None:
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=3, n_points=60, rng=np.random.default_rng(2)
    )
    model = tlgc.encode(demos)
    path = tmp_path / "positions.mcap"
    recording = McapRecording(path, chunk_size=4096)
    Fanout(recording, visualizer=Visualizer()).record_model(_model_reply(model), 1_000)
    recording.close()
    (update,) = _decoded(path, SKILLS_TOPIC)
    (entity,) = update.entities
    assert len(entity.lines) == model.n_demos + 1
    assert len(entity.arrows) == 0
