"""Cross-sections: grid and direction queries agree with radius_at; mapped splines."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

import tlgc
from tlgc import _spline_rays
from tlgc.spline_sections import _knot_table


def _grid_by_radius_at(sections: tlgc.CrossSections, theta: np.ndarray) -> np.ndarray:
    k, n = len(theta), sections.n_sections
    return sections.radius_at(
        np.broadcast_to(np.arange(n), (k, n)), np.broadcast_to(theta[:, None], (k, n))
    )


@pytest.mark.parametrize("wide", [False, True])
def test_radius_grid_is_radius_at_to_the_bit(
    reach_model: tlgc.GeneralizedCylinder, wide: bool
) -> None:
    rng = np.random.default_rng(1)
    # More angles than one block of the spline solve, and angles beyond a turn.
    theta = rng.uniform(-10.0, 10.0, 40) if wide else rng.uniform(-np.pi, np.pi, 90)
    sections = reach_model.sections
    np.testing.assert_array_equal(
        sections.radius_grid(theta), _grid_by_radius_at(sections, theta)
    )
    assert sections.radius_grid(theta[:0]).shape == (0, sections.n_sections)


@pytest.mark.parametrize("kind", ["circle", "ellipse", "spline"])
def test_radius_toward_is_radius_at_of_the_direction(
    reach_demos: list[np.ndarray], kind: str
) -> None:
    # Every kind answers a direction vector as radius_at its angle, to
    # round-off (circles exactly), in the broadcast shape; a zero vector as
    # angle 0 (arctan2(0, 0)), a finite radius.
    sections = tlgc.encode(reach_demos, cross_section=kind).sections
    rng = np.random.default_rng(3)
    n = sections.n_sections
    theta = rng.uniform(-np.pi, np.pi, (2, 500))
    index = rng.integers(0, n, (2, 500))
    length = rng.uniform(1e-6, 5.0, 500)
    x, y = length * np.cos(theta), length * np.sin(theta)
    want = sections.radius_at(index, np.arctan2(y, x))
    got = sections.radius_toward(index, x, y)
    assert got.shape == (2, 500)
    np.testing.assert_allclose(got, want, rtol=1e-13)
    if kind == "circle":
        np.testing.assert_array_equal(got, want)
    # One direction per column, two sections per column (as a pair's planes).
    both = np.stack((index[0], index[0] + 1)) % n
    np.testing.assert_allclose(
        sections.radius_toward(both, x[0], y[0]),
        sections.radius_at(both, np.arctan2(y[0], x[0])),
        rtol=1e-13,
    )
    zero = sections.radius_toward(index[0, :3], np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(
        zero, sections.radius_at(index[0, :3], np.zeros(3)), rtol=1e-13
    )
    assert np.isfinite(zero).all()


def test_spline_queries_agree_whatever_the_layout(
    reach_demos: list[np.ndarray],
) -> None:
    sections = tlgc.encode(reach_demos, cross_section="spline").sections
    assert isinstance(sections, tlgc.SplineSections)
    rng = np.random.default_rng(2)
    n = sections.n_sections
    theta = rng.uniform(-np.pi, np.pi, (n, 7))
    rows = np.broadcast_to(np.arange(n)[:, None], theta.shape)
    by_rows = sections.radius_at(rows, theta)
    one_by_one = sections.radius_at(rows.copy().ravel(), theta.ravel())
    np.testing.assert_array_equal(by_rows.ravel(), one_by_one)
    # Along a direction vector: the same ray, to round-off.
    x, y = 3.0 * np.cos(theta), 3.0 * np.sin(theta)
    np.testing.assert_allclose(sections.radius_toward(rows, x, y), by_rows, rtol=1e-12)


@pytest.mark.parametrize("table", ["uniform", "searched"])
def test_few_rays_are_the_blocks_rays_to_the_bit(
    reach_demos: list[np.ndarray], table: str
) -> None:
    # A handful of rays is solved one at a time in Python floats: the same
    # numbers as the numpy block, on both knot lookups (equally spaced breaks,
    # and the sorted search a sheared table needs), at knots and at the start.
    sections = tlgc.encode(reach_demos, cross_section="spline").sections
    assert isinstance(sections, tlgc.SplineSections)
    n = sections.n_sections
    if table == "searched":
        sections = sections.transformed(_shear(n))
    assert bool(sections._tables.uniform_pieces) == (table == "uniform")
    rng = np.random.default_rng(4)
    index = rng.integers(0, n, 3000)
    theta = rng.uniform(-7.0, 7.0, 3000)
    theta[:200] = (
        sections.start_angle[index[:200]]
        + sections.knot_angles[
            index[:200], rng.integers(0, sections.knot_angles.shape[1], 200)
        ]
    )
    theta[200:210] = sections.start_angle[index[200:210]]
    block = sections.radius_at(index, theta)
    assert len(block) > _spline_rays._FEW
    sizes = np.resize([1, 2, 5, _spline_rays._FEW], 3000)
    edges = np.concatenate(([0], np.cumsum(sizes)))
    edges = edges[edges <= 3000]
    few = [sections.radius_at(index[a:b], theta[a:b]) for a, b in pairwise(edges)]
    np.testing.assert_array_equal(np.concatenate(few), block[: edges[-1]])


def _assert_fresh_tables(sections: tlgc.SplineSections) -> None:
    tables = sections.__dict__["_tables"]  # kept from the sections it came from
    fresh = _spline_rays.RayTables.of(
        sections.breaks,
        sections.coefs,
        sections.n_pieces,
        sections.knot_angles,
        sections.start_angle,
    )
    for field in ("table", "lengths", "packed_coefs", "search_keys", "start_angle"):
        np.testing.assert_array_equal(getattr(tables, field), getattr(fresh, field))
    np.testing.assert_array_equal(tables.n_pieces, fresh.n_pieces)
    for kept, built in zip(tables.inner_knots, fresh.inner_knots, strict=True):
        np.testing.assert_array_equal(kept, built)
    assert (tables.width, tables.m_max, tables.uniform_pieces) == (
        fresh.width,
        fresh.m_max,
        fresh.uniform_pieces,
    )


def test_scaled_and_selected_sections_keep_the_tables_a_build_makes(
    reach_demos: list[np.ndarray],
) -> None:
    # encode fits, scales and selects the sections after the fit has built
    # their ray tables: those are carried over, the same as built afresh.
    sections = tlgc.encode(reach_demos, cross_section="spline").sections
    assert isinstance(sections, tlgc.SplineSections)
    _assert_fresh_tables(sections)
    n = sections.n_sections
    scaled = sections.scaled(np.linspace(0.5, 2.0, n))
    _assert_fresh_tables(scaled)
    _assert_fresh_tables(scaled.select(slice(3, n - 5)))
    # Rows by an index array, or sheared (searched) tables: built on first use.
    assert "_tables" not in sections.select(np.arange(0, n, 2)).__dict__
    sheared = sections.transformed(_shear(n))
    sheared.radius_at(np.array([0]), np.array([0.3]))
    assert "_tables" not in sheared.select(slice(0, 10)).__dict__


def test_one_ray_clips_and_divides_as_numpy() -> None:
    values = [-1.5, -0.0, 0.0, 0.5, 1.0, 2.0, np.inf, -np.inf, np.nan]
    for x in values:
        expected = float(np.minimum(np.maximum(x, 0.0), 1.0))
        got = _spline_rays._clip(x, 0.0, 1.0)
        assert np.array_equal(got, expected, equal_nan=True)
        assert np.signbit(got) == np.signbit(expected)
        for b in values:
            with np.errstate(divide="ignore", invalid="ignore"):
                quotient = float(np.divide(x, b))
            assert np.array_equal(_spline_rays._divide(x, b), quotient, equal_nan=True)


def _shear(n: int) -> np.ndarray:
    a = np.array([[1.2, 0.3], [-0.1, 0.8]])
    return np.broadcast_to(a, (n, 2, 2)).copy()


def test_transformed_spline_is_the_image_of_the_loop(
    reach_demos: list[np.ndarray],
) -> None:
    sections = tlgc.encode(reach_demos, cross_section="spline").sections
    assert isinstance(sections, tlgc.SplineSections)
    n = sections.n_sections
    linear = _shear(n)
    mapped = sections.transformed(linear)
    # The table is that of the mapped pieces, as a fit through them would make it.
    table, start = _knot_table(mapped.breaks, mapped.coefs, mapped.n_pieces)
    np.testing.assert_array_equal(mapped.knot_angles, table)
    np.testing.assert_array_equal(mapped.start_angle, start)
    # The ray toward A p meets the mapped loop at A times the old crossing along p.
    rng = np.random.default_rng(3)
    index = rng.integers(0, n, 300)
    theta = rng.uniform(-np.pi, np.pi, 300)
    p = sections.radius_at(index, theta)[:, None] * np.stack(
        (np.cos(theta), np.sin(theta)), axis=1
    )
    q = np.einsum("kij,kj->ki", linear[index], p)
    rho = mapped.radius_toward(index, q[:, 0], q[:, 1])
    np.testing.assert_allclose(rho, np.hypot(q[:, 0], q[:, 1]), rtol=1e-11)


def test_transformed_by_a_similarity_keeps_the_table(
    reach_demos: list[np.ndarray],
) -> None:
    sections = tlgc.encode(reach_demos, cross_section="spline").sections
    assert isinstance(sections, tlgc.SplineSections)
    n = sections.n_sections
    phi, scale = 0.7, 1.5
    rotation = scale * np.array(
        [[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]]
    )
    mapped = sections.transformed(np.broadcast_to(rotation, (n, 2, 2)))
    np.testing.assert_array_equal(mapped.knot_angles, sections.knot_angles)
    theta = np.linspace(-np.pi, np.pi, 13)
    np.testing.assert_allclose(
        mapped.radius_grid(theta + phi), scale * sections.radius_grid(theta), rtol=1e-12
    )


def test_a_transformed_model_saves_and_loads_bit_for_bit(
    reach_demos: list[np.ndarray],
) -> None:
    model = tlgc.encode(reach_demos, cross_section="spline")
    src = model.directrix[[0, 60, 120, 199]]
    tgt = src + np.array(
        [[0.0, 0.0, 0.0], [0.0, 0.01, 0.0], [0.02, 0.0, 0.0], [0.0] * 3]
    )
    moved = tlgc.generalize(model, src, tgt, method="tps")
    back = tlgc.model_from_bytes(tlgc.model_to_bytes(moved))
    theta = np.linspace(-3.0, 3.0, 11)
    np.testing.assert_array_equal(
        back.sections.radius_grid(theta), moved.sections.radius_grid(theta)
    )
