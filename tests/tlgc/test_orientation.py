"""Full poses: a skill learnt with the tool's orientation, reproduced as poses."""

from __future__ import annotations

import io

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import tlgc
from tlgc import quaternions as quat

KINDS = ("circle", "ellipse", "spline")
STRATEGIES = ("fixed", "adaptive", "convergent", "divergent")


def _skill(
    kind: str = "pour", rng: int = 0
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    return tlgc.data.synthetic_poses(kind, rng=rng)  # type: ignore[arg-type]


def _world_mean(model: tlgc.GeneralizedCylinder) -> np.ndarray:
    assert model.orientations is not None
    frames = quat.from_matrix(model.frames)
    return quat.multiply(frames, model.orientations.mean)


def _offset_angle(model: tlgc.GeneralizedCylinder, q: np.ndarray) -> np.ndarray:
    """Angle of each sample's orientation (..., K, 4) from the mean, [rad]."""
    return quat.angle_between(_world_mean(model), q)


@pytest.fixture(scope="module")
def pour() -> tuple[tlgc.GeneralizedCylinder, list[np.ndarray], list[np.ndarray]]:
    pos, ori = _skill("pour")
    return tlgc.encode(pos, orientations=ori, cross_section="circle"), pos, ori


def test_without_orientations_positions_are_exactly_as_before() -> None:
    pos, ori = _skill()
    plain = tlgc.encode(pos)
    posed = tlgc.encode(pos, orientations=ori)
    assert plain.orientations is None
    assert not plain.has_orientation
    assert posed.has_orientation
    start = pos[1][0]
    path = tlgc.reproduce(plain, start)
    assert isinstance(path, np.ndarray)
    poses = tlgc.reproduce(posed, start)
    assert isinstance(poses, tlgc.Poses)
    assert np.array_equal(poses.positions, path)
    with pytest.raises(tlgc.InvalidInput, match="learnt with orientations"):
        tlgc.reproduce(plain, start, start_orientation=ori[1][0])


@pytest.mark.parametrize("kind", ["pour", "pick"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_demo_orientation_lies_within_the_spread(kind: str, seed: int) -> None:
    pos, ori = _skill(kind, seed)
    model = tlgc.encode(pos, orientations=ori, cross_section="spline")
    k = model.n_points
    for j in range(model.n_demos):
        inside = tlgc.contains(model, pos[j], orientations=ori[j], index=np.arange(k))
        assert isinstance(inside, tlgc.PoseInside)
        assert inside.orientation.all()


def test_a_rotated_skill_has_the_rotated_cones() -> None:
    """Every demo stays inside after a random rotation of the whole skill."""
    pos, ori = _skill("pour", 3)
    for seed in range(4):
        r = Rotation.random(random_state=seed)
        rpos = [r.apply(p) for p in pos]
        rori = [(r * Rotation.from_quat(q)).as_quat() for q in ori]
        model = tlgc.encode(rpos, orientations=rori, cross_section="circle")
        base = tlgc.encode(pos, orientations=ori, cross_section="circle")
        assert model.orientations is not None
        assert base.orientations is not None
        assert np.allclose(
            model.orientations.spread, base.orientations.spread, atol=1e-9
        )
        for j in range(model.n_demos):
            inside = tlgc.contains(
                model, rpos[j], orientations=rori[j], index=np.arange(model.n_points)
            )
            assert isinstance(inside, tlgc.PoseInside)
            assert inside.orientation.all()


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_reproductions_from_inside_stay_inside(kind: str, strategy: str) -> None:
    pos, ori = _skill("pour", 4)
    model = tlgc.encode(pos, orientations=ori, cross_section=kind)  # type: ignore[arg-type]
    assert model.orientations is not None
    rng = np.random.default_rng(5)
    starts = tlgc.sample_starts(model, 8, rng=rng)
    # Start orientations inside the first cone, up to its edge.
    mean0 = _world_mean(model)[0]
    direction = rng.normal(size=(8, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    size = model.orientations.spread[0] * np.linspace(0.0, 1.0, 8)
    start_q = quat.multiply(mean0, quat.exp(direction * size[:, None]))
    kw = {"eta_f": 0.3, "gamma": 4.0} if strategy == "adaptive" else {}
    out = tlgc.reproduce(
        model, starts, start_orientation=start_q, strategy=strategy, **kw
    )  # type: ignore[arg-type]
    assert isinstance(out, tlgc.Poses)
    assert out.orientations.shape == (8, model.n_points, 4)
    assert np.allclose(out.orientations[:, 0], start_q, atol=1e-12)
    index = np.broadcast_to(np.arange(model.n_points), (8, model.n_points))
    inside = tlgc.contains(
        model, out.positions, orientations=out.orientations, index=index
    )
    assert isinstance(inside, tlgc.PoseInside)
    assert inside.orientation.all()
    ratio = _offset_angle(model, out.orientations) / model.orientations.spread
    if strategy == "fixed":
        assert np.allclose(ratio, ratio[:, :1], atol=1e-9)
    elif strategy == "convergent":
        assert (ratio[:, -1] <= 0.011).all()
    elif strategy == "divergent":
        assert np.allclose(ratio[1:, -1], 1.0, atol=0.011)


def test_a_start_at_the_mean_follows_the_mean(pour) -> None:  # type: ignore[no-untyped-def]
    model, pos, _ = pour
    for strategy in STRATEGIES:
        kw = {"eta_f": 0.5, "gamma": 3.0} if strategy == "adaptive" else {}
        out = tlgc.reproduce(model, pos[0][0], strategy=strategy, **kw)
        assert np.allclose(_offset_angle(model, out.orientations), 0.0, atol=1e-9)


def test_orientation_outside_the_spread_raises_or_clamps(pour) -> None:  # type: ignore[no-untyped-def]
    model, pos, _ = pour
    mean0 = _world_mean(model)[0]
    far = quat.multiply(
        mean0, quat.exp(np.array([0.0, 2.0 * model.orientations.spread[0], 0.0]))
    )
    with pytest.raises(tlgc.InvalidInput, match="start_orientation must lie within"):
        tlgc.reproduce(model, pos[0][0], start_orientation=far)
    out = tlgc.reproduce(model, pos[0][0], start_orientation=far, outside="clamp")
    ratio = _offset_angle(model, out.orientations) / model.orientations.spread
    assert np.allclose(ratio, 1.0, atol=1e-9)


def test_start_orientation_as_matrix_batch_and_broadcast(pour) -> None:  # type: ignore[no-untyped-def]
    model, pos, ori = pour
    starts = np.stack([p[0] for p in pos[:3]]).reshape(3, 1, 3)
    qs = np.stack([q[0] for q in ori[:3]]).reshape(3, 1, 4)
    out = tlgc.reproduce(model, starts, start_orientation=qs)
    assert out.positions.shape == (3, 1, model.n_points, 3)
    assert out.orientations.shape == (3, 1, model.n_points, 4)
    single = tlgc.reproduce(
        model, starts[1, 0], start_orientation=quat.to_matrix(qs[1, 0])
    )
    assert np.allclose(single.orientations, out.orientations[1, 0], atol=1e-12)
    one_for_all = tlgc.reproduce(model, starts, start_orientation=ori[0][0])
    assert one_for_all.orientations.shape == (3, 1, model.n_points, 4)
    with pytest.raises(tlgc.InvalidInput, match="one per start"):
        tlgc.reproduce(model, starts, start_orientation=np.stack([ori[0][0]] * 2))


@pytest.mark.parametrize("method", ["lte", "tps"])
def test_a_rigid_motion_of_the_landmarks_turns_the_tool_with_it(
    method: str, pour
) -> None:  # type: ignore[no-untyped-def]
    model, pos, ori = pour
    r = Rotation.from_rotvec([0.2, -0.4, 0.9])
    t = np.array([0.1, -0.3, 0.05])
    full = model.demos.mean(axis=0)
    source = full[[5, 60, 120, 190]] + [[0.01, 0.0, 0.0]] * 4
    target = r.apply(source) + t
    moved = tlgc.generalize(model, source, target, method=method)  # type: ignore[arg-type]
    start, start_q = pos[2][0], ori[2][0]
    before = tlgc.reproduce(model, start, start_orientation=start_q)
    after = tlgc.reproduce(
        moved,
        r.apply(start) + t,
        start_orientation=(r * Rotation.from_quat(start_q)).as_quat(),
    )
    assert np.allclose(after.positions, r.apply(before.positions) + t, atol=1e-9)
    want = (r * Rotation.from_quat(before.orientations)).as_quat()
    assert np.abs(quat.angle_between(after.orientations, want)).max() < 1e-9


def test_model_file_round_trip_and_version_1_still_loads(pour, tmp_path) -> None:  # type: ignore[no-untyped-def]
    model, _, _ = pour
    back = tlgc.model_from_bytes(tlgc.model_to_bytes(model))
    assert back.orientations is not None
    assert model.orientations is not None
    for name in ("mean", "spread", "demos"):
        assert np.array_equal(
            getattr(back.orientations, name), getattr(model.orientations, name)
        )
    # A version 1 file: positions only, header version 1.
    plain = tlgc.encode(model.demos)
    arrays = dict(np.load(io.BytesIO(tlgc.model_to_bytes(plain))))
    header = __import__("json").loads(arrays["header"].tobytes())
    header["version"] = 1
    arrays["header"] = np.frombuffer(
        __import__("json").dumps(header).encode(), dtype=np.uint8
    )
    path = tmp_path / "v1.npz"
    np.savez(path, **arrays)
    old = tlgc.load(path)
    assert old.orientations is None
    assert np.array_equal(old.directrix, plain.directrix)


def test_add_demo_with_orientation_and_the_pairing_rule(pour) -> None:  # type: ignore[no-untyped-def]
    model, _, _ = pour
    pos, ori = _skill("pour", 9)
    grown = tlgc.add_demo(model, pos[0], orientation=ori[0])
    assert grown.n_demos == model.n_demos + 1
    assert grown.orientations is not None
    inside = tlgc.contains(
        grown, pos[0], orientations=ori[0], index=np.arange(grown.n_points)
    )
    assert inside.orientation.all()
    with pytest.raises(tlgc.InvalidInput, match="orientation must be given"):
        tlgc.add_demo(model, pos[0])
    swapped = tlgc.replace_demo(model, 0, pos[0], orientation=ori[0])
    assert swapped.orientations is not None
    assert np.allclose(
        quat.angle_between(swapped.orientations.demos[0], ori[0]), 0.0, atol=1e-12
    )


def test_dtw_alignment_carries_orientations() -> None:
    pos, ori = tlgc.data.synthetic_poses("pick", rng=2)
    short = [p[::2] for p in pos]
    turns = [q[::2] for q in ori]
    model = tlgc.encode(short, orientations=turns, alignment="dtw", n_points=150)
    assert model.orientations is not None
    assert np.allclose(np.linalg.norm(model.orientations.demos, axis=-1), 1.0)
    assert (model.orientations.spread < np.deg2rad(40)).all()


def test_a_correction_can_impose_orientations(pour) -> None:  # type: ignore[no-untyped-def]
    model, pos, ori = pour
    played = tlgc.reproduce(model, pos[1][0], start_orientation=ori[1][0])
    k = model.n_points
    taught = played.orientations.copy()
    bump = Rotation.from_rotvec([0.0, 0.0, 0.3])
    taught[80:120] = (bump * Rotation.from_quat(taught[80:120])).as_quat()
    fix = tlgc.Correction.from_pair(
        played.positions,
        played.positions,
        original_orientations=played.orientations,
        corrected_orientations=taught,
    )
    assert fix.turned is not None
    assert fix.turned.sum() == 40
    again = tlgc.reproduce(
        model, pos[1][0], start_orientation=ori[1][0], corrections=[fix]
    )
    assert np.allclose(quat.angle_between(again.orientations, taught), 0.0, atol=1e-9)
    other = tlgc.reproduce(
        model, pos[2][0], start_orientation=ori[2][0], corrections=[fix]
    )
    assert np.allclose(
        quat.angle_between(other.orientations[80:120], taught[80:120]), 0, atol=1e-9
    )
    assert other.orientations.shape == (k, 4)
    back = tlgc.Correction.from_arrays(fix.to_arrays())
    assert np.array_equal(back.turned, fix.turned)
    with pytest.raises(tlgc.InvalidInput, match="go together"):
        tlgc.Correction.from_pair(
            played.positions, played.positions, original_orientations=taught
        )


@pytest.mark.parametrize(
    ("orientations", "message"),
    [
        ("count", r"orientations\[1\] must hold one orientation per sample"),
        ("norm", r"orientations\[0\] must be unit quaternions"),
        ("nan", r"orientations\[2\] must be finite"),
        ("matrix", r"orientations\[0\] must be rotation matrices"),
        ("number", "one array per demo"),
    ],
)
def test_bad_demo_orientations_are_refused_by_name(
    orientations: str, message: str
) -> None:
    pos, ori = _skill()
    bad = [q.copy() for q in ori]
    if orientations == "count":
        bad[1] = bad[1][:-1]
    elif orientations == "norm":
        bad[0][3] *= 1.1
    elif orientations == "nan":
        bad[2][5, 0] = np.nan
    elif orientations == "matrix":
        mats = Rotation.from_quat(ori[0]).as_matrix()
        mats[4] *= -1.0
        bad[0] = mats
    else:
        bad = bad[:-1]
    with pytest.raises(tlgc.InvalidInput, match=message):
        tlgc.encode(pos, orientations=bad)


def test_reference_profile_refuses_orientations() -> None:
    pos, ori = _skill()
    with pytest.raises(tlgc.InvalidInput, match="profile 'paper'"):
        tlgc.encode(pos, orientations=ori, profile="reference")


def test_rotation_matrices_encode_like_quaternions() -> None:
    pos, ori = _skill("pick", 1)
    mats = [Rotation.from_quat(q).as_matrix() for q in ori]
    a = tlgc.encode(pos, orientations=ori)
    b = tlgc.encode(pos, orientations=mats)
    assert a.orientations is not None
    assert b.orientations is not None
    assert np.allclose(a.orientations.spread, b.orientations.spread, atol=1e-12)
