"""The learner's handlers with skills that carry the tool's orientation."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import msgpack
import numpy as np
import pytest

import tlgc
from schemas import (
    Array,
    CorrectedDemo,
    LearnRequest,
    ModelRequest,
    ModelUpdate,
    Refinement,
    WireError,
    from_wire,
    to_wire,
)
from services.common.transport import error_reply
from services.learner.handler import Learner, learner_errors
from services.learner.store import SqliteModelStore

Demos = tuple[list[np.ndarray], list[np.ndarray]]


@pytest.fixture(scope="module")
def poses() -> Demos:
    return tlgc.data.synthetic_poses(
        "pour", n_demos=4, n_points=60, rng=np.random.default_rng(8)
    )


@pytest.fixture
def updates() -> list[ModelUpdate]:
    return []


@pytest.fixture
def learner(tmp_path: Path, updates: list[ModelUpdate]) -> Iterator[Learner]:
    with SqliteModelStore(tmp_path / "skills.sqlite3") as store:
        yield Learner(store, on_update=updates.append)


def pour_request(poses: Demos, **fields: object) -> LearnRequest:
    positions, orientations = poses
    return LearnRequest.from_arrays(
        "pour", positions, orientations=orientations, **fields
    )


def same_rotations(a: np.ndarray, b: np.ndarray, atol: float = 1e-9) -> bool:
    """Tell whether two (n, 4) quaternion arrays are the same rotations (q ~ -q)."""
    return bool(np.allclose(np.abs(np.sum(a * b, axis=-1)), 1.0, atol=atol))


def test_a_skill_learnt_with_orientations_says_so_everywhere(
    learner: Learner, poses: Demos, updates: list[ModelUpdate]
) -> None:
    reply = learner.learn(pour_request(poses))
    assert reply.info.has_orientation
    assert updates[-1].info is not None
    assert updates[-1].info.has_orientation
    got = learner.get_model(ModelRequest(name="pour"))
    assert got.info == reply.info
    model = tlgc.model_from_bytes(got.model)
    assert model.has_orientation
    expected = tlgc.encode(poses[0], orientations=poses[1])
    assert model.orientations is not None
    assert expected.orientations is not None
    np.testing.assert_array_equal(model.orientations.mean, expected.orientations.mean)
    position_only = learner.learn(LearnRequest.from_arrays("reach", poses[0]))
    assert not position_only.info.has_orientation
    assert not learner.get_model(ModelRequest(name="reach")).info.has_orientation


def test_the_geometry_carries_the_mean_orientation_in_the_world(
    learner: Learner, poses: Demos
) -> None:
    learner.learn(pour_request(poses))
    reply = learner.get_model(ModelRequest(name="pour", include_geometry=True))
    assert reply.geometry is not None
    assert reply.geometry.orientations is not None
    world = reply.geometry.orientations.to_numpy()
    # From the directrix's start with the default (mean) orientation, the
    # reproduction is the directrix with the mean orientation at every point.
    model = tlgc.model_from_bytes(reply.model)
    reproduced = tlgc.reproduce(model, model.directrix[0])
    assert isinstance(reproduced, tlgc.Poses)
    assert world.shape == (model.n_points, 4)
    assert same_rotations(world, reproduced.orientations)
    learner.learn(LearnRequest.from_arrays("reach", poses[0]))
    plain = learner.get_model(ModelRequest(name="reach", include_geometry=True))
    assert plain.geometry is not None
    assert plain.geometry.orientations is None


def test_a_repeated_request_still_says_it_has_orientation(
    learner: Learner, poses: Demos
) -> None:
    req = pour_request(poses, request_id="a" * 16)
    first = learner.learn(req)
    again = learner.learn(req)
    assert again.info == first.info
    assert again.info.has_orientation


def test_a_corrected_demo_brings_its_orientations(
    learner: Learner, poses: Demos
) -> None:
    learner.learn(pour_request(poses))
    positions, orientations = poses
    demo = CorrectedDemo(
        demo=Array.from_numpy(positions[0] + 0.002),
        orientation=Array.from_numpy(orientations[0]),
    )
    refined = learner.refine(Refinement(name="pour", correction=demo))
    assert (refined.info.n_demos, refined.info.revision) == (5, 2)
    assert refined.info.has_orientation
    model = tlgc.model_from_bytes(learner.get_model(ModelRequest(name="pour")).model)
    assert model.orientations is not None
    assert model.orientations.demos.shape[0] == 5


@pytest.mark.parametrize("skill", ["pour", "reach"])
def test_a_demo_without_or_with_unwanted_orientations_is_refused_by_name(
    learner: Learner, poses: Demos, skill: str
) -> None:
    positions, orientations = poses
    learner.learn(pour_request(poses))
    learner.learn(LearnRequest.from_arrays("reach", positions))
    # The pour needs the new demo's orientations; the reach has none to add to.
    turns = Array.from_numpy(orientations[1]) if skill == "reach" else None
    demo = CorrectedDemo(demo=Array.from_numpy(positions[1]), orientation=turns)
    with pytest.raises(tlgc.InvalidInput, match="orientation") as info:
        learner.refine(Refinement(name=skill, correction=demo))
    err = error_reply(info.value, "tlgc.Refinement/v1", learner_errors)
    assert err.code == "invalid_input"
    assert "orientation" in err.message
    # Nothing was stored, and the learner goes on serving.
    assert learner.get_model(ModelRequest(name=skill)).info.revision == 1
    assert learner.learn(pour_request(poses)).info.revision == 2


def bad_learn(poses: Demos, row: np.ndarray, demo: int = 1) -> WireError:
    """Return the decoding error of a learn whose ``demo`` has ``row`` first."""
    wire = msgpack.unpackb(to_wire(pour_request(poses)))
    q = poses[1][demo].copy()
    q[0] = row
    wire["orientations"][demo] = {
        "dtype": "float64",
        "shape": list(q.shape),
        "data": q.tobytes(),
    }
    with pytest.raises(WireError) as info:
        from_wire(LearnRequest, msgpack.packb(wire))
    return info.value


@pytest.mark.parametrize(
    ("row", "named"),
    [
        ((0.0, 0.0, 0.0, 2.0), "quaternion 0 (x, y, z, w) must have norm 1, got 2"),
        ((np.nan, 0.0, 0.0, 1.0), "NaN"),
    ],
    ids=["not unit", "NaN"],
)
def test_bad_orientations_get_an_error_naming_the_demo_and_the_learner_serves_on(
    learner: Learner, poses: Demos, row: tuple[float, ...], named: str
) -> None:
    exc = bad_learn(poses, np.array(row))
    err = error_reply(exc, "tlgc.LearnRequest/v1", learner_errors)
    assert err.code == "invalid_request"
    assert "orientations.1: " in err.message
    assert named in err.message
    assert learner.learn(pour_request(poses)).info.revision == 1


def test_a_demo_with_the_wrong_count_of_orientations_is_named(
    learner: Learner, poses: Demos
) -> None:
    positions, orientations = poses
    wire = msgpack.unpackb(to_wire(pour_request(poses)))
    short = orientations[2][:-3]
    wire["orientations"][2] = Array.from_numpy(short).model_dump()
    with pytest.raises(WireError) as info:
        from_wire(LearnRequest, msgpack.packb(wire))
    err = error_reply(info.value, "tlgc.LearnRequest/v1", learner_errors)
    assert err.code == "invalid_request"
    n = len(positions[2])
    assert f"orientations[2] has {n - 3} quaternions, demos[2] {n} points" in (
        err.message
    )
    assert learner.learn(pour_request(poses)).info.revision == 1
