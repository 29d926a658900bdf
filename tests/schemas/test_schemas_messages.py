from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from schemas import (
    Array,
    CorrectedDemo,
    CorrectionPair,
    DeleteReply,
    DeleteRequest,
    EncodeOptions,
    ErrorReply,
    Landmark,
    LandmarkSet,
    LearnReply,
    LearnRequest,
    ListSkillsRequest,
    Message,
    ModelReply,
    ModelRequest,
    ModelUpdate,
    Obstacle,
    ObstacleSet,
    PointCloud,
    Quaternion,
    Refinement,
    ServiceStatus,
    SkillInfo,
    SkillList,
    Sphere,
    StatusRequest,
    from_json,
    from_wire,
    to_json,
    to_wire,
)
from schemas.registry import MESSAGES
from schemas.skills import CylinderGeometry

POINTS = np.linspace((0.0, 0.0, 0.0), (1.0, 0.5, 0.2), 20)
ANGLES = np.linspace(0.0, 1.0, 20)  # [rad], a turn about z
QUATERNIONS = np.column_stack(
    [np.zeros(20), np.zeros(20), np.sin(ANGLES / 2), np.cos(ANGLES / 2)]
)
INFO = SkillInfo(
    name="reach",
    revision=2,
    kind="refined",
    created_ns=1_700_000_000_000_000_000,
    n_demos=5,
    n_points=20,
    n_corrections=1,
    has_orientation=True,
    options=EncodeOptions(cross_section="circle", trim=(1, 2), margin=0.1),
    model_sha256="0" * 64,
    model_size=1234,
)
PAIR = CorrectionPair(
    original=Array.from_numpy(POINTS), corrected=Array.from_numpy(POINTS + 0.01)
)

EXAMPLES: dict[type[Message], Message] = {
    LearnRequest: LearnRequest.from_arrays(
        "reach",
        [POINTS, POINTS[:15] + 0.01],
        times=[np.arange(20.0), np.arange(15.0)],
        orientations=[np.tile((0.0, 0.0, 0.0, 1.0), (20, 1)), QUATERNIONS[:15]],
        options=EncodeOptions(cross_section="ellipse", alignment="dtw", n_points=30),
    ),
    LearnReply: LearnReply(info=INFO, encode_s=0.02),
    ListSkillsRequest: ListSkillsRequest(prefix="re"),
    SkillList: SkillList(names=["a", "b"], revisions=[1, 3], updated_ns=[5, 6]),
    ModelRequest: ModelRequest(name="reach", revision=2, include_geometry=True),
    ModelReply: ModelReply(
        info=INFO,
        model=b"PK\x03\x04 not really a zip",
        corrections=[PAIR],
        geometry=CylinderGeometry(
            directrix=Array.from_numpy(POINTS),
            frames=Array.from_numpy(np.tile(np.eye(3), (20, 1, 1))),
            arc_length=Array.from_numpy(np.linspace(0, 1, 20)),
            orientations=Array.from_numpy(QUATERNIONS),
        ),
    ),
    DeleteRequest: DeleteRequest(name="reach"),
    DeleteReply: DeleteReply(name="reach", deleted_revisions=2),
    ModelUpdate: ModelUpdate(
        name="reach", event="refined", revision=2, stamp_ns=7, info=INFO
    ),
    Refinement: Refinement(name="reach", base_revision=1, correction=PAIR),
    ObstacleSet: ObstacleSet(
        stamp_ns=1,
        seq=0,
        source="unseen_obstacle",
        obstacles=[
            Obstacle(id="ball", geometry=Sphere(center=(0.1, 0.2, 0.3), radius=0.05)),
            Obstacle(id="cloud", geometry=PointCloud(points=Array.from_numpy(POINTS))),
        ],
    ),
    LandmarkSet: LandmarkSet(
        stamp_ns=1,
        seq=3,
        landmarks=[
            Landmark(
                name="box",
                position=(0.0, 1.0, 2.0),
                orientation=Quaternion(x=0.0, y=0.0, z=0.6, w=0.8),
            ),
            Landmark(name="object", position=(0.5, 0.5, 0.0)),
        ],
    ),
    ErrorReply: ErrorReply(
        code="not_found", message="no skill 'x'", request_schema="tlgc.X/v1"
    ),
    StatusRequest: StatusRequest(),
    ServiceStatus: ServiceStatus(
        service="learner",
        instance="abc",
        version="0.1.0",
        pid=1,
        host="h",
        started_ns=2,
        details={"store": "/tmp/x"},
    ),
}


def test_every_registered_message_has_an_example() -> None:
    # The robot and reproduction messages have theirs in test_schemas_robot.py.
    assert set(EXAMPLES) == {
        m
        for m in MESSAGES.values()
        if m.__module__ not in ("schemas.robot", "schemas.reproduction")
    }


