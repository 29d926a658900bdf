"""Barycentric coordinates of a start among the demonstrations' starts."""

from __future__ import annotations

import numpy as np
import pytest

import tlgc
from tlgc import _section_exit
from tlgc.barycentric import start_hull, start_weights


def _general_model(n_demos: int = 4, seed: int = 3) -> tlgc.GeneralizedCylinder:
    """Demonstrations whose first samples are in general position in 3-D."""
    rng = np.random.default_rng(seed)
    base = tlgc.data.synthetic_demos("helix", n_demos=n_demos, n_points=150, rng=rng)
    shifts = rng.normal(scale=0.01, size=(n_demos, 3))
    return tlgc.encode([d + s for d, s in zip(base, shifts, strict=True)])


@pytest.fixture(scope="module")
def model() -> tlgc.GeneralizedCylinder:
    return _general_model()


def _local(model: tlgc.GeneralizedCylinder, points: np.ndarray) -> np.ndarray:
    return (points - model.directrix[0]) @ model.frames[0]


def test_four_starts_in_general_position_give_tetrahedra(
    model: tlgc.GeneralizedCylinder,
) -> None:
    assert start_hull(model).kind == "tetrahedra"


def test_a_blend_of_the_starts_gets_its_own_weights_back(
    model: tlgc.GeneralizedCylinder,
) -> None:
    # Four points in general position: the weights of a blend are unique.
    firsts = model.trimmed_demos[:, 0]
    blend = np.random.default_rng(1).dirichlet(np.ones(4), size=50)
    starts = np.concatenate((firsts, blend @ firsts))
    got = start_weights(model, start_hull(model), _local(model, starts))
    np.testing.assert_allclose(
        got.weights, np.concatenate((np.eye(4), blend)), atol=1e-9
    )
    assert not got.beta.any()


def test_weights_are_convex_and_keep_the_plane_position(
    model: tlgc.GeneralizedCylinder,
) -> None:
    hull = start_hull(model)
    rng = np.random.default_rng(2)
    lo, hi = tlgc.approach.start_band(model)
    starts = tlgc.sample_starts(model, 200, rng)
    starts += rng.uniform(lo, hi, size=(200, 1)) * model.frames[0, :, 0]
    got = start_weights(model, hull, _local(model, starts))
    assert (got.weights >= 0.0).all()
    np.testing.assert_allclose(got.weights.sum(axis=1), 1.0, atol=1e-12)
    # Linear precision in the plane: the blend of the starts is P*'s place.
    np.testing.assert_allclose(
        got.weights @ hull.points[:, 1:], got.nearest, atol=1e-12
    )
    inside = got.beta == 0.0
    assert inside.any()
    assert (~inside).any()
    np.testing.assert_allclose(got.nearest[inside], _local(model, starts)[inside, 1:])


def test_a_depth_beyond_the_hull_is_moved_into_its_span(
    model: tlgc.GeneralizedCylinder,
) -> None:
    hull = start_hull(model)
    firsts = model.trimmed_demos[:, 0]
    blend = np.random.default_rng(4).dirichlet(np.ones(4), size=20) @ firsts
    local = _local(model, blend)
    depth = local[:, 0]
    spans = []
    for z in (depth - 1.0, depth + 1.0):
        moved = local.copy()
        moved[:, 0] = z
        got = start_weights(model, hull, moved)
        spans.append(got.weights @ hull.points[:, 0])
        np.testing.assert_allclose(got.weights @ hull.points[:, 1:], local[:, 1:])
    # Far below and far above: the hull's lowest and highest depth there.
    assert (spans[0] <= depth + 1e-12).all()
    assert (spans[1] >= depth - 1e-12).all()
    lo, hi = tlgc.barycentric.depth_span(hull, local[:, 1:])
    np.testing.assert_allclose(spans[0], lo, atol=1e-12)
    np.testing.assert_allclose(spans[1], hi, atol=1e-12)


def test_weights_move_continuously_with_the_start(
    model: tlgc.GeneralizedCylinder,
) -> None:
    hull = start_hull(model)
    rng = np.random.default_rng(5)
    starts = tlgc.sample_starts(model, 300, rng)
    step = 1e-6 * hull.scale * rng.normal(size=starts.shape)
    a = start_weights(model, hull, _local(model, starts)).weights
    b = start_weights(model, hull, _local(model, starts + step)).weights
    # Piecewise linear: the change is of the order of the step over the starts'
    # spacing (well below 1e-3 for a step of 1e-6 of the section).
    assert np.abs(a - b).max() <= 1e-3


