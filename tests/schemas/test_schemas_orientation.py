"""Orientations on the wire: named scalar-last quaternions and (n, 4) arrays."""

from __future__ import annotations

import re
from typing import Any

import msgpack
import numpy as np
import pytest
from pydantic import ValidationError
from scipy.spatial.transform import Rotation

from schemas import export
from schemas.base import Array, WireError, from_json, from_wire, to_json, to_wire
from schemas.orientation import Quaternion
from schemas.reproduction import ReproduceReply, ReproduceRequest
from schemas.robot import JointTrajectory, RobotState
from schemas.skills import CylinderGeometry, LearnRequest
from schemas.world import Landmark, LandmarkSet

DEMOS = [np.linspace((0, 0, 0), (1, 0, 0), 10), np.linspace((0, 0, 0), (1, 1, 0), 8)]
TILTS = [
    Rotation.from_rotvec(np.outer(np.linspace(0, 1, n), (0.0, 0.5, 0.0))).as_quat()
    for n in (10, 8)
]


def state(**fields: Any) -> dict[str, Any]:
    """Return the wire form (a dict) of a robot state, with ``fields`` replaced."""
    msg = RobotState(
        robot="jaco",
        stamp_ns=1,
        sim_time=0.0,
        joint_names=["j0"],
        positions=[0.0],
        velocities=[0.0],
        ee_position=(0.5, 0.0, 0.3),
        ee_orientation=Quaternion(x=0.0, y=0.0, z=0.6, w=0.8),
    )
    return {**msgpack.unpackb(to_wire(msg)), **fields}


def decode_state(fields: dict[str, Any]) -> WireError:
    """Return the error of decoding a robot state with ``fields`` replaced."""
    with pytest.raises(WireError) as info:
        from_wire(RobotState, msgpack.packb(state(**fields)))
    return info.value


# --- one quaternion -----------------------------------------------------------


def test_a_named_quaternion_is_scipys_order() -> None:
    xyzw = Rotation.from_rotvec((0.1, -0.4, 0.7)).as_quat()
    q = Quaternion.from_xyzw(xyzw)
    assert (q.x, q.y, q.z, q.w) == tuple(xyzw)
    assert q.xyzw == tuple(xyzw)
    assert Quaternion.identity().xyzw == (0.0, 0.0, 0.0, 1.0)


def test_robot_state_v2_round_trips_its_named_orientation() -> None:
    wire = state()
    assert wire["schema_version"] == 2
    assert wire["ee_orientation"] == {"x": 0.0, "y": 0.0, "z": 0.6, "w": 0.8}
    msg = from_wire(RobotState, msgpack.packb(wire))
    assert msg.ee_orientation.xyzw == (0.0, 0.0, 0.6, 0.8)
    assert from_json(RobotState, to_json(msg)) == msg
    assert RobotState.schema_name() == "tlgc.RobotState/v2"


def test_robot_state_v1_is_refused_as_unsupported_naming_the_change() -> None:
    error = decode_state({"schema_version": 1, "ee_orientation": [1.0, 0, 0, 0]})
    assert error.code == "unsupported_version"
    assert "unsupported schema_version 1; this side speaks 2" in str(error)
    assert "(w, x, y, z)" in str(error)
    assert "{x, y, z, w}" in str(error)


def test_landmark_set_v1_is_refused_as_unsupported() -> None:
    payload = msgpack.packb({"schema_version": 1, "stamp_ns": 0, "seq": 0})
    with pytest.raises(WireError, match=r"speaks 2.*landmark's orientation") as info:
        from_wire(LandmarkSet, payload)
    assert info.value.code == "unsupported_version"


