"""The reproduction handler on a skill with orientations: a start pose in, poses out.

The skill is tlgc's synthetic pour mounted on the Sawyer's flange as the arm
holds it at its ready configuration (as ``test_planner_poses`` does); the
learner and the driver are stand-ins, as in ``test_handler``.
"""

from __future__ import annotations

import hashlib
from functools import cache

import msgpack
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import sim_robot
import tlgc
from schemas.base import WireError, from_wire, to_wire
from schemas.orientation import Quaternion
from schemas.reproduction import ReproduceRequest
from schemas.robot import ExecuteRequest, ExecuteResult, RobotState
from schemas.skills import EncodeOptions, ModelReply, ModelRequest, SkillInfo
from services.common.transport import error_reply
from services.reproduction.handler import Reproduction
from services.reproduction.planner import Planner, reproduction_errors
from sim_robot import workspace

ROBOT = "sawyer"
SCHEMA = ReproduceRequest.schema_name()


@cache
def planner() -> Planner:
    return Planner([ROBOT])


@cache
def models() -> dict[str, tlgc.GeneralizedCylinder]:
    """The pour with its orientations, and the same demos without them."""
    robot = planner().robot(ROBOT)
    positions, orientations = tlgc.data.synthetic_poses(
        "pour", n_demos=5, n_points=120, rng=np.random.default_rng(0)
    )
    ready = sim_robot.ee_pose(robot, np.array(workspace.READY[ROBOT]))
    mount = Rotation.from_quat(orientations[0][0]).inv() * Rotation.from_matrix(
        ready[:3, :3]
    )
    mounted = [(Rotation.from_quat(o) * mount).as_quat() for o in orientations]
    placed, _ = workspace.place_demos(np.stack(positions), ROBOT)
    return {
        "pour": tlgc.encode(list(placed), orientations=mounted),
        "reach": tlgc.encode(list(placed)),
    }


