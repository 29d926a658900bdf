"""Encoding: alignment, directrix, frames, cross-sections, trimming, immutability."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import needs_paper_data
from helpers import demo_samples_between_end_planes

import tlgc
from tlgc import align, frames


def test_core_imports_no_other_project_or_transport_package() -> None:
    code = (
        "import sys, tlgc; bad = {'zenoh','pydantic','pinocchio','ruckig','mcap',"
        "'schemas','services','sim_robot','matplotlib','msgpack'} & set(sys.modules); "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_model_is_immutable(reach_model: tlgc.GeneralizedCylinder) -> None:
    with pytest.raises(ValueError, match="read-only"):
        reach_model.directrix[0, 0] = 1.0
    with pytest.raises(AttributeError):
        reach_model.profile = "reference"  # type: ignore[misc]


def test_directrix_is_the_mean_and_arc_length_in_metres(
    reach_demos: list[np.ndarray],
) -> None:
    model = tlgc.encode(reach_demos, cross_section="circle")
    np.testing.assert_allclose(
        model.directrix, np.mean(reach_demos, axis=0), atol=1e-15
    )
    chords = np.linalg.norm(np.diff(model.directrix, axis=0), axis=1)
    np.testing.assert_allclose(
        model.arc_length, np.r_[0, np.cumsum(chords)], atol=1e-12
    )
    assert model.length == pytest.approx(model.arc_length[-1])


def test_frames_are_orthonormal_right_handed(
    reach_model: tlgc.GeneralizedCylinder,
) -> None:
    f = reach_model.frames
    np.testing.assert_allclose(
        np.einsum("nji,njk->nik", f, f), np.broadcast_to(np.eye(3), f.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(f), 1.0, atol=1e-12)


def test_frames_follow_the_tangent_without_twist() -> None:
    # A helix: the rotation-minimising frame has no twist about the tangent,
    # so the normal's derivative has no binormal component (to discretisation).
    s = np.linspace(0, 4 * np.pi, 2000)
    helix = np.stack((np.cos(s), np.sin(s), 0.3 * s), axis=1)
    f = frames.rotation_minimizing_frames(helix)
    dn = np.diff(f[:, :, 1], axis=0)
    twist = np.einsum("ij,ij->i", dn, (f[:-1, :, 2] + f[1:, :, 2]) / 2)
    step = np.linalg.norm(np.diff(helix, axis=0), axis=1)
    assert np.abs(twist / step).max() < 1e-4
    np.testing.assert_allclose(
        np.einsum("ij,ij->i", f[:, :, 0], np.gradient(helix, axis=0))
        / np.linalg.norm(np.gradient(helix, axis=0), axis=1),
        1.0,
        atol=1e-5,
    )


def test_tangents_of_an_evenly_sampled_curve_are_central_differences() -> None:
    # Equal chords (a helix at equal angles), each point moved by round-off:
    # the window of a mean step of arc length ends on the neighbours.
    s = np.linspace(0.0, 2.0 * np.pi, 120)
    helix = np.stack((np.cos(s), np.sin(s), 0.3 * s), axis=1)
    rng = np.random.default_rng(2)
    for _ in range(5):
        noisy = helix * (1.0 + rng.normal(scale=1e-15, size=helix.shape))
        t = frames.tangents(noisy)
        central = noisy[2:] - noisy[:-2]
        central /= np.linalg.norm(central, axis=1, keepdims=True)
        np.testing.assert_allclose(t[1:-1], central, atol=1e-12)


def test_frames_on_a_straight_line_are_constant() -> None:
    line = np.stack((np.linspace(0, 1, 50), np.zeros(50), np.zeros(50)), axis=1)
    f = frames.rotation_minimizing_frames(line)
    np.testing.assert_allclose(f, np.broadcast_to(f[0], f.shape), atol=1e-14)


def test_frames_survive_a_standstill_and_a_sharp_turn() -> None:
    # Stands still for 100 samples (noise only), then turns 90 deg in one step.
    rng = np.random.default_rng(3)
    still = np.zeros((100, 3)) + rng.normal(scale=1e-9, size=(100, 3))
    leg1 = np.stack((np.linspace(0, 1, 100), np.zeros(100), np.zeros(100)), axis=1)
    leg2 = np.stack((np.ones(100), np.linspace(0.01, 1, 100), np.zeros(100)), axis=1)
    curve = np.concatenate((still, leg1, leg2))
    f = frames.rotation_minimizing_frames(curve)
    assert np.isfinite(f).all()
    np.testing.assert_allclose(np.linalg.det(f), 1.0, atol=1e-12)
    # No flip: consecutive normals stay close wherever the curve is smooth.
    dots = np.einsum("ij,ij->i", f[1:, :, 1], f[:-1, :, 1])
    assert dots.min() > 0.7


def test_resampling_aligned_demos_is_the_identity(
    reach_demos: list[np.ndarray],
) -> None:
    out = align.align(reach_demos, 200)
    np.testing.assert_array_equal(out, np.stack(reach_demos))


def test_resampling_a_resampled_demo_changes_nothing_on_a_cubic() -> None:
    t = np.linspace(0, 1, 37)
    cubic = np.stack((t, t**2, t**3), axis=1)
    out = align.resample(cubic, 101)
    u = np.linspace(0, 1, 101)
    np.testing.assert_allclose(out, np.stack((u, u**2, u**3), axis=1), atol=1e-12)


def test_demos_of_different_lengths_and_time_stamps_encode() -> None:
    rng = np.random.default_rng(1)
    demos = tlgc.data.synthetic_demos(
        "arc", n_demos=4, n_points=150, rng=rng, vary_length=True
    )
    assert len({len(d) for d in demos}) > 1
    model = tlgc.encode(demos, cross_section="ellipse", n_points=120)
    assert model.n_points == 120
    assert model.demos.shape == (4, 120, 3)
    times = [np.cumsum(rng.uniform(0.005, 0.015, len(d))) for d in demos]
    timed = tlgc.encode(demos, times=times, n_points=120)
    assert np.isfinite(timed.directrix).all()
    # Time stamps matter: a non-uniform clock gives a different alignment.
    assert not np.allclose(timed.directrix, model.directrix)


def test_dtw_alignment_recovers_a_time_shift() -> None:
    s = np.linspace(0, 1, 200)
    base = np.stack((s, np.sin(np.pi * s), np.zeros_like(s)), axis=1)
    warped_s = s**1.6
    warped = np.stack(
        (warped_s, np.sin(np.pi * warped_s), np.full_like(s, 0.02)), axis=1
    )
    plain = tlgc.encode([base, warped], alignment="resample", cross_section="circle")
    dtw = tlgc.encode([base, warped], alignment="dtw", cross_section="circle")
    # After warping, the second demo's samples match the first's in time: the
    # in-plane spread (the radius) is close to the 0.02 offset everywhere.
    assert dtw.sections.max_radius().max() < 0.6 * plain.sections.max_radius().max()
    ia, ib = align.dtw_path(base, warped)
    assert ia[0] == ib[0] == 0
    assert ia[-1] == ib[-1] == 199
    assert np.all(np.diff(ia) >= 0)
    assert np.all(np.diff(ib) >= 0)


def test_trim_drops_samples_after_frames_and_sections(
    reach_demos: list[np.ndarray],
) -> None:
    full = tlgc.encode(reach_demos, cross_section="spline")
    cut = tlgc.encode(reach_demos, cross_section="spline", trim=(10, 5))
    assert cut.n_points == full.n_points - 15
    np.testing.assert_array_equal(cut.frames, full.frames[10:-5])
    np.testing.assert_array_equal(cut.directrix, full.directrix[10:-5])
    assert cut.arc_length[0] == 0.0
    th = np.linspace(-3, 3, 7)
    idx = np.full(7, 5, dtype=np.intp)
    np.testing.assert_array_equal(
        cut.sections.radius_at(idx, th), full.sections.radius_at(idx + 10, th)
    )
    # The end sections only widen, where a kept sample behind (beyond) them
    # would be outside their sweep (tlgc.leads).
    first = np.zeros(7, dtype=np.intp)
    assert (
        cut.sections.radius_at(first, th) >= full.sections.radius_at(first + 10, th)
    ).all()
    assert tlgc.contains(cut, cut.trimmed_demos).all()


def test_every_demonstration_lies_inside_its_cylinder(
    reach_model: tlgc.GeneralizedCylinder,
) -> None:
    samples = demo_samples_between_end_planes(reach_model)
    assert len(samples) > 0.8 * reach_model.trimmed_demos[:, :].reshape(-1, 3).shape[0]
    assert tlgc.contains(reach_model, samples).all()


def test_spline_radius_is_the_exact_ray_crossing(reach_demos: list[np.ndarray]) -> None:
    model = tlgc.encode(reach_demos, cross_section="spline")
    sec = model.sections
    assert isinstance(sec, tlgc.SplineSections)
    rng = np.random.default_rng(0)
    index = rng.integers(0, sec.n_sections, 400)
    theta = rng.uniform(-np.pi, np.pi, 400)
    rho = sec.radius_at(index, theta)
    # Independent check: sample each loop densely, find where the ray's direction
    # crosses it (sign change of the cross product), interpolate linearly.
    from tlgc import _spline

    s = np.linspace(0, 1, 2001)
    length = np.diff(sec.breaks, axis=1)
    for i, th, r in zip(index[:60], theta[:60], rho[:60], strict=True):
        m = sec.n_pieces[i]
        pts = _spline.evaluate(sec.coefs[i, :m, None], length[i, :m, None] * s).reshape(
            -1, 2
        )
        d = np.array([np.cos(th), np.sin(th)])
        cross = d[0] * pts[:, 1] - d[1] * pts[:, 0]
        k = np.flatnonzero((cross[:-1] <= 0) & (cross[1:] > 0) & (pts[:-1] @ d > 0))
        assert len(k) == 1
        # Bisect the exact piece polynomial inside the bracket.
        piece, j = divmod(int(k[0]), len(s))
        lo, hi = length[i, piece] * s[j], length[i, piece] * s[min(j + 1, len(s) - 1)]
        if j + 1 == len(s):
            piece, lo, hi = piece + 1, 0.0, length[i, piece + 1] * s[1]
        coef = sec.coefs[i, piece]
        for _ in range(60):
            mid = (lo + hi) / 2
            p = _spline.evaluate(coef, np.array(mid))
            lo, hi = (mid, hi) if d[0] * p[1] - d[1] * p[0] <= 0 else (lo, mid)
        crossing = _spline.evaluate(coef, np.array(lo))
        assert crossing @ d == pytest.approx(r, rel=1e-12)


def test_two_demos_and_planar_demos_get_a_minimum_thickness() -> None:
    s = np.linspace(0, 1, 100)
    a = np.stack((s, np.zeros_like(s), np.zeros_like(s)), axis=1)
    b = np.stack((s, np.full_like(s, 0.1), np.zeros_like(s)), axis=1)
    for kind in ("circle", "ellipse", "spline"):
        model = tlgc.encode([a, b], cross_section=kind, min_thickness=1e-3)
        th = np.linspace(-np.pi, np.pi, 13)
        rho = model.sections.radius_at(np.full(13, 50), th)
        assert np.isfinite(rho).all()
        assert rho.min() >= 1e-3 * (1 - 1e-12)
        samples = demo_samples_between_end_planes(model)
        assert tlgc.contains(model, samples).all()


@needs_paper_data
def test_paper_sets_encode_without_nan_and_keep_demos_inside(
    paper_set: tuple[str, np.ndarray, tuple[int, int]],
) -> None:
    _, demos, trim = paper_set
    for kind in ("circle", "ellipse", "spline"):
        model = tlgc.encode(demos, cross_section=kind, trim=trim)
        assert np.isfinite(model.frames).all()
        np.testing.assert_allclose(np.linalg.det(model.frames), 1.0, atol=1e-12)
        rho = model.sections.radius_at(
            np.arange(model.n_points), np.zeros(model.n_points)
        )
        assert np.isfinite(rho).all()
        assert (rho > 0).all()
        assert tlgc.contains(model, demo_samples_between_end_planes(model)).all()


@needs_paper_data
def test_paper_frames_do_not_flip(
    paper_set: tuple[str, np.ndarray, tuple[int, int]],
) -> None:
    _, demos, _ = paper_set
    f = frames.rotation_minimizing_frames(demos.mean(axis=0))
    dots = np.einsum("ij,ij->i", f[1:, :, 1], f[:-1, :, 1])
    # pick_place turns 18.75 deg in one step; nothing turns more than that.
    assert dots.min() > np.cos(np.radians(25))
