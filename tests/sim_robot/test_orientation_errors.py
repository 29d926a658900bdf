"""sim_robot.path_smoothing.orientation_errors: angles where the samples are."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from sim_robot.path_smoothing import orientation_errors

# A straight 1 m path along x whose tool turns by 90 degrees about x.
PATH = np.stack([np.linspace(0.0, 1.0, 11), np.zeros(11), np.zeros(11)], axis=1)
TURNS = Rotation.from_rotvec(np.outer(np.linspace(0.0, np.pi / 2, 11), [1, 0, 0]))


def test_a_sample_on_the_path_is_charged_only_its_own_turn() -> None:
    # At x = 0.25 (between points 2 and 3) the path's tool has turned 22.5 deg.
    at = Rotation.from_rotvec([np.pi / 8, 0.0, 0.0])
    off = Rotation.from_rotvec([0.0, 0.0, 0.1]) * at
    samples = np.array([[0.25, 0.0, 0.0], [0.25, 0.001, 0.0]])
    errors = orientation_errors(
        PATH, TURNS.as_quat(), samples, Rotation.concatenate([at, off]).as_quat()
    )
    np.testing.assert_allclose(errors, [0.0, 0.1], atol=1e-3)


def test_a_lagging_sample_is_compared_where_it_is_not_where_it_should_be() -> None:
    # The first point's pose, sampled at the first point: no error, whatever
    # time it is; the last point's orientation there is 90 degrees off.
    samples = np.zeros((2, 3))
    errors = orientation_errors(
        PATH, TURNS.as_quat(), samples, TURNS[[0, 10]].as_quat()
    )
    np.testing.assert_allclose(errors, [0.0, np.pi / 2], atol=1e-9)


def test_the_sign_of_a_quaternion_does_not_matter() -> None:
    quats = TURNS.as_quat()
    samples = PATH[[3, 7]]
    errors = orientation_errors(PATH, quats, samples, -quats[[3, 7]])
    np.testing.assert_allclose(errors, 0.0, atol=1e-9)