def fetch(req: ModelRequest) -> ModelReply:
    model = models()[req.name]
    blob = tlgc.model_to_bytes(model)
    info = SkillInfo(
        name=req.name,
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


@pytest.fixture
def service() -> Reproduction:
    def execute(robot: str, goal: ExecuteRequest, timeout: float) -> ExecuteResult:
        raise AssertionError("nothing executes here")

    handler = Reproduction(planner(), fetch, execute, clock=lambda: 0.0)
    q = list(workspace.READY[ROBOT])
    handler.on_state(
        RobotState(
            robot=ROBOT,
            stamp_ns=0,
            sim_time=0.0,
            joint_names=list(planner().robot(ROBOT).joint_names),
            positions=q,
            velocities=[0.0] * len(q),
            ee_position=(0.0, 0.0, 0.0),
            ee_orientation=Quaternion.identity(),
        )
    )
    return handler


def angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Geodesic angles between quaternion rows (q ~ -q), [rad]."""
    return 2.0 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0))


def assert_same_rotations(a: np.ndarray, b: np.ndarray) -> None:
    """Assert quaternion rows are the same rotations, to 1e-12 (q ~ -q)."""
    signs = np.where(np.sum(a * b, axis=-1) < 0.0, -1.0, 1.0)
    np.testing.assert_allclose(a * signs[:, None], b, atol=1e-12)


def start_of(model: tlgc.GeneralizedCylinder) -> tuple[float, float, float]:
    x, y, z = (float(c) for c in model.directrix[0] + 0.002)
    return (x, y, z)


def tilted(model: tlgc.GeneralizedCylinder, fraction: float) -> Quaternion:
    """The mean start orientation turned by ``fraction`` of the spread about x."""
    mean = tlgc.reproduce(model, model.directrix[0]).orientations[0]
    spread = float(model.orientations.spread[0])
    turn = Rotation.from_quat(mean) * Rotation.from_rotvec((fraction * spread, 0, 0))
    return Quaternion.from_xyzw(turn.as_quat())


def test_a_pose_skill_is_reproduced_from_the_start_orientation(
    service: Reproduction,
) -> None:
    model = models()["pour"]
    start, turn = start_of(model), tilted(model, 0.5)
    reply = service.reproduce(
        ReproduceRequest(skill="pour", robot=ROBOT, start=start, start_orientation=turn)
    )
    assert reply.orientations is not None
    got = reply.orientations.to_numpy()
    assert got.shape == (reply.cartesian_path.shape[0], 4)
    assert_same_rotations(got[:1], np.array([turn.xyzw]))
    expected = tlgc.reproduce(model, start, start_orientation=turn.xyzw)
    assert_same_rotations(got, expected.orientations)
    np.testing.assert_allclose(reply.cartesian_path.to_numpy(), expected.positions)
    inside = tlgc.contains(model, expected.positions, orientations=got)
    assert inside.orientation.all()
    # Without one, the tool starts at the mean orientation.
    default = service.reproduce(
        ReproduceRequest(skill="pour", robot=ROBOT, start=start)
    )
    assert default.orientations is not None
    mean = tlgc.reproduce(model, start).orientations
    assert_same_rotations(default.orientations.to_numpy(), mean)


def test_a_position_only_skill_is_unchanged(service: Reproduction) -> None:
    model = models()["reach"]
    reply = service.reproduce(
        ReproduceRequest(skill="reach", robot=ROBOT, start=start_of(model))
    )
    assert reply.orientations is None
    np.testing.assert_allclose(
        reply.cartesian_path.to_numpy(), tlgc.reproduce(model, start_of(model))
    )


@pytest.mark.parametrize(
    ("skill", "fraction", "outside"),
    [("pour", 3.0, "raise"), ("reach", 0.0, None)],
    ids=["outside the spread", "a position-only skill"],
)
def test_a_start_orientation_that_cannot_be_served_is_named_and_serving_goes_on(
    service: Reproduction, skill: str, fraction: float, outside: str | None
) -> None:
    turn = tilted(models()["pour"], fraction)
    req = ReproduceRequest(
        skill=skill,
        robot=ROBOT,
        start=start_of(models()[skill]),
        start_orientation=turn,
        outside=outside,  # type: ignore[arg-type]
    )
    with pytest.raises(tlgc.InvalidInput) as info:
        service.reproduce(req)
    err = error_reply(info.value, SCHEMA, reproduction_errors)
    assert err.code == "invalid_input"
    assert "start_orientation" in err.message
    # The next request is served.
    ok = req.model_copy(update={"skill": "pour", "start_orientation": None})
    assert service.reproduce(ok).orientations is not None


def test_outside_the_spread_is_clamped_onto_its_edge_when_asked(
    service: Reproduction,
) -> None:
    model = models()["pour"]
    turn = tilted(model, 3.0)
    reply = service.reproduce(
        ReproduceRequest(
            skill="pour",
            robot=ROBOT,
            start=start_of(model),
            start_orientation=turn,
            outside="clamp",
        )
    )
    assert reply.orientations is not None
    got = reply.orientations.to_numpy()
    mean = tlgc.reproduce(model, model.directrix[0]).orientations[0]
    spread = float(model.orientations.spread[0])
    assert angles(got[:1], mean[None])[0] == pytest.approx(spread, rel=1e-6)


@pytest.mark.parametrize(
    ("orientation", "named"),
    [
        ({"x": 0.0, "y": 0.0, "z": 0.0, "w": 3.0}, "start_orientation: Value error"),
        ({"x": float("nan"), "y": 0.0, "z": 0.0, "w": 1.0}, "start_orientation.x"),
        ([0.0, 0.0, 0.0, 1.0], "start_orientation: Value error, a quaternion is a map"),
    ],
    ids=["not unit", "NaN", "a list"],
)
def test_a_malformed_start_orientation_is_refused_at_decoding(
    service: Reproduction, orientation: object, named: str
) -> None:
    wire = msgpack.unpackb(to_wire(ReproduceRequest(skill="pour", robot=ROBOT)))
    wire["start_orientation"] = orientation
    with pytest.raises(WireError) as info:
        from_wire(ReproduceRequest, msgpack.packb(wire))
    err = error_reply(info.value, SCHEMA, reproduction_errors)
    assert err.code == "invalid_request"
    assert named in err.message
    start = start_of(models()["pour"])
    assert (
        service.reproduce(
            ReproduceRequest(skill="pour", robot=ROBOT, start=start)
        ).orientations
        is not None
    )


@pytest.mark.parametrize("skill", ["pour", "reach"])
def test_a_refined_execution_sends_the_reproduced_orientations_to_the_driver(
    skill: str,
) -> None:
    goals: list[ExecuteRequest] = []

    def execute(robot: str, goal: ExecuteRequest, timeout: float) -> ExecuteResult:
        goals.append(goal)
        return ExecuteResult(code="success", robot=robot, goal_id=goal.goal_id)

    service = Reproduction(planner(), fetch, execute, clock=lambda: 0.0)
    state = RobotState(
        robot=ROBOT,
        stamp_ns=0,
        sim_time=0.0,
        joint_names=list(planner().robot(ROBOT).joint_names),
        positions=list(workspace.READY[ROBOT]),
        velocities=[0.0] * len(workspace.READY[ROBOT]),
        ee_position=(0.0, 0.0, 0.0),
        ee_orientation=Quaternion.identity(),
    )
    service.on_state(state)
    start = start_of(models()[skill])
    reply = service.reproduce(
        ReproduceRequest(
            skill=skill, robot=ROBOT, start=start, execute=True, refine=True
        )
    )
    target = goals[-1].refine
    assert target is not None
    assert target.original == reply.cartesian_path
    if skill == "pour":
        # The orientations the skill was reproduced with: the driver turns them.
        assert reply.orientations is not None
        assert target.original_orientations == reply.orientations
    else:
        assert target.original_orientations is None