@pytest.mark.parametrize(
    ("orientation", "problem"),
    [
        ({"x": 0.0, "y": 0.0, "z": 0.0, "w": 2.0}, r"ee_orientation: .*norm 1, got 2"),
        ({"x": 0.0, "y": 0.0, "z": 0.0, "w": 0.0}, r"ee_orientation: .*norm 1, got 0"),
        ({"x": np.nan, "y": 0.0, "z": 0.0, "w": 1.0}, r"ee_orientation\.x: .*finite"),
        ({"x": 0.0, "y": 0.0, "z": 1.0}, r"ee_orientation\.w: Field required"),
        (
            {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0, "q": 0.0},
            r"ee_orientation\.q: Extra inputs",
        ),
        ([0.0, 0.0, 0.0, 1.0], r"ee_orientation: .*list of 4 numbers.*ambiguous"),
        ([0.0, 0.0, 1.0], r"ee_orientation: .*list of 3 numbers"),
    ],
    ids=["norm 2", "zero", "NaN", "three names", "five names", "a list", "three"],
)
def test_a_bad_orientation_is_refused_naming_the_field(
    orientation: object, problem: str
) -> None:
    error = decode_state({"ee_orientation": orientation})
    assert error.code == "invalid_request"
    assert str(error).startswith("tlgc.RobotState/v2: ")
    assert re.search(problem, str(error)), str(error)


def test_from_xyzw_needs_four_numbers() -> None:
    with pytest.raises(ValueError, match=r"needs 4 numbers \(x, y, z, w\), got 3"):
        Quaternion.from_xyzw((0.0, 0.0, 1.0))


def test_a_landmark_orientation_is_named_too() -> None:
    lm = Landmark(name="box", position=(0, 0, 0), orientation=Quaternion.identity())
    msg = LandmarkSet(stamp_ns=0, seq=0, landmarks=[lm])
    wire = msgpack.unpackb(to_wire(msg))
    assert wire["landmarks"][0]["orientation"] == {"x": 0, "y": 0, "z": 0, "w": 1}
    assert from_wire(LandmarkSet, to_wire(msg)) == msg
    with pytest.raises(WireError, match=r"landmarks\.0\.orientation: .*ambiguous"):
        from_wire(LandmarkSet, msgpack.packb({**wire, "landmarks": [
            {"name": "box", "position": [0, 0, 0], "orientation": [1, 0, 0, 0]}
        ]}))  # fmt: skip


# --- demonstrations, models and reproductions -----------------------------------


def test_learn_request_carries_one_orientation_a_point() -> None:
    msg = LearnRequest.from_arrays("pour", DEMOS, orientations=TILTS)
    assert from_wire(LearnRequest, to_wire(msg)) == msg
    assert from_json(LearnRequest, to_json(msg)) == msg
    back = msg.orientation_arrays()
    assert back is not None
    for got, sent in zip(back, TILTS, strict=True):
        np.testing.assert_array_equal(got, sent)
    assert LearnRequest.from_arrays("reach", DEMOS).orientation_arrays() is None


def learn_error(orientations: list[np.ndarray]) -> str:
    """Return the decoding error of a learn request with these orientations."""
    msg = LearnRequest.from_arrays("pour", DEMOS, orientations=TILTS)
    wire = msgpack.unpackb(to_wire(msg))
    wire["orientations"] = [
        {"dtype": "float64", "shape": list(q.shape), "data": q.tobytes()}
        for q in orientations
    ]
    with pytest.raises(WireError) as info:
        from_wire(LearnRequest, msgpack.packb(wire))
    assert info.value.code == "invalid_request"
    return str(info.value)


def test_a_demo_with_the_wrong_count_of_orientations_is_named() -> None:
    error = learn_error([TILTS[0], TILTS[1][:5]])
    assert "orientations[1] has 5 quaternions, demos[1] 8 points" in error
    assert "orientations has 1 entries, demos 2" in learn_error([TILTS[0]])


def test_a_non_unit_orientation_names_its_demo_and_row() -> None:
    bad = TILTS[1].copy()
    bad[6] *= 1.01
    error = learn_error([TILTS[0], bad])
    assert "orientations.1: " in error
    assert "quaternion 6 (x, y, z, w) must have norm 1, got 1.01" in error


