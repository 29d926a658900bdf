"""Lists (and point clouds) in perception's and reproduction's messages are bounded.

A long list is refused with a short error, and a request outside the ranges the
maths handles is refused by the schema before it reaches tlgc.
"""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from pydantic import ValidationError

from schemas import Array, LandmarkSet, ObstacleSet, PointCloud, WireError
from schemas.base import from_wire
from schemas.reproduction import (
    MAX_GAMMA,
    MAX_REGULARIZATION,
    Generalization,
    ReproduceReply,
    ReproduceRequest,
)
from schemas.world import (
    MAX_CLOUD_POINTS,
    MAX_LANDMARKS,
    MAX_OBSTACLES,
    Landmark,
    Obstacle,
    Sphere,
)


def _landmarks(n: int) -> list[Landmark]:
    return [Landmark(name=f"l{i}", position=(i, 0, 0)) for i in range(n)]


def test_landmark_sets_hold_at_most_max_landmarks() -> None:
    assert (
        len(
            LandmarkSet(
                stamp_ns=0, seq=0, landmarks=_landmarks(MAX_LANDMARKS)
            ).landmarks
        )
        == MAX_LANDMARKS
    )
    with pytest.raises(ValidationError, match=f"at most {MAX_LANDMARKS} items"):
        LandmarkSet(stamp_ns=0, seq=0, landmarks=_landmarks(MAX_LANDMARKS + 1))


def test_obstacle_sets_hold_at_most_max_obstacles() -> None:
    ball = Sphere(center=(0, 0, 0), radius=0.1)
    many = [Obstacle(id=f"o{i}", geometry=ball) for i in range(MAX_OBSTACLES + 1)]
    ObstacleSet(stamp_ns=0, seq=0, obstacles=many[:-1])
    with pytest.raises(ValidationError, match=f"at most {MAX_OBSTACLES} items"):
        ObstacleSet(stamp_ns=0, seq=0, obstacles=many)


def test_point_clouds_hold_at_most_max_cloud_points() -> None:
    PointCloud(points=Array.from_numpy(np.zeros((MAX_CLOUD_POINTS, 3))))
    with pytest.raises(ValidationError, match=f"at most {MAX_CLOUD_POINTS} points"):
        PointCloud(points=Array.from_numpy(np.zeros((MAX_CLOUD_POINTS + 1, 3))))


def test_a_million_landmarks_on_the_wire_give_a_short_error() -> None:
    item = {"name": "box", "position": [0.0, 0.0, 0.0]}
    payload = msgpack.packb(
        {"schema_version": 2, "stamp_ns": 0, "seq": 0, "landmarks": [item] * 10**6}
    )
    with pytest.raises(WireError, match=f"at most {MAX_LANDMARKS} items") as err:
        from_wire(LandmarkSet, payload)
    assert len(str(err.value)) < 1000


def test_generalization_sources_and_reply_lists_are_bounded() -> None:
    with pytest.raises(ValidationError, match=f"at most {MAX_LANDMARKS} items"):
        Generalization(source=_landmarks(MAX_LANDMARKS + 1))
    fields = ReproduceReply.model_fields
    for name, bound in (
        ("moved_landmarks", MAX_LANDMARKS),
        ("obstacles", MAX_OBSTACLES),
    ):
        assert any(
            getattr(m, "max_length", None) == bound for m in fields[name].metadata
        )


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("gamma", 1e308),
        ("gamma", MAX_GAMMA * 2),
        ("gamma", -1.0),
        ("gamma", float("inf")),
        ("eta_f", 1.5),
        ("eta_f", float("nan")),
    ],
)
def test_reproduce_requests_refuse_ratios_the_maths_does_not_handle(
    field: str, value: float
) -> None:
    with pytest.raises(ValidationError, match=field):
        ReproduceRequest(skill="reach", robot="panda", **{field: value})


@pytest.mark.parametrize("value", [1e308, MAX_REGULARIZATION * 2, -1.0, float("nan")])
def test_generalization_refuses_regularizations_out_of_range(value: float) -> None:
    with pytest.raises(ValidationError, match="regularization"):
        Generalization(regularization=value)
    Generalization(regularization=MAX_REGULARIZATION)
