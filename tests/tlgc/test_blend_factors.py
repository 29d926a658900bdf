"""The blend factors of ``correspondence="demos"`` and the membership ratio."""

from __future__ import annotations

import numpy as np
import pytest

import tlgc
from tlgc import _section_ratio
from tlgc.blend_factors import concentration, factors, probe_weights


@pytest.mark.parametrize("n", [2, 3, 4, 5, 7])
def test_probe_weights_are_convex_and_never_a_vertex_or_the_mean(n: int) -> None:
    weights, n_coarse = probe_weights(n)
    assert weights.shape[1] == n
    assert 0 < n_coarse < len(weights) or n == 2
    assert (weights >= 0.0).all()
    np.testing.assert_allclose(weights.sum(axis=1), 1.0)
    lam = concentration(weights)
    assert (lam < 1.0 - 1e-9).all()
    assert (lam > 1e-9).all()
    assert len(np.unique(np.round(weights, 9), axis=0)) == len(weights)


def test_concentration_is_one_at_a_demonstration_and_zero_at_the_mean() -> None:
    np.testing.assert_allclose(concentration(np.eye(4)), 1.0)
    assert concentration(np.full(4, 0.25)) == pytest.approx(0.0)
    w = np.random.default_rng(0).dirichlet(np.ones(4), size=100)
    lam = concentration(w)
    assert ((lam >= 0.0) & (lam <= 1.0)).all()


def test_a_ratio_at_most_one_is_inside(reach_model: tlgc.GeneralizedCylinder) -> None:
    model = reach_model
    rng = np.random.default_rng(1)
    k = model.n_points
    index = rng.integers(0, k, size=3000)
    radius = model.sections.max_radius()[index]
    offset = rng.normal(size=(3000, 3)) * radius[:, None]
    points = model.directrix[index] + offset
    r = _section_ratio.ratios(model, points, index)
    inside = tlgc.contains(model, points)
    assert (r <= 1.0).sum() >= 300
    assert inside[r <= 1.0].all()
    # And well inside (a tenth of the way to the boundary) is found as inside.
    near = (
        model.directrix[index]
        + 0.1
        * offset
        / np.linalg.norm(offset, axis=1, keepdims=True)
        * model.sections.radius_at(index, np.zeros(3000)).min()
    )
    assert (_section_ratio.ratios(model, near, index) <= 1.0).all()


def test_factors_are_in_range_and_one_where_blends_need_no_help(
    reach_model: tlgc.GeneralizedCylinder,
) -> None:
    got = factors(reach_model)
    assert got.pull.shape == got.squeeze.shape == (reach_model.n_points,)
    assert (got.pull >= 0.0).all()
    assert ((got.squeeze >= 0.0) & (got.squeeze <= 1.0)).all()
    assert np.isfinite(got.pull).all()
    # Most samples keep every blend whole.
    assert ((got.pull == 0.0) & (got.squeeze == 1.0)).mean() >= 0.5
    assert factors(reach_model) is got


def test_identical_demonstrations_have_nothing_to_blend() -> None:
    demo = tlgc.data.synthetic_demos(
        "arc", n_demos=1, n_points=60, rng=np.random.default_rng(3)
    )[0]
    model = tlgc.encode([demo] * 3)
    got = factors(model)
    assert not got.pull.any()
    assert (got.squeeze == 1.0).all()


def lines_model() -> tlgc.GeneralizedCylinder:
    """Parallel lines that all start on the first plane: no lead-in at all."""
    demos = tlgc.data.synthetic_demos(
        "lines", n_demos=6, n_points=135, rng=np.random.default_rng(1), spread=0.2
    )
    model = tlgc.encode(demos, cross_section="circle")
    assert model.lead[0] == 0.0
    return model


def test_a_point_on_the_first_plane_has_its_ratio_there_without_a_lead_in() -> None:
    model = lines_model()
    c, frame = model.directrix[0], model.frames[0]
    rho = float(model.sections.radius_at(np.zeros(1, dtype=np.intp), np.zeros(1))[0])
    # Half-way out on the plane, then behind it or past it by round-off (a
    # blend of points on the plane lands on either side).
    for depth in (-1e-15, 0.0, 1e-15):
        point = c + 0.5 * rho * frame[:, 1] + depth * frame[:, 0]
        assert tlgc.contains(model, point)
        r = _section_ratio.ratios(model, point[None], np.zeros(1, dtype=np.intp))
        assert r[0] == pytest.approx(0.5)
    # Beyond round-off behind the plane, it is outside.
    behind = c + 0.5 * rho * frame[:, 1] - 1e-6 * frame[:, 0]
    assert not tlgc.contains(model, behind)
    assert _section_ratio.ratios(model, behind[None], np.zeros(1, dtype=np.intp)) > 1


def test_blends_of_starts_on_a_convex_first_section_are_not_pulled() -> None:
    model = lines_model()
    got = factors(model)
    # Circles hold every blend of points inside them: nothing to draw in at
    # the start (round-off once asked for a pull of 2221 there).
    assert (got.pull[:10] == 0.0).all()
    assert (got.squeeze[:10] == 1.0).all()
    w = np.random.default_rng(0).dirichlet(np.full(model.n_demos, 0.5), size=20)
    starts = w @ model.trimmed_demos[:, 0]
    paths, _, mixed = tlgc.correspondence.demo_paths(model, starts)
    assert not mixed.any()
    np.testing.assert_allclose(paths[:, 0], starts, rtol=0, atol=1e-12)