@pytest.mark.parametrize(
    ("case", "kind"),
    [
        ("two", "segment"),
        ("collinear", "segment"),
        ("identical", "point"),
        ("coplanar", "triangles"),
    ],
)
def test_degenerate_starts_give_finite_convex_weights(case: str, kind: str) -> None:
    rng = np.random.default_rng(9)
    base = tlgc.data.synthetic_demos("helix", n_demos=4, n_points=80, rng=rng)
    if case == "two":
        demos = base[:2]
    elif case == "collinear":
        shift = np.array([0.0, 0.02, 0.0])
        demos = [base[0] + f * shift for f in (-1.0, 0.0, 1.0)]
    elif case == "identical":
        demos = [base[0]] * 3
    else:
        demos = base
    model = tlgc.encode(demos)
    hull = start_hull(model)
    assert hull.kind == kind
    starts = np.concatenate(
        (model.trimmed_demos[:, 0], tlgc.sample_starts(model, 20, rng))
    )
    got = start_weights(model, hull, _local(model, starts))
    assert np.isfinite(got.weights).all()
    assert np.isfinite(got.nearest).all()
    assert (got.weights >= 0.0).all()
    np.testing.assert_allclose(got.weights.sum(axis=1), 1.0, atol=1e-12)
    lo, hi = tlgc.barycentric.depth_span(hull, got.nearest)
    assert (lo <= hi).all()
    if kind != "point":
        # The starts span no volume: one depth at each place, their blend's.
        np.testing.assert_allclose(lo, got.weights @ hull.points[:, 0], atol=1e-12)
        np.testing.assert_allclose(hi, lo)
        # Every demonstration's own start is a vertex: its own weight.
        own = got.weights[: model.n_demos]
        np.testing.assert_allclose(own, np.eye(model.n_demos), atol=1e-9)


def test_a_start_outside_the_shadow_reports_its_way_to_the_section(
    model: tlgc.GeneralizedCylinder,
) -> None:
    hull = start_hull(model)
    theta = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
    rho = model.sections.radius_at(np.zeros(12, dtype=np.intp), theta)
    plane = 0.999 * rho[:, None] * np.column_stack((np.cos(theta), np.sin(theta)))
    local = np.column_stack((np.zeros(12), plane))
    got = start_weights(model, hull, local)
    out = got.beta > 0.0
    assert out.sum() >= 6
    assert (got.beta[out] <= 1.0).all()
    # q = (1 - beta) p_H + beta g.
    b = got.beta[out, None]
    np.testing.assert_allclose(
        (1 - b) * got.nearest[out] + b * got.boundary[out], plane[out], atol=1e-9
    )


def test_rays_leave_the_first_section_on_its_boundary(
    model: tlgc.GeneralizedCylinder,
) -> None:
    rng = np.random.default_rng(6)
    theta = rng.uniform(0.0, 2.0 * np.pi, 200)
    rho = model.sections.radius_at(np.zeros(200, dtype=np.intp), theta)
    unit = np.column_stack((np.cos(theta), np.sin(theta)))
    phi = rng.uniform(0.0, 2.0 * np.pi, 200)
    rho_phi = model.sections.radius_at(np.zeros(200, dtype=np.intp), phi)
    origin = 0.3 * rng.uniform(size=(200, 1)) * rho_phi[:, None]
    origin = origin * np.column_stack((np.cos(phi), np.sin(phi)))
    # Targets inside (a tenth short of the boundary) and outside (beyond it).
    for scale, inside in ((0.9, True), (1.5, False)):
        q = scale * rho[:, None] * unit
        exit_, reach, q_inside = _section_exit.exit_points(model, origin, q)
        assert (q_inside == inside).all()
        np.testing.assert_allclose(
            np.linalg.norm(exit_ - origin, axis=1), reach, rtol=1e-12
        )
        radius = model.sections.radius_at(
            np.zeros(200, dtype=np.intp), np.arctan2(exit_[:, 1], exit_[:, 0])
        )
        gap = np.linalg.norm(exit_, axis=1) - radius
        if inside:
            # Beyond the target, on the tabulated boundary.
            assert (reach >= np.linalg.norm(q - origin, axis=1)).all()
            assert np.abs(gap).max() <= 1e-3 * radius.max()
        else:
            # Refined onto the section itself, from inside.
            assert (gap <= 0.0).all()
            assert gap.min() >= -1e-9 * radius.max()


def test_flat_cells_of_near_coplanar_starts_give_no_nan() -> None:
    # Seven demonstrations' first points (a refinement added one next to the
    # first): qhull's triangulation of them held flat cells, whose transform
    # is not-a-number and whose weights were picked for every start.
    local = np.array(
        [
            [0.0029255292995186703, -0.03275184527938202, -0.00747698049754849],
            [-0.0016348585471711006, -0.005700931006492379, 0.003217785537580924],
            [-0.0002966927021100638, 0.027452656305648547, 0.003942794003695002],
            [0.0011920803987310992, 0.02810901176386414, 0.0013433605995970459],
            [-0.008585913684947355, -0.011658786714411087, 0.015082475432583254],
            [0.003661145522314582, 0.025798686990193137, -0.003287230940909421],
            [0.002738709713664443, -0.031248792059420296, -0.012822204134998344],
        ]
    )
    hull = tlgc.barycentric._triangulate(local, 0.057)
    assert hull.kind == "tetrahedra"
    assert np.isfinite(hull.transforms).all()
    blend = np.random.default_rng(0).dirichlet(np.ones(7), size=200)
    starts = blend @ local
    w = tlgc.barycentric._coordinates(hull, starts[:, 0], starts[:, 1:])
    assert np.isfinite(w).all()
    assert (w >= 0.0).all()
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
    # Linear precision: the weights give the start back.
    np.testing.assert_allclose(w @ local, starts, atol=1e-12)
