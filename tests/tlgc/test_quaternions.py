"""Unit quaternions, scalar-last (x, y, z, w), checked against scipy's Rotation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import tlgc
from tlgc import quaternions as quat


def _same_rotation(a: np.ndarray, b: np.ndarray) -> float:
    """Largest ``1 - |<a, b>|`` (0 when a and b are one rotation)."""
    return float(np.abs(1.0 - np.abs((a * b).sum(axis=-1))).max())


def test_matrix_round_trip_matches_scipy_including_half_turns() -> None:
    turns = Rotation.random(2000, random_state=1)
    half = Rotation.from_rotvec(
        np.pi
        * Rotation.random(50, random_state=2).as_rotvec()
        / np.linalg.norm(Rotation.random(50, random_state=2).as_rotvec(), axis=1)[
            :, None
        ]
    )
    for r in (turns, half):
        q = quat.from_matrix(r.as_matrix())
        assert _same_rotation(q, r.as_quat()) < 1e-12
        assert np.allclose(quat.to_matrix(q), r.as_matrix(), atol=1e-12)


def test_product_log_exp_and_angle_match_scipy() -> None:
    a = Rotation.random(500, random_state=3)
    b = Rotation.random(500, random_state=4)
    assert (
        _same_rotation(quat.multiply(a.as_quat(), b.as_quat()), (a * b).as_quat())
        < 1e-12
    )
    assert np.allclose(quat.log(a.as_quat()), a.as_rotvec(), atol=1e-12)
    assert np.allclose(quat.log(-a.as_quat()), a.as_rotvec(), atol=1e-12)
    assert _same_rotation(quat.exp(a.as_rotvec()), a.as_quat()) < 1e-12
    angle = quat.angle_between(a.as_quat(), b.as_quat())
    assert np.allclose(angle, (a.inv() * b).magnitude(), atol=1e-9)
    assert np.allclose(quat.exp(np.zeros(3)), [0, 0, 0, 1])


def test_continuous_flips_signs_so_neighbours_agree() -> None:
    q = Rotation.from_rotvec(np.linspace(0, 3, 50)[:, None] * [0, 0, 1]).as_quat()
    flipped = q * np.where(np.arange(50) % 3 == 0, -1.0, 1.0)[:, None]
    out = quat.continuous(flipped)
    assert ((out[1:] * out[:-1]).sum(axis=1) > 0).all()
    assert _same_rotation(out, q) < 1e-15


def test_resample_is_slerp_on_the_sphere() -> None:
    q = Rotation.from_rotvec(np.linspace(0, 2, 11)[:, None] * [1, 0, 0]).as_quat()
    times = np.linspace(0, 1, 11)
    at = np.linspace(0, 1, 101)
    out = quat.resample(q, times, at)
    assert np.allclose(np.linalg.norm(out, axis=1), 1.0)
    want = Rotation.from_rotvec(2 * at[:, None] * [1, 0, 0]).as_quat()
    assert _same_rotation(out, want) < 1e-12


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ([0.0, 0.0, 0.0, 2.0], "unit quaternions"),
        ([0.0, 0.0, np.nan, 1.0], "finite"),
        ([0.0, 0.0, 1.0], r"shape \(\.\.\., 4\)"),
        (np.diag([1.0, 1.0, -1.0]), "rotation matrices"),
        (2 * np.eye(3), "rotation matrices"),
        ("xyzw", "real numbers"),
    ],
)
def test_bad_orientations_are_refused_by_name(value: object, message: str) -> None:
    with pytest.raises(tlgc.InvalidInput, match=message) as err:
        quat.as_quaternions(value, "start_orientation")
    assert "start_orientation" in str(err.value)