def test_nan_orientations_and_wrong_widths_are_named() -> None:
    nan = TILTS[0].copy()
    nan[2, 0] = np.nan
    assert "orientations.0: Value error, array holds NaN" in learn_error(
        [nan, TILTS[1]]
    )
    with pytest.raises(ValidationError, match=r"shape \(n, 4\), got \(10, 3\)"):
        LearnRequest.from_arrays("pour", DEMOS, orientations=[DEMOS[0], TILTS[1]])
    matrices = Rotation.from_quat(TILTS[0]).as_matrix()
    with pytest.raises(ValidationError, match=r"shape \(n, 4\), got \(10, 3, 3\)"):
        LearnRequest.from_arrays("pour", DEMOS, orientations=[matrices, TILTS[1]])


def test_float32_orientations_are_unit_within_their_rounding() -> None:
    rng = np.random.default_rng(3)
    many = Rotation.random(10, random_state=rng).as_quat().astype(np.float32)
    got = reply(many).orientations
    assert got is not None
    assert got.dtype == "float32"
    with pytest.raises(ValidationError, match=r"quaternion 0 .*norm 1, got 1\.0000"):
        reply(many * np.float32(1 + 1e-5))


def test_geometry_orientations_match_the_directrix() -> None:
    with pytest.raises(ValidationError, match="10 points, orientations 8"):
        CylinderGeometry(
            directrix=Array.from_numpy(DEMOS[0]),
            frames=Array.from_numpy(np.tile(np.eye(3), (10, 1, 1))),
            arc_length=Array.from_numpy(np.linspace(0, 1, 10)),
            orientations=Array.from_numpy(TILTS[1]),
        )


def test_reproduce_request_start_orientation_is_named_and_checked() -> None:
    msg = ReproduceRequest(
        skill="pour", robot="sawyer", start_orientation=Quaternion.identity()
    )
    assert from_wire(ReproduceRequest, to_wire(msg)) == msg
    assert ReproduceRequest(skill="pour", robot="sawyer").start_orientation is None
    payload = msgpack.packb(
        {
            "schema_version": 1,
            "skill": "pour",
            "robot": "sawyer",
            "start_orientation": {"x": 0.5, "y": 0.0, "z": 0.0, "w": 0.5},
        }
    )
    with pytest.raises(WireError, match=r"start_orientation: .*norm 1, got 0\.7071"):
        from_wire(ReproduceRequest, payload)


def reply(orientations: np.ndarray | None) -> ReproduceReply:
    """Return a reply of a 10-point reproduction with these orientations."""
    traj = JointTrajectory.from_arrays(
        ["j0"], [0.0, 1.0], np.zeros((2, 1)), np.zeros((2, 1)), np.zeros((2, 1))
    )
    return ReproduceReply(
        skill="pour",
        revision=1,
        robot="sawyer",
        start=(0.0, 0.0, 0.0),
        cartesian_path=Array.from_numpy(DEMOS[0]),
        orientations=Array.from_numpy(orientations)
        if orientations is not None
        else None,
        path_times=Array.from_numpy(np.linspace(0, 1, 10)),
        trajectory=traj,
        duration=1.0,
        time_optimal_duration=1.0,
    )


def test_reproduce_reply_carries_orientations_beside_the_positions() -> None:
    msg = reply(TILTS[0])
    back = from_wire(ReproduceReply, to_wire(msg))
    assert back.orientations is not None
    np.testing.assert_array_equal(back.orientations.to_numpy(), TILTS[0])
    assert reply(None).orientations is None
    with pytest.raises(ValidationError, match="10 points but orientations 8"):
        reply(TILTS[1])


def test_the_exported_schemas_describe_the_named_quaternion() -> None:
    doc = export.schema_of(RobotState)
    assert doc["$id"] == "tlgc.RobotState/v2"
    assert doc["properties"]["schema_version"]["const"] == 2
    quaternion = doc["$defs"]["Quaternion"]
    assert quaternion["required"] == ["x", "y", "z", "w"]
    assert "scalar-last" in quaternion["description"]
    assert (export.JSON_DIR / "tlgc.RobotState.v2.json").is_file()
    assert not (export.JSON_DIR / "tlgc.RobotState.v1.json").exists()
