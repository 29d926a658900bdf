"""Quaternions of rotation matrices, scalar last, against scipy's."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sim_robot.rotations import quaternion_xyzw


def random_rotations(n: int, seed: int = 0) -> np.ndarray:
    """Return ``n`` random rotation matrices, (n, 3, 3)."""
    return Rotation.random(n, random_state=np.random.default_rng(seed)).as_matrix()


# Half turns about each axis and near them: the trace is -1 there, the branch
# that divides by the largest diagonal entry.
HALF_TURNS = Rotation.from_rotvec(
    [[np.pi, 0, 0], [0, np.pi, 0], [0, 0, np.pi], [0, 3.1, 0.1], [2.0, -2.0, 1.0]]
).as_matrix()


@pytest.mark.parametrize(
    "rotations", [random_rotations(200), HALF_TURNS], ids=["random", "half turns"]
)
def test_quaternion_is_scipys_scalar_last_with_w_not_negative(
    rotations: np.ndarray,
) -> None:
    for rot in rotations:
        q = np.array(quaternion_xyzw(rot))
        expected = Rotation.from_matrix(rot).as_quat()  # (x, y, z, w)
        expected *= 1.0 if expected[3] >= 0 else -1.0
        assert q[3] >= 0.0
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(q, expected, atol=1e-12)
        np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), rot, atol=1e-12)


def test_identity_is_zero_vector_and_unit_scalar() -> None:
    assert quaternion_xyzw(np.eye(3)) == (0.0, 0.0, 0.0, 1.0)


def test_a_quarter_turn_about_z_has_its_axis_in_z() -> None:
    rot = Rotation.from_rotvec([0.0, 0.0, np.pi / 2]).as_matrix()
    x, y, z, w = quaternion_xyzw(rot)
    assert (x, y) == pytest.approx((0.0, 0.0), abs=1e-15)
    assert (z, w) == pytest.approx((np.sqrt(0.5), np.sqrt(0.5)))
