"""The demonstrations' correspondence (``correspondence="demos"``) and the lead-in."""

from __future__ import annotations

import zlib

import numpy as np
import pytest
from conftest import needs_paper_data

import tlgc
from tlgc import blend_factors
from tlgc.blend_factors import factors
from tlgc.containment import keep_inside
from tlgc.polar import points_from_radii, ratios, start_coordinates


@pytest.fixture(scope="module", params=["circle", "spline"])
def model(request: pytest.FixtureRequest) -> tlgc.GeneralizedCylinder:
    demos = tlgc.data.synthetic_demos(
        "helix", n_demos=5, n_points=200, rng=np.random.default_rng(7)
    )
    return tlgc.encode(demos, cross_section=request.param)


def reproduce(*args, **kwargs):
    """``tlgc.reproduce`` with the demonstrations' correspondence by default."""
    kwargs.setdefault("correspondence", "demos")
    return tlgc.reproduce(*args, **kwargs)


def _blends(
    model: tlgc.GeneralizedCylinder, n: int, seed: int, alpha: float = 1.0
) -> np.ndarray:
    """Dirichlet(alpha) blends (n, 3) of the demonstrations' first samples."""
    firsts = model.trimmed_demos[:, 0]
    rng = np.random.default_rng(seed)
    weights = rng.dirichlet(np.full(len(firsts), alpha), size=n)
    return weights @ firsts


def _inside(model: tlgc.GeneralizedCylinder, paths: np.ndarray) -> np.ndarray:
    """``tlgc.contains`` of paths (k, K, 3), (k, K)."""
    return np.asarray(tlgc.contains(model, paths))


def _whole(model: tlgc.GeneralizedCylinder) -> np.ndarray:
    """Samples where every blend keeps its full offset."""
    got = factors(model)
    return (got.pull == 0.0) & (got.squeeze == 1.0)


def test_vocabulary_is_exported() -> None:
    assert tlgc.CORRESPONDENCES == ("demos", "polar")
    assert "correspondence" in tlgc.reproduce.__code__.co_varnames


def test_a_demos_own_start_reproduces_that_demo(
    model: tlgc.GeneralizedCylinder,
) -> None:
    kept = factors(model).squeeze == 1.0
    demos = model.trimmed_demos
    paths = reproduce(model, demos[:, 0])
    np.testing.assert_allclose(paths[:, 0], demos[:, 0], atol=1e-12)
    np.testing.assert_allclose(paths[:, kept], demos[:, kept], atol=1e-12)
    spread = np.mean(
        [
            np.linalg.norm(a - b, axis=1).mean()
            for i, a in enumerate(demos)
            for b in demos[i + 1 :]
        ]
    )
    assert np.linalg.norm(paths - demos, axis=2).mean() <= 0.05 * spread


def test_every_start_in_the_start_hull_stays_inside_for_every_strategy(
    model: tlgc.GeneralizedCylinder,
) -> None:
    lo, hi = tlgc.approach.start_band(model)
    t0 = model.frames[0, :, 0]
    deep = _blends(model, 10, 7)
    deep -= ((deep - model.directrix[0]) @ t0)[:, None] * t0
    deep += np.linspace(lo, hi, 10)[:, None] * t0
    starts = np.concatenate(
        (
            model.trimmed_demos[:, 0],
            _blends(model, 30, 1),
            _blends(model, 30, 2, alpha=0.3),
            deep,
        )
    )
    for strategy in tlgc.STRATEGIES:
        kwargs = {"eta_f": 0.4, "gamma": 3.0} if strategy == "adaptive" else {}
        paths = reproduce(model, starts, strategy=strategy, **kwargs)
        assert np.isfinite(paths).all()
        np.testing.assert_allclose(paths[:, 0], starts, atol=1e-9)
        assert _inside(model, paths).all(), strategy


def test_starts_over_the_whole_first_section_stay_inside(
    model: tlgc.GeneralizedCylinder,
) -> None:
    # Outside the start hull the path blends a demos' path and the paper's
    # boundary path, and tlgc.containment draws it in where it would leave.
    starts = tlgc.sample_starts(model, 40, np.random.default_rng(2))
    for strategy in ("fixed", "convergent", "divergent"):
        paths = reproduce(model, starts, strategy=strategy)
        assert np.isfinite(paths).all()
        np.testing.assert_allclose(paths[:, 0], starts, atol=1e-9)
        assert _inside(model, paths).all(), strategy


