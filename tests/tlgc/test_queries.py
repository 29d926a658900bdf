"""tlgc.surface_points, sample_starts' random sources, contains' batch axes.

surface_points: the cylinder's boundary as closed rings in world coordinates.
"""

import numpy as np
import pytest

import tlgc


def test_surface_rings_lie_on_each_section(reach_model: tlgc.GeneralizedCylinder):
    rings = tlgc.surface_points(reach_model, 32)
    n = reach_model.sections.n_sections
    assert rings.shape == (n, 33, 3)
    np.testing.assert_array_equal(rings[:, 0], rings[:, -1])
    # Every ring point is in its section's plane, at the section's boundary
    # distance along its angle.
    offsets = rings - reach_model.directrix[:n, None]
    local = np.einsum("nkj,nji->nki", offsets, reach_model.frames[:n])
    np.testing.assert_allclose(local[..., 0], 0.0, atol=1e-12)
    theta = np.arctan2(local[..., 2], local[..., 1])
    index = np.repeat(np.arange(n), 33)
    rho = reach_model.sections.radius_at(index, theta.ravel()).reshape(n, 33)
    np.testing.assert_allclose(np.hypot(local[..., 1], local[..., 2]), rho, rtol=1e-9)


@pytest.mark.parametrize("n_around", [2, 3.5, "8"])
def test_surface_refuses_a_bad_ring_size(reach_model, n_around):
    with pytest.raises(tlgc.InvalidInput, match="n_around"):
        tlgc.surface_points(reach_model, n_around)


@pytest.mark.parametrize("seed", [0, 12345, np.int64(7)])
def test_sample_starts_takes_a_seed_as_numpy_does(reach_model, seed):
    # SPEC 7: an int seeds default_rng, the same seed gives the same starts.
    starts = tlgc.sample_starts(reach_model, 3, seed)
    assert starts.shape == (3, 3)
    expected = tlgc.sample_starts(reach_model, 3, np.random.default_rng(seed))
    np.testing.assert_array_equal(starts, expected)
    np.testing.assert_array_equal(tlgc.sample_starts(reach_model, 3, seed), starts)
    assert tlgc.contains(reach_model, starts).all()


def test_sample_starts_draws_from_a_generator_and_without_one(reach_model):
    rng = np.random.default_rng(3)
    first = tlgc.sample_starts(reach_model, 4, rng)
    second = tlgc.sample_starts(reach_model, 4, rng)
    # The Generator's own state moves on: a second draw differs from the first.
    assert not np.array_equal(first, second)
    # No rng (or None): a Generator seeded afresh from the system each call.
    a = tlgc.sample_starts(reach_model, 4)
    b = tlgc.sample_starts(reach_model, 4, None)
    assert a.shape == b.shape == (4, 3)
    assert not np.array_equal(a, b)


@pytest.mark.parametrize("rng", [-1, 1.5, "seed", True, np.random])
def test_sample_starts_refuses_what_is_no_random_source(reach_model, rng):
    with pytest.raises(
        tlgc.InvalidInput, match=r"rng must be an int seed >= 0, a numpy"
    ):
        tlgc.sample_starts(reach_model, 3, rng)


def test_synthetic_demos_take_a_seed():
    by_seed = tlgc.data.synthetic_demos("arc", n_demos=2, rng=4)
    by_generator = tlgc.data.synthetic_demos(
        "arc", n_demos=2, rng=np.random.default_rng(4)
    )
    for a, b in zip(by_seed, by_generator, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("cross_section", ["circle", "ellipse"])
def test_contains_keeps_the_points_leading_axes(reach_demos, cross_section):
    model = tlgc.encode(reach_demos, cross_section=cross_section)
    inside = tlgc.sample_starts(model, 6, 1)
    far = inside + 10.0
    points = np.stack((inside, far)).reshape(2, 3, 2, 3)
    found = tlgc.contains(model, points)
    assert found.shape == (2, 3, 2)
    np.testing.assert_array_equal(
        found.ravel(), tlgc.contains(model, points.reshape(-1, 3))
    )
    assert found[0].all()
    assert not found[1].any()
    one = tlgc.contains(model, inside[0])
    assert one.shape == ()
    assert bool(one)


def test_contains_refuses_points_without_three_coordinates(reach_demos):
    model = tlgc.encode(reach_demos, cross_section="circle")
    with pytest.raises(tlgc.InvalidInput, match=r"\(\.\.\., 3\)\), got \(2, 3, 4\)"):
        tlgc.contains(model, np.zeros((2, 3, 4)))
    with pytest.raises(tlgc.InvalidInput, match="it looks transposed"):
        tlgc.contains(model, np.zeros((3, 5)))
    bad = np.zeros((2, 2, 3))
    bad[1, 0, 2] = np.nan
    with pytest.raises(tlgc.InvalidInput, match=r"at index \(1, 0, 2\)"):
        tlgc.contains(model, bad)


@pytest.mark.parametrize("cross_section", ["circle", "ellipse", "spline"])
def test_contains_answers_as_every_section_pair_does(
    reach_demos, cross_section, monkeypatch
):
    # contains settles the points its walk from the nearest directrix sample
    # holds, then tries every pair in reach for the rest, a block at a time:
    # the answers are those of trying every pair for every point at once.
    from tlgc import queries

    model = tlgc.encode(reach_demos, cross_section=cross_section)
    rng = np.random.default_rng(5)
    index = rng.integers(0, model.sections.n_sections, 3000)
    direction = rng.normal(size=(3000, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    reach = model.sections.max_radius()[index] * rng.uniform(0.0, 1.6, 3000)
    points = model.directrix[index] + direction * reach[:, None]
    points = np.concatenate((points, model.trimmed_demos.reshape(-1, 3)))
    every = queries._contains_exact(model, points)
    assert 0.2 < every.mean() < 0.95
    np.testing.assert_array_equal(tlgc.contains(model, points), every)
    # The exact test alone, in blocks, for every point the walk leaves over.
    monkeypatch.setattr(queries, "_BLOCK", 97)
    monkeypatch.setattr(
        queries, "contains_near", lambda m, p, i: np.zeros(len(p), dtype=bool)
    )
    np.testing.assert_array_equal(tlgc.contains(model, points), every)
