"""Random synthetic skills: every reproduction finite, at its start, and inside.

Seeded draws of the synthetic kinds (parallel lines among them, the paper's
Fig. 11 case), 2 to 6 demonstrations of 40 to 400 samples, every cross-section,
spreads from 5 mm to 20 cm, equal or varied lengths; starts in the demos' start
hull and uniform over the first section; every strategy and both
correspondences. The first draws found a start pulled onto the directrix and
its sideways join left unchecked (seeds 7 and 10).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeAlias

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import tlgc
from tlgc.obstacles import AVOIDANCE
from tlgc.similarity import similarity_from_landmarks

STRATEGIES = {
    "fixed": {},
    "convergent": {},
    "divergent": {},
    "adaptive": {"eta_f": 0.5, "gamma": 3.0},
}


def draw(
    seed: int,
    n_demos: tuple[int, int],
    n_points: tuple[int, int],
    spreads: tuple[float, ...],
    *,
    section: bool = True,
    vary: bool = True,
) -> tuple[list[np.ndarray], str]:
    """Demonstrations of a seeded random skill, and its cross-section.

    The draws, in order: kind, number of demos, samples, the cross-section (if
    ``section``, else ``"spline"``), spread, then the demos (with varied lengths
    if ``vary`` draws so).
    """
    rng = np.random.default_rng(seed)
    kind = str(rng.choice(["reach", "arc", "helix", "lines"]))
    n, k = int(rng.integers(*n_demos)), int(rng.integers(*n_points))
    kind_of_section = (
        str(rng.choice(["circle", "ellipse", "spline"])) if section else "spline"
    )
    spread = float(rng.choice(spreads))
    demos = tlgc.data.synthetic_demos(
        kind,  # type: ignore[arg-type]
        n_demos=n,
        n_points=k,
        rng=rng,
        spread=spread,
        vary_length=bool(rng.integers(2)) if vary else False,
    )
    return demos, kind_of_section


def random_skill(seed: int) -> tlgc.GeneralizedCylinder:
    demos, section = draw(seed, (2, 7), (40, 400), (0.005, 0.05, 0.2))
    return tlgc.encode(demos, cross_section=section)  # type: ignore[arg-type]


Image: TypeAlias = Callable[[np.ndarray], np.ndarray]


def similar_pair(
    demos: list[np.ndarray], section: str, rng: np.random.Generator
) -> tuple[tlgc.GeneralizedCylinder, tlgc.GeneralizedCylinder, Image, float]:
    """A skill, the skill learnt from a similar copy of its demos, the map, its scale.

    The similarity ``x -> s R x + t`` is drawn from ``rng``: a random rotation,
    a scale of 0.5, 1 or 3, a shift of about a metre.
    """
    turn, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    turn *= np.sign(np.linalg.det(turn))
    scale, shift = float(rng.choice([0.5, 1.0, 3.0])), rng.normal(0.0, 1.0, 3)

    def image(x: np.ndarray) -> np.ndarray:
        return np.asarray(scale * np.asarray(x) @ turn.T + shift)

    model = tlgc.encode(demos, cross_section=section)  # type: ignore[arg-type]
    copy = tlgc.encode([image(d) for d in demos], cross_section=section)  # type: ignore[arg-type]
    return model, copy, image, scale


@pytest.mark.parametrize("seed", range(100))
def test_every_reproduction_is_finite_starts_at_its_start_and_stays_inside(
    seed: int,
) -> None:
    model = random_skill(seed)
    rng = np.random.default_rng(1000 + seed)
    firsts = model.trimmed_demos[:, 0]
    hull = rng.dirichlet(np.full(model.n_demos, 0.5), size=12) @ firsts
    section = tlgc.sample_starts(model, 12, rng)
    for starts in (hull, section):
        for strategy, options in STRATEGIES.items():
            for correspondence in tlgc.CORRESPONDENCES:
                paths = np.asarray(
                    tlgc.reproduce(
                        model,
                        starts,
                        strategy=strategy,  # type: ignore[arg-type]
                        correspondence=correspondence,
                        outside="clamp",
                        **options,  # type: ignore[arg-type]
                    )
                )
                what = f"{strategy}, {correspondence}"
                assert np.isfinite(paths).all(), what
                # Clamped starts move onto the section; these are inside it.
                gap = np.linalg.norm(paths[:, 0] - starts, axis=1)
                inside_start = tlgc.contains(model, starts)
                assert (gap[inside_start] <= 1e-9).all(), what
                assert tlgc.contains(model, paths[:, 1:].reshape(-1, 3)).all(), what


def obstacle_skill(seed: int) -> tlgc.GeneralizedCylinder:
    demos, section = draw(seed, (3, 7), (60, 300), (0.02, 0.05, 0.1), vary=False)
    return tlgc.encode(demos, cross_section=section)  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", range(70))
def test_paths_around_an_obstacle_stay_inside_and_clear(seed: int) -> None:
    # Seed 62: Method I's new ratios along a blend's rays, off the section
    # planes, left the cylinder at the end of an arc.
    model = obstacle_skill(seed)
    rng = np.random.default_rng(2000 + seed)
    starts = rng.dirichlet(np.ones(model.n_demos), size=8) @ model.trimmed_demos[:, 0]
    mid = model.n_points // 2
    radius = 0.3 * float(model.sections.radius_at(np.array([mid]), np.zeros(1))[0])
    ball = tlgc.Sphere(
        model.directrix[mid] + np.array([0.0, 0.0, 0.3 * radius]), radius
    )
    for correspondence in tlgc.CORRESPONDENCES:
        try:
            paths = np.asarray(
                tlgc.reproduce(
                    model,
                    starts,
                    obstacles=[ball],
                    avoidance="ratio",
                    correspondence=correspondence,
                )
            )
        except tlgc.NoFeasibleReproduction:
            continue  # refused, with its reason: never a path through it
        assert np.isfinite(paths).all()
        np.testing.assert_allclose(paths[:, 0], starts, rtol=0, atol=1e-9)
        assert tlgc.contains(model, paths.reshape(-1, 3)).all(), correspondence
        gap = np.linalg.norm(paths - ball.center, axis=-1) - ball.radius
        assert gap.min() >= -1e-9 * ball.radius, correspondence


@pytest.mark.parametrize(
    ("seed", "section"),
    [
        (78, "ellipse"),
        (95, "circle"),
        (102, "ellipse"),
        (102, "spline"),
        (164, "ellipse"),
    ],
)
def test_blends_stay_inside_where_the_demonstrations_do_not(
    seed: int, section: str
) -> None:
    # The sections are fitted to where the demos cross their planes: on these
    # (wide arcs, coarse or thin helices) some of the demos' own samples lie
    # outside. The blends next to them stayed outside too (seeds 102 to 178, as
    # they were drawn then), or left next to one just inside (102, ellipse).
    demos, _ = draw(seed, (2, 7), (40, 400), (0.005, 0.05, 0.2), section=False)
    model = tlgc.encode(demos, cross_section=section)  # type: ignore[arg-type]
    own = tlgc.contains(model, model.trimmed_demos.reshape(-1, 3))
    assert not own.all()
    rng = np.random.default_rng(seed + 1)
    starts = rng.dirichlet(np.full(model.n_demos, 0.5), size=30)
    starts = starts @ model.trimmed_demos[:, 0]
    for strategy in ("fixed", "convergent", "divergent"):
        paths = np.asarray(tlgc.reproduce(model, starts, strategy=strategy))  # type: ignore[arg-type]
        assert tlgc.contains(model, paths[:, 1:].reshape(-1, 3)).all(), strategy


@pytest.mark.parametrize("seed", range(20))
def test_generalizing_by_a_similarity_commutes_with_reproducing(seed: int) -> None:
    # Only the end moved (LTE), or three landmarks moved rigidly (TPS): the
    # generalized skill is the similarity's image, and so is every path. The
    # first draws found the frames of an evenly sampled skill moving by 0.03
    # with the last bits of its arc length (seeds 8, 12, 16, 19).
    model = random_skill(seed)
    rng = np.random.default_rng(3000 + seed)
    ends = model.directrix[[0, -1]]
    three = model.directrix[[0, model.n_points // 2, -1]]
    angle = rng.uniform(-np.pi, np.pi)
    c, s = np.cos(angle), np.sin(angle)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    moves = (
        (
            "lte",
            ends,
            ends + np.r_[np.zeros(3), rng.normal(0.0, 0.05, 3)].reshape(2, 3),
        ),
        ("tps", three, three @ turn.T + rng.normal(0.0, 0.3, 3)),
    )
    firsts = model.trimmed_demos[:, 0]
    starts = np.concatenate(
        (
            rng.dirichlet(np.full(model.n_demos, 0.5), size=6) @ firsts,
            tlgc.sample_starts(model, 6, rng),
        )
    )
    for method, source, target in moves:
        moved = tlgc.generalize(model, source, target, method=method)  # type: ignore[arg-type]
        sim = similarity_from_landmarks(model.directrix, moved.directrix)
        np.testing.assert_allclose(moved.frames, sim.rotation @ model.frames, atol=1e-9)
        for strategy in ("fixed", "convergent"):
            for correspondence in tlgc.CORRESPONDENCES:
                want = tlgc.reproduce(
                    model, starts, strategy=strategy, correspondence=correspondence
                )
                got = tlgc.reproduce(
                    moved,
                    sim.apply(starts),
                    strategy=strategy,
                    correspondence=correspondence,
                )
                what = f"{method}, {strategy}, {correspondence}"
                np.testing.assert_allclose(
                    got, sim.apply(np.asarray(want)), rtol=0, atol=1e-9, err_msg=what
                )


@pytest.mark.parametrize("seed", range(30))
def test_the_order_of_the_demonstrations_does_not_matter(seed: int) -> None:
    # A demo that crosses a plane more than once gives its row more points,
    # and the other rows repeat their first point: the ellipses' moments
    # counted the copies, so the first demo drew the axes (seed 21: 12 %).
    demos, _ = draw(seed, (2, 7), (40, 400), (0.005, 0.05, 0.2))
    order = np.random.default_rng(4000 + seed).permutation(len(demos))
    theta = np.linspace(-np.pi, np.pi, 16, endpoint=False)
    for section in ("circle", "ellipse", "spline"):
        model = tlgc.encode(demos, cross_section=section)  # type: ignore[arg-type]
        other = tlgc.encode([demos[i] for i in order], cross_section=section)  # type: ignore[arg-type]
        np.testing.assert_allclose(other.directrix, model.directrix, atol=1e-12)
        np.testing.assert_allclose(
            other.sections.radius_grid(theta),
            model.sections.radius_grid(theta),
            rtol=1e-9,
            err_msg=section,
        )


@pytest.mark.parametrize("seed", range(30))
def test_a_similar_copy_of_the_demonstrations_learns_the_similar_skill(
    seed: int,
) -> None:
    # The world's frame is the user's choice: a rotated, moved and scaled copy
    # of the demonstrations learns the image of the skill. The frames' turn
    # once came from the world's axes (the spline sections' sampling angles
    # with it) and the floor of the sections from the world-aligned bounding
    # box: a reproduction moved by up to 16 % of the demos' spread (seed 28).
    # And an end section widened to hold a lead sample held it at ratio 1 to
    # round-off, so the demos' blend factors squeezed it in or not (seed 24).
    demos, section = draw(seed, (2, 7), (40, 400), (0.005, 0.05, 0.2))
    rng = np.random.default_rng(5000 + seed)
    model, copy, image, scale = similar_pair(demos, section, rng)
    firsts = model.trimmed_demos[:, 0]
    starts = np.concatenate(
        (
            rng.dirichlet(np.full(model.n_demos, 0.5), size=6) @ firsts,
            tlgc.sample_starts(model, 6, rng),
        )
    )
    for correspondence in tlgc.CORRESPONDENCES:
        for strategy in ("fixed", "convergent"):
            want = image(
                np.asarray(
                    tlgc.reproduce(
                        model, starts, strategy=strategy, correspondence=correspondence
                    )
                )
            )
            got = tlgc.reproduce(
                copy, image(starts), strategy=strategy, correspondence=correspondence
            )
            np.testing.assert_allclose(
                got,
                want,
                rtol=0,
                atol=1e-9 * scale,
                err_msg=f"{section}, {correspondence}, {strategy}",
            )


@pytest.mark.parametrize("seed", range(20))
def test_a_similar_copy_avoids_the_similar_obstacle_the_same_way(seed: int) -> None:
    # Both methods commute with a similarity of the skill and its obstacle.
    # Method II pinned the samples within three mean steps of the ends: on an
    # evenly sampled skill the last bits of the arc length pinned one more or
    # not, and a moved copy bent another way (seed 28: by 0.7 % of the spread).
    demos, section = draw(seed, (3, 7), (60, 300), (0.02, 0.05, 0.1), vary=False)
    rng = np.random.default_rng(7000 + seed)
    model, copy, image, scale = similar_pair(demos, section, rng)
    mid = model.n_points // 2
    radius = 0.3 * float(model.sections.radius_at(np.array([mid]), np.zeros(1))[0])
    centre = model.directrix[mid] + 0.3 * radius * model.frames[mid, :, 1]
    ball = tlgc.Sphere(centre, radius)
    moved = tlgc.Sphere(image(centre[None])[0], scale * radius)
    starts = rng.dirichlet(np.ones(model.n_demos), size=4) @ model.trimmed_demos[:, 0]
    for correspondence in tlgc.CORRESPONDENCES:
        for avoidance in AVOIDANCE:
            paths: list[np.ndarray | None] = []
            for skill, obstacle, where, clearance in (
                (model, ball, starts, 0.002),
                (copy, moved, image(starts), 0.002 * scale),
            ):
                try:
                    paths.append(
                        np.asarray(
                            tlgc.reproduce(
                                skill,
                                where,
                                obstacles=[obstacle],
                                avoidance=avoidance,
                                correspondence=correspondence,
                                clearance=clearance,
                            )
                        )
                    )
                except tlgc.NoFeasibleReproduction:
                    paths.append(None)
            what = f"{section}, {correspondence}, {avoidance}"
            if paths[0] is None or paths[1] is None:
                # Refused for one, refused for the other.
                assert paths[0] is None, what
                assert paths[1] is None, what
                continue
            np.testing.assert_allclose(
                paths[1], image(paths[0]), rtol=0, atol=1e-9 * scale, err_msg=what
            )


@pytest.mark.parametrize("kind", ["pour", "pick"])
@pytest.mark.parametrize("seed", range(5))
def test_a_turned_copy_of_pose_demonstrations_learns_the_turned_skill(
    kind: str, seed: int
) -> None:
    # Poses too: positions moved, turned and scaled, orientations turned
    # (pick, seed 4: the demos' squeeze once tipped, 0.7 % of the spread).
    positions, orientations = tlgc.data.synthetic_poses(kind, rng=seed)  # type: ignore[arg-type]
    rng = np.random.default_rng(100 + seed)
    turn = Rotation.random(random_state=seed)
    scale, shift = float(rng.choice([0.5, 1.0, 2.0])), rng.normal(0.0, 1.0, 3)

    def image(x: np.ndarray) -> np.ndarray:
        return np.asarray(scale * np.asarray(x) @ turn.as_matrix().T + shift)

    def turned(q: np.ndarray) -> np.ndarray:
        return np.asarray((turn * Rotation.from_quat(q)).as_quat())

    for section in ("circle", "ellipse", "spline"):
        model = tlgc.encode(positions, orientations=orientations, cross_section=section)  # type: ignore[arg-type]
        copy = tlgc.encode(
            [image(p) for p in positions],
            orientations=[turned(q) for q in orientations],
            cross_section=section,  # type: ignore[arg-type]
        )
        for strategy in ("fixed", "convergent"):
            want = tlgc.reproduce(
                model,
                positions[1][0],
                start_orientation=orientations[1][0],
                strategy=strategy,  # type: ignore[arg-type]
            )
            got = tlgc.reproduce(
                copy,
                image(positions[1][0][None])[0],
                start_orientation=turned(orientations[1][0]),
                strategy=strategy,  # type: ignore[arg-type]
            )
            assert isinstance(want, tlgc.Poses)
            assert isinstance(got, tlgc.Poses)
            what = f"{section}, {strategy}"
            np.testing.assert_allclose(
                got.positions, image(want.positions), rtol=0, atol=1e-9, err_msg=what
            )
            dots = np.einsum("ij,ij->i", got.orientations, turned(want.orientations))
            np.testing.assert_allclose(np.abs(dots), 1.0, atol=1e-12, err_msg=what)


@pytest.mark.parametrize("seed", range(20))
def test_generalizing_a_similar_copy_gives_the_similar_skill(seed: int) -> None:
    # Four landmarks, three of them moved: the map bends the skill (LTE and
    # TPS), and a moved, turned and scaled copy of the skill and its landmarks
    # bends the same way.
    demos, section = draw(seed, (2, 7), (40, 400), (0.005, 0.05, 0.2))
    rng = np.random.default_rng(9500 + seed)
    model, copy, image, scale = similar_pair(demos, section, rng)
    k = model.n_points
    source = model.directrix[[0, k // 3, 2 * k // 3, k - 1]]
    spread = float(np.ptp(model.trimmed_demos[:, 0], axis=0).max())
    target = (
        source
        + rng.normal(0.0, 0.2 * spread, source.shape)
        * np.array([0.0, 1.0, 1.0, 1.0])[:, None]
    )
    start = model.trimmed_demos[:, 0].mean(axis=0)
    for method in ("lte", "tps"):
        try:
            moved = tlgc.generalize(model, source, target, method=method)  # type: ignore[arg-type]
        except tlgc.InvalidInput:
            # A TPS map that folds the cylinder is refused; so is its copy.
            with pytest.raises(tlgc.InvalidInput, match="folds"):
                tlgc.generalize(copy, image(source), image(target), method=method)  # type: ignore[arg-type]
            continue
        moved_copy = tlgc.generalize(copy, image(source), image(target), method=method)  # type: ignore[arg-type]
        for correspondence in tlgc.CORRESPONDENCES:
            want = image(
                np.asarray(tlgc.reproduce(moved, start, correspondence=correspondence))
            )
            got = tlgc.reproduce(
                moved_copy, image(start[None])[0], correspondence=correspondence
            )
            np.testing.assert_allclose(
                got,
                want,
                rtol=0,
                atol=1e-8 * scale * spread,
                err_msg=f"{section}, {method}, {correspondence}",
            )