def test_keep_inside_leaves_a_path_that_stays_inside_bit_for_bit(
    model: tlgc.GeneralizedCylinder,
) -> None:
    paths = reproduce(model, _blends(model, 10, 5))
    assert _inside(model, paths).all()
    assert np.array_equal(keep_inside(model, paths.copy()), paths)


def test_keep_inside_draws_a_leaving_path_in_and_keeps_its_start(
    model: tlgc.GeneralizedCylinder,
) -> None:
    # A path pushed out of the cylinder on a stretch of its middle: there,
    # twice the section's largest radius along its normal.
    path = reproduce(model, _blends(model, 1, 6))
    middle = slice(model.n_points // 3, model.n_points // 2)
    rows = np.arange(model.n_points)[middle]
    pushed = path.copy()
    reach = 2.0 * model.sections.max_radius()[rows]
    pushed[0, middle] = (
        model.directrix[middle] + reach[:, None] * model.frames[middle, :, 1]
    )
    assert not _inside(model, pushed).all()
    kept = keep_inside(model, pushed.copy())
    assert _inside(model, kept).all()
    np.testing.assert_array_equal(kept[:, 0], pushed[:, 0])
    # Only where it left (and the envelope's width about it) did it move.
    far = np.ones(model.n_points, dtype=bool)
    width = 2 * tlgc.fit.smoothing_half_width(model.n_points) + 1
    far[max(middle.start - width, 0) : middle.stop + width] = False
    np.testing.assert_array_equal(kept[0, far], pushed[0, far])


def _assert_rows_drawn_in_as_alone(model: tlgc.GeneralizedCylinder) -> None:
    # Three paths, two pushed out on different stretches, drawn in together:
    # each comes back as it does drawn in alone, bit for bit.
    paths = reproduce(model, _blends(model, 3, 8))
    n = model.n_points
    pushed = paths.copy()
    for row, where in enumerate((slice(n // 5, n // 4), slice(2 * n // 3, n - 9))):
        reach = 2.0 * model.sections.max_radius()[where]
        pushed[row, where] = (
            model.directrix[where] + reach[:, None] * model.frames[where, :, 1]
        )
    kept = keep_inside(model, pushed.copy())
    assert _inside(model, kept).all()
    for row in range(len(pushed)):
        alone = keep_inside(model, pushed[row : row + 1].copy())
        np.testing.assert_array_equal(kept[row : row + 1], alone)
    np.testing.assert_array_equal(kept[2], paths[2])
    # Chosen rows, in place: those as drawn in together, the others untouched.
    chosen = pushed.copy()
    assert keep_inside(model, chosen, rows=np.array([1, 2])) is chosen
    np.testing.assert_array_equal(chosen[1:], kept[1:])
    np.testing.assert_array_equal(chosen[0], pushed[0])


def test_keep_inside_draws_each_row_in_as_alone(
    model: tlgc.GeneralizedCylinder,
) -> None:
    _assert_rows_drawn_in_as_alone(model)


@needs_paper_data
def test_keep_inside_draws_each_row_in_as_alone_on_pick_place() -> None:
    # The draw used to rewrite every row at the samples any row moved, as
    # c + 1 (x - c): on pick_place that changed other rows by round-off.
    demos, trim = tlgc.data.load_paper_dataset("pick_place")
    _assert_rows_drawn_in_as_alone(tlgc.encode(demos, trim=trim))


@needs_paper_data
def test_keep_inside_holds_a_path_whose_neighbours_its_draw_pushes_out() -> None:
    # reaching1's spline cylinder folds where the demos lie far apart in phase:
    # there the radial draw of the last round pushed a neighbour of this
    # near-demo blend (only pulled, not squeezed) out of the cylinder.
    demos, trim = tlgc.data.load_paper_dataset("reaching1")
    model = tlgc.encode(demos, cross_section="spline", trim=trim)
    w = np.array([0.0, 0.98, 0.0, 0.02])
    scale = blend_factors.concentration(w) ** factors(model).pull[:, None]
    c = model.directrix
    path = (c + scale * (np.einsum("j,jkd->kd", w, model.trimmed_demos) - c))[None]
    assert not _inside(model, path).all()
    kept = keep_inside(model, path.copy())
    assert _inside(model, kept).all()
    np.testing.assert_array_equal(kept[:, 0], path[:, 0])


def test_the_weights_are_convex_blends_of_the_demos_at_each_index(
    model: tlgc.GeneralizedCylinder,
) -> None:
    # Inside the start hull a fixed-strategy path is w X where the factors are
    # 1: solve for w there and check it is one convex weight.
    start = _blends(model, 1, 3)[0]
    path = reproduce(model, start)
    full = np.flatnonzero(_whole(model))[5:]
    demos = model.trimmed_demos[:, full].reshape(model.n_demos, -1)
    system = np.vstack((demos.T, np.ones(model.n_demos)))
    rhs = np.concatenate((path[full].ravel(), [1.0]))
    w = np.linalg.lstsq(system, rhs, rcond=None)[0]
    assert (w >= -1e-9).all()
    np.testing.assert_allclose(system @ w, rhs, atol=1e-9)


def test_strategies_reach_their_targets_at_the_end(
    model: tlgc.GeneralizedCylinder,
) -> None:
    start = _blends(model, 1, 4)[0]
    convergent = reproduce(model, start, strategy="convergent")
    divergent = reproduce(model, start, strategy="divergent")
    # The rescaled schedule ends at the target exactly: the mean end, and the
    # nearest demonstration's end.
    np.testing.assert_allclose(convergent[-1], model.directrix[-1], atol=1e-12)
    ends = model.trimmed_demos[:, -1]
    assert np.linalg.norm(ends - divergent[-1], axis=1).min() <= 1e-12
    with pytest.raises(tlgc.InvalidInput, match="needs both eta_f and gamma"):
        reproduce(model, start, strategy="adaptive")


def test_the_schedule_falls_from_one_to_zero(model: tlgc.GeneralizedCylinder) -> None:
    plan = tlgc.correspondence.weight_schedule(model, 2, "convergent")
    assert plan is not None
    _, a = plan
    np.testing.assert_allclose(a[:, :2], 1.0)
    np.testing.assert_allclose(a[:, -1], 0.0, atol=1e-15)
    assert (np.diff(a, axis=1) <= 1e-15).all()
    still = tlgc.correspondence.weight_schedule(model, 1, "adaptive", 0.5, 0.0)
    assert still is not None
    np.testing.assert_allclose(still[1], 1.0)


def test_batch_equals_single_starts(model: tlgc.GeneralizedCylinder) -> None:
    starts = np.concatenate(
        (_blends(model, 3, 5), tlgc.sample_starts(model, 3, np.random.default_rng(5)))
    )
    batch = reproduce(model, starts, strategy="convergent")
    for k, start in enumerate(starts):
        np.testing.assert_allclose(
            batch[k], reproduce(model, start, strategy="convergent"), atol=1e-14
        )


def test_polar_on_the_first_plane_is_the_papers_reproduction_bit_for_bit(
    model: tlgc.GeneralizedCylinder,
) -> None:
    starts = tlgc.sample_starts(model, 6, np.random.default_rng(6))
    for strategy in ("fixed", "convergent"):
        coords = start_coordinates(model, starts)
        eta = ratios(model, coords.eta0, strategy)
        expected = points_from_radii(model, coords.theta, eta, coords.rho)
        got = reproduce(model, starts, strategy=strategy, correspondence="polar")
        np.testing.assert_array_equal(got, expected)


def test_a_start_off_the_plane_starts_there_and_joins_smoothly(
    model: tlgc.GeneralizedCylinder,
) -> None:
    lo, hi = tlgc.approach.start_band(model)
    t0 = model.frames[0, :, 0]
    base = _blends(model, 1, 8)[0]
    base -= ((base - model.directrix[0]) @ t0) * t0
    for depth in (0.9 * lo, 0.9 * hi):
        start = base + depth * t0
        for correspondence in tlgc.CORRESPONDENCES:
            path = reproduce(model, start, correspondence=correspondence)
            np.testing.assert_allclose(path[0], start, atol=1e-12)
            assert tlgc.contains(model, path).all()
            # Smooth: no step larger than a few of the skill's own steps.
            steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
            assert steps.max() <= 4.0 * np.diff(model.arc_length).max()


def test_starts_far_behind_the_plane_raise_or_clamp(
    model: tlgc.GeneralizedCylinder,
) -> None:
    lo, _ = tlgc.approach.start_band(model)
    far = model.directrix[0] + (lo - 1.0) * model.frames[0, :, 0]
    for correspondence in tlgc.CORRESPONDENCES:
        with pytest.raises(tlgc.InvalidInput, match="start depths"):
            reproduce(model, far, correspondence=correspondence)
        path = reproduce(model, far, correspondence=correspondence, outside="clamp")
        depth = (path[0] - model.directrix[0]) @ model.frames[0, :, 0]
        assert depth == pytest.approx(lo, abs=1e-9)
        assert tlgc.contains(model, path).all()


def test_a_start_outside_the_section_and_hull_raises_or_clamps(
    model: tlgc.GeneralizedCylinder,
) -> None:
    far = (
        model.directrix[0]
        + 10.0 * model.sections.max_radius()[0] * (model.frames[0, :, 1])
    )
    with pytest.raises(tlgc.InvalidInput, match="start hull"):
        reproduce(model, far)
    path = reproduce(model, far, outside="clamp")
    assert np.isfinite(path).all()
    assert tlgc.contains(model, path).all()


@pytest.mark.parametrize("case", ["two", "collinear", "identical", "coplanar"])
def test_degenerate_demo_sets_give_finite_paths_from_their_starts(case: str) -> None:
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
    own = model.trimmed_demos[:, 0]
    lo, _ = tlgc.approach.start_band(model)
    far = (
        model.directrix[0]
        + 10.0 * model.sections.max_radius()[0] * (model.frames[0, :, 1])
    )
    behind = model.directrix[0] + (lo - 1.0) * model.frames[0, :, 0]
    starts = np.concatenate(
        (own, tlgc.sample_starts(model, 10, rng), far[None], behind[None])
    )
    for strategy in ("fixed", "convergent", "divergent"):
        paths = reproduce(model, starts, strategy=strategy, outside="clamp")
        assert np.isfinite(paths).all()
        np.testing.assert_allclose(paths[: len(own), 0], own, atol=1e-9)
        # Wherever the demonstrations themselves are inside, so are their paths.
        demos_in = tlgc.contains(model, model.trimmed_demos.reshape(-1, 3))
        own_in = tlgc.contains(model, paths[: len(own)].reshape(-1, 3))
        assert own_in[demos_in].all()
        assert tlgc.contains(model, paths.reshape(-1, 3)).mean() >= 0.95
        # From the starts inside the first section, every point.
        section = paths[len(own) : len(own) + 10]
        assert _inside(model, section).all(), (case, strategy)
    for start in (far, behind):
        with pytest.raises(tlgc.InvalidInput, match="start"):
            reproduce(model, start)
    kinds = {
        "two": "segment",
        "collinear": "segment",
        "identical": "point",
        "coplanar": "triangles",
    }
    assert tlgc.barycentric.start_hull(model).kind == kinds[case]


def test_starts_that_are_not_numbers_are_refused(
    model: tlgc.GeneralizedCylinder,
) -> None:
    start = model.trimmed_demos[0, 0].copy()
    for bad in (np.nan, np.inf):
        start[1] = bad
        with pytest.raises(tlgc.InvalidInput, match="finite"):
            reproduce(model, start, outside="clamp")


def test_obstacles_with_both_methods_are_cleared(
    model: tlgc.GeneralizedCylinder,
) -> None:
    start = model.trimmed_demos[2, 0]
    base = reproduce(model, start)
    sphere = tlgc.Sphere(base[70], 0.15 * float(model.sections.max_radius()[70]))
    for avoidance in ("ratio", "deform"):
        path = reproduce(model, start, obstacles=[sphere], avoidance=avoidance)
        np.testing.assert_allclose(path[0], start, atol=1e-12)
        gap = np.linalg.norm(path - sphere.center, axis=1) - sphere.radius
        assert gap.min() >= -1e-9 * sphere.radius
    clear = tlgc.Sphere(model.directrix[70] + 10.0, 0.01)
    np.testing.assert_array_equal(reproduce(model, start, obstacles=[clear]), base)


def test_starts_off_the_hull_past_an_obstacle_they_miss_are_held_inside_too(
    model: tlgc.GeneralizedCylinder,
) -> None:
    # Starts over the whole first section: their paths are drawn in where they
    # would leave, with obstacles as without (the same paths when none is hit).
    starts = tlgc.sample_starts(model, 40, np.random.default_rng(2))
    base = reproduce(model, starts)
    clear = tlgc.Sphere(model.directrix[70] + 10.0, 0.01)
    for avoidance in ("ratio", "deform"):
        got = reproduce(model, starts, obstacles=[clear], avoidance=avoidance)
        np.testing.assert_array_equal(got, base)
    assert _inside(model, base).all()


@pytest.mark.parametrize("section", ["circle", "ellipse", "spline"])
def test_polar_paths_joined_from_the_demos_starts_stay_inside(section: str) -> None:
    # The demos start at different depths; the polar path joined from a start
    # off the first plane runs off its planes (on this set 36 points left the
    # circle and ellipse cylinders) and is drawn in where it would leave.
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=5, n_points=200, rng=np.random.default_rng(7)
    )
    model = tlgc.encode(demos, cross_section=section)
    firsts = model.trimmed_demos[:, 0]
    depth = (firsts - model.directrix[0]) @ model.frames[0, :, 0]
    assert np.abs(depth).max() > 0.1 * model.sections.max_radius()[0]
    # Some of them project outside the first section: moved onto its boundary.
    paths = tlgc.reproduce(model, firsts, correspondence="polar", outside="clamp")
    assert np.isfinite(paths).all()
    assert _inside(model, paths).all()
    moved = np.linalg.norm(paths[:, 0] - firsts, axis=1)
    assert (moved <= 1e-12).sum() >= 2


def test_generalized_models_and_corrections_work_with_the_demos(
    model: tlgc.GeneralizedCylinder,
) -> None:
    src = model.directrix[[0, -1]]
    shift = np.array([[0.0, 0.0, 0.0], [0.05, 0.02, 0.0]])
    moved = tlgc.generalize(model, src, src + shift)
    start = moved.trimmed_demos[1, 0]
    path = reproduce(moved, start)
    np.testing.assert_allclose(path[0], start, atol=1e-12)
    assert tlgc.contains(moved, path).all()
    np.testing.assert_allclose(path[-1], moved.trimmed_demos[1, -1], atol=1e-9)
    original = reproduce(model, model.trimmed_demos[0, 0])
    corrected = original + np.array([0.0, 0.0, 0.01])
    fix = tlgc.Correction.from_pair(original, corrected)
    again = reproduce(model, model.trimmed_demos[0, 0], corrections=[fix])
    np.testing.assert_allclose(again, corrected, atol=1e-12)


def test_every_demo_sample_is_inside_thanks_to_the_lead_in_and_out(
    model: tlgc.GeneralizedCylinder,
) -> None:
    assert tlgc.contains(model, model.trimmed_demos.reshape(-1, 3)).all()


@pytest.mark.parametrize("section", ["circle", "ellipse", "spline"])
@pytest.mark.parametrize(("kind", "seed"), [("reach", 0), ("reach", 1), ("helix", 2)])
def test_a_demo_that_starts_far_behind_the_others_is_inside_too(
    kind: str, seed: int, section: str
) -> None:
    # On these sets a demo starts behind the first plane at a larger radius
    # than its crossing: the swept first section missed up to 37 of its
    # samples (ratio 1.015), so the end section is widened to hold them.
    demos = tlgc.data.synthetic_demos(
        kind, n_demos=5, n_points=300, rng=np.random.default_rng(seed)
    )
    model = tlgc.encode(demos, cross_section=section)
    assert tlgc.contains(model, model.trimmed_demos).all()
    # From their own first points the demos reproduce themselves, inside.
    paths = tlgc.reproduce(model, model.trimmed_demos[:, 0], correspondence="demos")
    assert _inside(model, paths).all()


@needs_paper_data
def test_paper_demos_and_their_blends_stay_inside(
    paper_set: tuple[str, np.ndarray, tuple[int, int]],
) -> None:
    name, demos, trim = paper_set
    model = tlgc.encode(demos, cross_section="spline", trim=trim)
    assert tlgc.contains(model, model.trimmed_demos.reshape(-1, 3)).all()
    starts = np.concatenate(
        (
            model.trimmed_demos[:, 0],
            _blends(model, 20, 11),
            _blends(model, 20, 12, alpha=0.3),
        )
    )
    for strategy in ("fixed", "convergent"):
        paths = reproduce(model, starts, strategy=strategy)
        np.testing.assert_allclose(paths[:, 0], starts, atol=1e-9)
        assert np.isfinite(paths).all()
        assert _inside(model, paths).all(), (name, strategy)


@needs_paper_data
def test_paper_starts_next_to_a_demonstration_stay_inside(
    paper_set: tuple[str, np.ndarray, tuple[int, int]],
) -> None:
    # As the weights leave a demonstration, the pull sweeps its blends along
    # the segment from it towards the directrix; where the sections fold
    # (reaching1, samples 350-410) that segment leaves the cylinder, and a
    # squeeze that held the demonstration and the probe weights once let a
    # start 0.5 % of the way to its neighbours out by 1.2 %.
    name, demos, trim = paper_set
    model = tlgc.encode(demos, cross_section="spline", trim=trim)
    firsts = model.trimmed_demos[:, 0]
    n = len(firsts)
    eye = np.eye(n)
    rest = (1.0 - eye) / (n - 1)
    weights = [
        (1.0 - f) * eye[j] + f * towards
        for f in np.geomspace(1e-3, 0.3, 12)
        for j in range(n)
        for towards in [rest[j], *(eye[k] for k in range(n) if k != j)]
    ]
    paths = reproduce(model, np.asarray(weights) @ firsts)
    assert _inside(model, paths).all(), name


@needs_paper_data
def test_paper_starts_over_the_first_section_stay_inside_and_start_there(
    paper_set: tuple[str, np.ndarray, tuple[int, int]],
) -> None:
    # Starts inside the first section but outside the demos' start hull: none
    # is moved (on alpha, the hull's nearest point to some lies outside the
    # section, which once clamped them), and no path leaves the cylinder.
    # On reaching1 with splines, two starts in the hull's shadow joined a
    # blend that starts 4 cm behind the plane: the join's samples taken in the
    # lead-in were passed as known inside, and left by up to 12 %.
    name, demos, trim = paper_set
    for kind in ("circle", "ellipse", "spline"):
        model = tlgc.encode(demos, cross_section=kind, trim=trim)
        # The benchmark's starts (benchmarks/compare/targets.py), and 40 more.
        seeds = ((40, 0), (60, zlib.crc32(name.encode()) + 1))
        starts = np.concatenate(
            [tlgc.sample_starts(model, n, np.random.default_rng(s)) for n, s in seeds]
        )
        for strategy in ("fixed", "convergent"):
            paths = reproduce(model, starts, strategy=strategy)
            np.testing.assert_allclose(paths[:, 0], starts, atol=1e-12)
            assert _inside(model, paths).all(), (name, kind, strategy)


def test_a_batch_in_blocks_equals_the_batch_at_once(
    model: tlgc.GeneralizedCylinder, monkeypatch: pytest.MonkeyPatch
) -> None:
    far = (
        model.directrix[0]
        + 3.0 * model.sections.max_radius()[0] * (model.frames[0, :, 1])
    )
    starts = np.concatenate(
        (
            _blends(model, 5, 21),
            tlgc.sample_starts(model, 5, np.random.default_rng(21)),
            far[None],
        )
    )
    kwargs = {"strategy": "convergent", "outside": "clamp"}
    for correspondence in tlgc.CORRESPONDENCES:
        whole = reproduce(model, starts, correspondence=correspondence, **kwargs)
        with monkeypatch.context() as patch:
            # Blocks of 3 starts, the last one shorter.
            patch.setattr(tlgc.correspondence, "_BLOCK_POINTS", 3 * model.n_points + 1)
            blocks = reproduce(model, starts, correspondence=correspondence, **kwargs)
        np.testing.assert_array_equal(blocks, whole)
        with pytest.raises(tlgc.InvalidInput, match="start"):
            reproduce(model, starts, correspondence=correspondence)


def test_the_demos_are_the_default_and_the_reference_profile_keeps_the_papers(
    model: tlgc.GeneralizedCylinder,
) -> None:
    starts = np.concatenate((model.trimmed_demos[:, 0], _blends(model, 5, 3)))
    np.testing.assert_array_equal(
        tlgc.reproduce(model, starts),
        tlgc.reproduce(model, starts, correspondence="demos"),
    )
    assert not np.allclose(
        tlgc.reproduce(model, starts),
        tlgc.reproduce(model, starts, correspondence="polar"),
    )
    assert tlgc.correspondence.default_correspondence(model) == "demos"
    authors = tlgc.encode(list(model.demos), profile="reference")
    assert tlgc.correspondence.default_correspondence(authors) == "polar"
    start = authors.directrix[0]
    np.testing.assert_array_equal(
        tlgc.reproduce(authors, start),
        tlgc.reproduce(authors, start, correspondence="polar"),
    )