@pytest.mark.parametrize("cls", list(EXAMPLES), ids=lambda c: c.__name__)
def test_message_round_trips_through_msgpack_and_json(cls: type[Message]) -> None:
    msg = EXAMPLES[cls]
    assert from_wire(cls, to_wire(msg)) == msg
    assert from_json(cls, to_json(msg)) == msg
    assert cls.model_validate_json(msg.model_dump_json()) == msg


def test_learn_request_gives_back_the_arrays() -> None:
    req = EXAMPLES[LearnRequest]
    assert isinstance(req, LearnRequest)
    np.testing.assert_array_equal(req.demo_arrays()[0], POINTS)
    times = req.time_arrays()
    assert times is not None
    np.testing.assert_array_equal(times[1], np.arange(15.0))


def test_learn_request_rejects_demos_that_are_not_points() -> None:
    with pytest.raises(ValidationError, match=r"shape \(n, 3\), got \(20, 2\)"):
        LearnRequest.from_arrays("x", [POINTS[:, :2]])


def test_learn_request_rejects_integer_demos() -> None:
    with pytest.raises(ValidationError, match="dtype of kind 'f'"):
        LearnRequest(
            name="x", demos=[Array.from_numpy(np.zeros((4, 3), dtype=np.int64))]
        )


def test_learn_request_rejects_times_that_do_not_match_the_demos() -> None:
    with pytest.raises(ValidationError, match="times has 1 entries, demos 2"):
        LearnRequest.from_arrays("x", [POINTS, POINTS], times=[np.arange(20.0)])
    with pytest.raises(ValidationError, match=r"times\[0\] has 19 stamps"):
        LearnRequest.from_arrays("x", [POINTS], times=[np.arange(19.0)])


@pytest.mark.parametrize("name", ["", "a/b", "a*", "-lead", "x" * 129, "sp ace", "$x"])
def test_skill_names_must_be_key_expression_chunks(name: str) -> None:
    with pytest.raises(ValidationError, match="pattern"):
        DeleteRequest(name=name)


def test_encode_options_reject_unknown_values() -> None:
    with pytest.raises(ValidationError, match="cross_section"):
        EncodeOptions(cross_section="square")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="trim"):
        EncodeOptions(trim=(-1, 0))


def test_skill_list_columns_must_have_one_length() -> None:
    with pytest.raises(ValidationError, match="columns differ in length"):
        SkillList(names=["a", "b"], revisions=[1], updated_ns=[1, 2])


def test_correction_pair_may_differ_in_length_but_not_in_kind() -> None:
    points = Array.from_numpy(POINTS)
    ok = CorrectionPair(original=points, corrected=Array.from_numpy(POINTS[:5]))
    assert ok.corrected.shape == (5, 3)
    with pytest.raises(ValidationError, match=r"shape \(n, 3\)"):
        CorrectionPair(original=points, corrected=Array.from_numpy(POINTS[:, 0]))
    with pytest.raises(ValidationError, match="threshold"):
        CorrectionPair(original=points, corrected=points, threshold=-1.0)


def test_refinement_tells_demo_from_pair_by_kind() -> None:
    demo = Refinement(name="x", correction=CorrectedDemo(demo=Array.from_numpy(POINTS)))
    decoded = from_wire(Refinement, to_wire(demo))
    assert isinstance(decoded.correction, CorrectedDemo)
    pair = from_wire(Refinement, to_wire(EXAMPLES[Refinement]))
    assert isinstance(pair.correction, CorrectionPair)


def test_geometry_lengths_must_agree() -> None:
    with pytest.raises(ValidationError, match="directrix has 20 points, frames 3"):
        CylinderGeometry(
            directrix=Array.from_numpy(POINTS),
            frames=Array.from_numpy(np.tile(np.eye(3), (3, 1, 1))),
            arc_length=Array.from_numpy(np.zeros(20)),
        )


def test_obstacle_ids_and_landmark_names_are_unique() -> None:
    ball = Obstacle(id="ball", geometry=Sphere(center=(0, 0, 0), radius=1))
    with pytest.raises(ValidationError, match="unique"):
        ObstacleSet(stamp_ns=0, seq=0, obstacles=[ball, ball])
    box = Landmark(name="box", position=(0, 0, 0))
    with pytest.raises(ValidationError, match="unique"):
        LandmarkSet(stamp_ns=0, seq=0, landmarks=[box, box])


def test_empty_point_cloud_and_zero_radius_are_rejected() -> None:
    with pytest.raises(ValidationError, match="at least one point"):
        PointCloud(points=Array.from_numpy(np.zeros((0, 3))))
    with pytest.raises(ValidationError, match="greater than 0"):
        Sphere(center=(0, 0, 0), radius=0)


def test_landmark_quaternions_must_be_unit() -> None:
    with pytest.raises(ValidationError, match=r"orientation\n.*norm 1"):
        Landmark(
            name="box",
            position=(0, 0, 0),
            orientation={"x": 1.0, "y": 1.0, "z": 0.0, "w": 0.0},  # type: ignore[arg-type]
        )
