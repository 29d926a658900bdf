"""The lean quaternion helpers give the numbers of the straightforward ones."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from tlgc import quaternions as quat


def _from_matrix_stacked(rotation: np.ndarray) -> np.ndarray:
    """Shepperd's method with every pivot's candidate row stacked (the old code)."""
    m = np.ascontiguousarray(rotation.reshape(-1, 9).T)
    sq = np.stack(
        (m[0] - m[4] - m[8], m[4] - m[0] - m[8], m[8] - m[0] - m[4], m[0] + m[4] + m[8])
    )
    s10, s02, s21 = m[3] + m[1], m[2] + m[6], m[7] + m[5]
    d21, d02, d10 = m[7] - m[5], m[2] - m[6], m[3] - m[1]
    one = 1.0 + sq
    candidates = np.stack(
        (
            (one[0], s10, s02, d21),
            (s10, one[1], s21, d02),
            (s02, s21, one[2], d10),
            (d21, d02, d10, one[3]),
        )
    )
    n = m.shape[1]
    q = candidates[np.argmax(sq, axis=0), :, np.arange(n)]
    q /= np.sqrt(np.einsum("ij,ij->i", q, q))[:, None]
    return q.reshape(*rotation.shape[:-2], 4)


def _continuous_copy(q: np.ndarray, axis: int = -2) -> np.ndarray:
    arr = np.moveaxis(np.array(q, dtype=np.float64), axis, 0)
    dots = np.einsum("i...c,i...c->i...", arr[1:], arr[:-1])
    arr[1:] *= np.cumprod(np.where(dots < 0.0, -1.0, 1.0), axis=0)[..., None]
    return np.moveaxis(arr, 0, axis)


def test_from_matrix_is_bit_identical_to_stacked_candidates() -> None:
    # Every pivot, half turns (ties between pivots) and a (2, 3, ...) batch.
    half = Rotation.from_rotvec(np.pi * np.eye(3)).as_matrix()
    for r in (
        Rotation.random(3000, random_state=3).as_matrix(),
        half,
        np.eye(3)[None],
        Rotation.random(24, random_state=4).as_matrix().reshape(2, 3, 4, 3, 3),
    ):
        assert np.array_equal(quat.from_matrix(r), _from_matrix_stacked(r))


def test_inverse_times_conjugate_and_continuous_are_exact() -> None:
    gen = np.random.default_rng(5)
    a = Rotation.random(500, random_state=6).as_quat()
    b = Rotation.random(500, random_state=7).as_quat()
    assert np.array_equal(quat.inverse_times(a, b), quat.multiply(quat.conjugate(a), b))
    conj = np.array(a)
    conj[:, :3] *= -1.0
    assert np.array_equal(quat.conjugate(a), conj)
    flipped = a * np.where(gen.random(500) < 0.4, -1.0, 1.0)[:, None]
    batch = np.stack((flipped, -flipped[::-1]), axis=1)  # (500, 2, 4)
    assert np.array_equal(quat.continuous(flipped), _continuous_copy(flipped))
    assert np.array_equal(
        quat.continuous(batch, axis=0), _continuous_copy(batch, axis=0)
    )
    inplace = np.array(flipped)
    quat.make_continuous(inplace)
    assert np.array_equal(inplace, _continuous_copy(flipped))


def test_resample_steps_once_per_segment_as_per_sample() -> None:
    q = quat.continuous(Rotation.random(40, random_state=8).as_quat())
    times = np.cumsum(np.random.default_rng(9).random(40))
    for m in (15, 39, 40, 200):
        at = np.linspace(times[0], times[-1], m)
        j = np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 2)
        s = (at - times[j]) / (times[j + 1] - times[j])
        step = quat.log(quat.multiply(quat.conjugate(q[j]), q[j + 1]))
        expected = quat.multiply(q[j], quat.exp(s[:, None] * step))
        assert np.array_equal(quat.resample(q, times, at), expected)
