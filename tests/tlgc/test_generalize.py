"""Generalization: TPS and LTE maps of a cylinder to new landmark positions."""

from __future__ import annotations

import io

import numpy as np
import pytest
from conftest import needs_paper_data

import tlgc
from tlgc.generalize import (
    laplacian_deform,
    similarity_from_landmarks,
    thin_plate_spline,
    untrimmed_directrix,
)

METHODS = ("lte", "tps")
KINDS = ("circle", "ellipse", "spline")


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _rays(model: tlgc.GeneralizedCylinder, n: int = 12) -> np.ndarray:
    """rho_i(theta) at fixed angles, shape (n_sections, n)."""
    k = model.sections.n_sections
    theta = np.broadcast_to(np.linspace(-np.pi, np.pi, n, endpoint=False), (k, n))
    return model.sections.radius_at(
        np.broadcast_to(np.arange(k)[:, None], (k, n)), theta
    )


def _procrustes(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Best rigid (R, t) with b ~ a R^T + t, and its largest residual."""
    ca, cb = a.mean(0), b.mean(0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))])
    rot = vt.T @ d @ u.T
    t = cb - ca @ rot.T
    return rot, t, float(np.abs(a @ rot.T + t - b).max())


@pytest.fixture(scope="module", params=KINDS)
def model(request: pytest.FixtureRequest) -> tlgc.GeneralizedCylinder:
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=5, n_points=240, rng=np.random.default_rng(21)
    )
    return tlgc.encode(demos, cross_section=request.param, trim=(12, 7))


def _landmarks(
    model: tlgc.GeneralizedCylinder, n: int
) -> tuple[np.ndarray, np.ndarray]:
    index = np.linspace(0, model.n_points - 1, n).round().astype(int)
    return index, model.directrix[index]


# ---------------------------------------------------------------- invariants


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("n_landmarks", [1, 2, 3, 5])
def test_source_equal_to_target_is_the_identity(
    model: tlgc.GeneralizedCylinder, method: str, n_landmarks: int
) -> None:
    _, src = _landmarks(model, n_landmarks)
    out = tlgc.generalize(model, src, src, method=method)  # type: ignore[arg-type]
    np.testing.assert_allclose(out.directrix, model.directrix, atol=1e-12)
    np.testing.assert_allclose(out.frames, model.frames, atol=1e-9)
    np.testing.assert_allclose(out.arc_length, model.arc_length, atol=1e-12)
    np.testing.assert_allclose(_rays(out), _rays(model), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(out.demos, model.demos, atol=1e-12)
    assert out.trim == model.trim
    assert out.cross_section == model.cross_section
    starts = tlgc.sample_starts(model, 4, np.random.default_rng(0))
    np.testing.assert_allclose(
        tlgc.reproduce(out, starts), tlgc.reproduce(model, starts), atol=1e-9
    )


@pytest.mark.parametrize("method", METHODS)
def test_the_identity_keeps_the_frames_of_an_evenly_sampled_skill(method: str) -> None:
    # A helix sampled evenly along its length: every tangent's window ends on
    # a neighbour to round-off, and the window once took one sample or two
    # with the last bits of the arc length (the frames moved by 0.03 here).
    demos = tlgc.data.synthetic_demos(
        "helix", n_demos=3, n_points=150, rng=np.random.default_rng(0), spread=0.05
    )
    model = tlgc.encode(demos, cross_section="circle")
    src = model.directrix[[0, 75, -1]]
    out = tlgc.generalize(model, src, src, method=method)  # type: ignore[arg-type]
    np.testing.assert_allclose(out.directrix, model.directrix, atol=1e-12)
    np.testing.assert_allclose(out.frames, model.frames, atol=1e-9)
    np.testing.assert_allclose(out.demos, model.demos, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("n_landmarks", [1, 2, 3, 4, 6])
def test_landmarks_on_the_directrix_are_met(
    model: tlgc.GeneralizedCylinder, method: str, n_landmarks: int
) -> None:
    rng = np.random.default_rng(n_landmarks)
    index, src = _landmarks(model, n_landmarks)
    tgt = src + rng.normal(scale=0.01, size=src.shape)
    out = tlgc.generalize(model, src, tgt, method=method)  # type: ignore[arg-type]
    np.testing.assert_allclose(out.directrix[index], tgt, atol=1e-9)
    # Still a valid cylinder: orthonormal right-handed frames, positive sections.
    np.testing.assert_allclose(
        np.einsum("kji,kjl->kil", out.frames, out.frames),
        np.broadcast_to(np.eye(3), out.frames.shape),
        atol=1e-9,
    )
    np.testing.assert_allclose(np.linalg.det(out.frames), 1.0, atol=1e-9)
    assert (_rays(out) > 0).all()


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("n_landmarks", [1, 2, 3, 5])
def test_a_rigid_motion_of_all_landmarks_moves_the_model_rigidly(
    model: tlgc.GeneralizedCylinder, method: str, n_landmarks: int
) -> None:
    rng = np.random.default_rng(10 + n_landmarks)
    rot, shift = _rotation(rng), rng.normal(scale=0.3, size=3)
    _, src = _landmarks(model, n_landmarks)
    out = tlgc.generalize(model, src, src @ rot.T + shift, method=method)  # type: ignore[arg-type]
    fit_rot, fit_shift, residual = _procrustes(model.directrix, out.directrix)
    assert residual < 1e-9
    if n_landmarks >= 3:  # fewer leave the rotation about their line free
        np.testing.assert_allclose(fit_rot, rot, atol=1e-9)
        np.testing.assert_allclose(fit_shift, shift, atol=1e-9)
    np.testing.assert_allclose(out.frames, fit_rot @ model.frames, atol=1e-8)
    np.testing.assert_allclose(_rays(out), _rays(model), rtol=1e-8, atol=1e-12)
    starts = tlgc.sample_starts(model, 3, rng)
    np.testing.assert_allclose(
        tlgc.reproduce(out, starts @ fit_rot.T + fit_shift),
        tlgc.reproduce(model, starts) @ fit_rot.T + fit_shift,
        atol=1e-8,
    )


def test_lte_scales_the_sections_with_the_landmarks(
    model: tlgc.GeneralizedCylinder,
) -> None:
    _, src = _landmarks(model, 3)
    centre = src.mean(axis=0)
    out = tlgc.generalize(model, src, centre + 1.5 * (src - centre))
    np.testing.assert_allclose(_rays(out), 1.5 * _rays(model), rtol=1e-9)
    np.testing.assert_allclose(out.length, 1.5 * model.length, rtol=1e-9)


def test_tps_with_four_or_more_landmarks_reproduces_an_affine_map(
    model: tlgc.GeneralizedCylinder,
) -> None:
    affine = np.array([[1.1, 0.2, 0.0], [0.0, 0.9, 0.1], [0.05, 0.0, 1.0]])
    _, src = _landmarks(model, 6)
    src = src + np.random.default_rng(1).normal(scale=0.02, size=src.shape)
    out = tlgc.generalize(model, src, src @ affine.T + 0.1, method="tps")
    np.testing.assert_allclose(
        out.directrix, model.directrix @ affine.T + 0.1, atol=1e-9
    )


def test_tps_sections_enclose_the_mapped_boundary(
    model: tlgc.GeneralizedCylinder,
) -> None:
    _index, src = _landmarks(model, 5)
    tgt = src.copy()
    tgt[-1] += [0.05, -0.04, 0.03]
    z = thin_plate_spline(src, tgt)
    out = tlgc.generalize(model, src, tgt, method="tps")
    k = model.sections.n_sections
    theta = np.linspace(-np.pi, np.pi, 40, endpoint=False)
    rho = _rays(model, 40)
    f = model.frames
    ring = model.directrix[:, None] + rho[..., None] * (
        np.cos(theta)[None, :, None] * f[:, None, :, 1]
        + np.sin(theta)[None, :, None] * f[:, None, :, 2]
    )
    mapped = z(ring.reshape(-1, 3)).reshape(ring.shape) - out.directrix[:, None]
    local = np.einsum("imk,ikd->imd", mapped, out.frames[:, :, 1:3])
    dist = np.hypot(local[..., 0], local[..., 1])
    idx = np.broadcast_to(np.arange(k)[:, None], dist.shape)
    bound = out.sections.radius_at(idx, np.arctan2(local[..., 1], local[..., 0]))
    # Enclosed at the sampled directions, and nearly so in between (the map is
    # far from linear at the scale of the sections next to the moved landmark).
    assert (dist <= bound * 1.05).all()
    assert (dist / bound).max() > 0.9


def test_tps_regularization_trades_landmark_accuracy_for_smoothness() -> None:
    rng = np.random.default_rng(2)
    src = rng.uniform(-0.3, 0.3, (8, 3))
    tgt = src + rng.normal(scale=0.05, size=src.shape)
    errors = [
        np.abs(thin_plate_spline(src, tgt, lam)(src) - tgt).max()
        for lam in (0.0, 0.01, 0.1, 1.0)
    ]
    assert errors[0] < 1e-12
    assert errors == sorted(errors)
    assert errors[-1] > 1e-3


def test_lte_soft_constraints_converge_to_the_hard_ones(
    model: tlgc.GeneralizedCylinder,
) -> None:
    index, src = _landmarks(model, 3)
    tgt = src + np.array([0.0, 0.05, 0.0])
    tgt[0] = src[0]
    hard = tlgc.generalize(model, src, tgt)
    gaps = [
        np.abs(
            tlgc.generalize(model, src, tgt, regularization=lam).directrix[index] - tgt
        ).max()
        for lam in (1e-2, 1e-4, 1e-8)
    ]
    assert gaps == sorted(gaps, reverse=True)
    assert gaps[-1] < 1e-6
    assert np.abs(hard.directrix[index] - tgt).max() < 1e-12


def test_lte_keeps_the_offset_of_a_landmark_off_the_directrix(
    model: tlgc.GeneralizedCylinder,
) -> None:
    i = model.n_points // 2
    box = model.directrix[i] + [0.0, 0.0, -0.01]  # just below the path
    src = np.array([model.directrix[0], box])
    tgt = np.array([model.directrix[0], box + np.array([0.1, 0.0, 0.0])])
    out = tlgc.generalize(model, src, tgt)
    sim = similarity_from_landmarks(src, tgt)
    np.testing.assert_allclose(
        out.directrix[i],
        tgt[1] + sim.scale * sim.rotation @ (model.directrix[i] - box),
        atol=1e-12,
    )


def test_laplacian_deform_meets_constraints_and_keeps_straight_lines_straight() -> None:
    line = np.linspace([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 500)
    ends = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    # With the landmarks' similarity (scale 2) the stretch is exact (eq. 15).
    out = laplacian_deform(line, np.array([0, 499]), ends, scale=2.0)
    np.testing.assert_allclose(out, 2.0 * line, atol=1e-9)
    # Without it, the end rows (first differences) resist the stretch, but the
    # constraints hold and the line stays straight.
    out = laplacian_deform(line, np.array([0, 499]), ends)
    np.testing.assert_allclose(out[[0, 499]], [[0, 0, 0], [2.0, 0, 0]], atol=1e-12)
    # The Laplacian of a line is zero, so a stretched line stays a line.
    np.testing.assert_allclose(out[:, 1:], 0.0, atol=1e-12)
    assert (np.diff(out[:, 0]) > 0).all()


def test_generalized_models_chain_and_round_trip_through_files(
    model: tlgc.GeneralizedCylinder,
) -> None:
    _, src = _landmarks(model, 2)
    tgt = src + np.array([[0.0, 0.0, 0.0], [0.05, 0.02, 0.0]])
    once = tlgc.generalize(model, src, tgt, method="tps")
    assert untrimmed_directrix(once)[2]  # its demos still average to the directrix
    twice = tlgc.generalize(once, tgt, src)
    assert len(twice.options["generalizations"]) == 2  # type: ignore[arg-type]
    assert twice.options["generalizations"][0]["method"] == "tps"  # type: ignore[index]
    buffer = io.BytesIO()
    tlgc.save(twice, buffer)
    back = tlgc.load(io.BytesIO(buffer.getvalue()))
    np.testing.assert_array_equal(back.directrix, twice.directrix)
    assert back.options == twice.options
    assert model.options.get("generalizations") is None  # the input is untouched


@needs_paper_data
@pytest.mark.parametrize("method", METHODS)
def test_paper_models_generalize(
    paper_set: tuple[str, np.ndarray, tuple[int, int]], method: str
) -> None:
    _name, demos, trim = paper_set
    m = tlgc.encode(demos, trim=trim, cross_section="ellipse")
    src = m.directrix[[0, -1]]
    tgt = src + np.array([[0.0, 0.0, 0.0], [0.1 * m.length, 0.0, 0.0]])
    out = tlgc.generalize(m, src, tgt, method=method)  # type: ignore[arg-type]
    np.testing.assert_allclose(out.directrix[[0, -1]], tgt, atol=1e-9)
    same = tlgc.generalize(m, src, src, method=method)  # type: ignore[arg-type]
    np.testing.assert_allclose(same.frames, m.frames, atol=1e-8)


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize("method", METHODS)
def test_bad_landmarks_are_refused(
    model: tlgc.GeneralizedCylinder, method: str
) -> None:
    _, src = _landmarks(model, 4)

    def call(source: object, target: object, **kw: object) -> None:
        tlgc.generalize(model, source, target, method=method, **kw)  # type: ignore[arg-type]

    with pytest.raises(tlgc.InvalidInput, match="target must have the shape of source"):
        call(src, src[:2])
    with pytest.raises(tlgc.InvalidInput, match="transposed"):
        call(src.T, src.T)
    with pytest.raises(tlgc.InvalidInput, match="at least one landmark"):
        call(np.zeros((0, 3)), np.zeros((0, 3)))
    bad = src.copy()
    bad[1, 2] = np.nan
    with pytest.raises(tlgc.InvalidInput, match="source must be finite"):
        call(bad, src)
    with pytest.raises(tlgc.InvalidInput, match="target must be finite"):
        call(src, bad)
    with pytest.raises(tlgc.InvalidInput, match=r"source\[2\] duplicates source\[0\]"):
        call(src[[0, 1, 0, 3]], src)
    with pytest.raises(tlgc.InvalidInput, match=r"target\[1\] duplicates target\[0\]"):
        call(src, src[[0, 0, 2, 3]])
    with pytest.raises(tlgc.InvalidInput, match="regularization"):
        call(src, src, regularization=-1.0)
    with pytest.raises(tlgc.InvalidInput, match="unknown method"):
        tlgc.generalize(model, src, src, method="rbf")  # type: ignore[arg-type]


def test_lte_refuses_two_landmarks_at_one_sample(
    model: tlgc.GeneralizedCylinder,
) -> None:
    near = model.directrix[40] + [[0.0, 0.0, 1e-4], [0.0, 0.0, -1e-4]]
    with pytest.raises(tlgc.InvalidInput, match="distinct samples"):
        tlgc.generalize(model, near, near + 0.01)
    # TPS takes them (they are distinct points).
    tlgc.generalize(model, near, near + 0.01, method="tps")


def test_tps_refuses_a_map_that_folds_the_cylinder(
    model: tlgc.GeneralizedCylinder,
) -> None:
    _index, src = _landmarks(model, 5)
    tgt = src.copy()
    tgt[2] = src[0] + 2.0 * (src[0] - src[2])  # the middle thrown back past the start
    with pytest.raises(tlgc.InvalidInput, match="folds"):
        tlgc.generalize(model, src, tgt, method="tps")
