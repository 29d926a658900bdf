"""A skill generalized by a similarity shares its original's blend factors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import tlgc
from tlgc import _similar
from tlgc.blend_factors import factors
from tlgc.cross_sections import SECTION_TYPES
from tlgc.similarity import similarity_from_landmarks


def _fresh(model: tlgc.GeneralizedCylinder) -> tlgc.GeneralizedCylinder:
    """The same model with empty caches: it fits its own factors."""
    return tlgc.model_from_bytes(tlgc.model_to_bytes(model))


def _turn(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _moves(model: tlgc.GeneralizedCylinder) -> list[tuple[np.ndarray, np.ndarray]]:
    """Landmark moves that map the skill by a similarity."""
    ends = model.directrix[[0, -1]]
    three = model.directrix[[0, model.n_points // 2, -1]]
    return [
        # The start stays, the end moves: rotation and scale about the start.
        (ends, ends + np.array([[0.0, 0.0, 0.0], [0.03, -0.05, 0.02]])),
        # Three landmarks moved rigidly.
        (three, three @ _turn(0.4).T + [0.2, -0.1, 0.05]),
    ]


@pytest.mark.parametrize("method", ["lte", "tps"])
def test_a_similar_copy_reproduces_the_image_of_the_originals_paths(
    reach_model: tlgc.GeneralizedCylinder, method: tlgc.Method
) -> None:
    # Shared factors make generalizing by a similarity commute with
    # reproducing, to round-off, whatever a fresh fit on the copy would tip
    # (an end section widened to hold a lead sample once held it at ratio 1
    # to round-off, and the squeeze took it in or not).
    model = reach_model
    firsts = model.trimmed_demos[:, 0]
    rng = np.random.default_rng(3)
    starts = rng.dirichlet(np.ones(len(firsts)), size=20) @ firsts
    for source, target in _moves(model):
        moved = tlgc.generalize(model, source, target, method=method)
        assert _similar.original(moved) is model
        assert factors(moved) is factors(model)
        sim = similarity_from_landmarks(model.directrix, moved.directrix)
        for strategy in ("fixed", "convergent"):
            want = sim.apply(tlgc.reproduce(model, starts, strategy=strategy))
            got = tlgc.reproduce(moved, sim.apply(starts), strategy=strategy)
            np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-12)


def test_reproductions_from_a_similar_copy_stay_inside_it(
    reach_model: tlgc.GeneralizedCylinder,
) -> None:
    for source, target in _moves(reach_model):
        moved = tlgc.generalize(reach_model, source, target, method="tps")
        firsts = moved.trimmed_demos[:, 0]
        rng = np.random.default_rng(4)
        starts = np.concatenate(
            (
                rng.dirichlet(np.ones(len(firsts)), size=30) @ firsts,
                tlgc.sample_starts(moved, 30, rng),
            )
        )
        for strategy in ("fixed", "convergent", "divergent"):
            paths = tlgc.reproduce(moved, starts, strategy=strategy)
            assert tlgc.contains(moved, paths.reshape(-1, 3)).all()
            np.testing.assert_allclose(paths[:, 0], starts, rtol=0.0, atol=1e-12)


def test_a_map_that_bends_the_skill_fits_its_own(
    reach_model: tlgc.GeneralizedCylinder,
) -> None:
    three = reach_model.directrix[[0, reach_model.n_points // 2, -1]]
    bent = three + np.array([[0.0, 0.0, 0.0], [0.0, 0.03, 0.0], [0.0, 0.0, 0.0]])
    for method in ("lte", "tps"):
        moved = tlgc.generalize(reach_model, three, bent, method=method)
        assert _similar.original(moved) is None
        assert factors(moved) is not factors(reach_model)


def test_a_chain_of_similar_copies_shares_the_first_fit(
    reach_model: tlgc.GeneralizedCylinder,
) -> None:
    (source, target), (rigid_from, rigid_to) = _moves(reach_model)
    once = tlgc.generalize(reach_model, source, target)
    twice = tlgc.generalize(once, rigid_from, rigid_to, method="tps")
    assert _similar.original(twice) is reach_model
    assert factors(twice) is factors(reach_model)


def test_each_array_must_be_the_image(
    reach_model: tlgc.GeneralizedCylinder,
) -> None:
    model = reach_model
    source, target = _moves(model)[0]
    moved = tlgc.generalize(model, source, target)
    arrays = moved.sections.to_arrays()
    key = next(k for k in arrays if k in _similar.LENGTHS)
    wider = dict(arrays, **{key: arrays[key] * 1.01})
    off = {
        "directrix": dataclasses.replace(moved, directrix=moved.directrix + 1e-6),
        "demos": dataclasses.replace(moved, demos=moved.demos * (1.0 + 1e-6)),
        "frames": dataclasses.replace(moved, frames=moved.frames @ _turn(1e-6).T),
        "sections": dataclasses.replace(
            moved, sections=SECTION_TYPES[model.sections.kind](**wider)
        ),
    }
    for name, copy in off.items():
        _similar.note_source(model, copy)
        assert _similar.original(copy) is None, name
    same = dataclasses.replace(moved)
    _similar.note_source(model, same)
    assert _similar.original(same) is model


@pytest.mark.parametrize("kind", ["circle", "ellipse", "spline"])
def test_lengths_are_the_arrays_a_scale_scales(
    reach_demos: list[np.ndarray], kind: tlgc.CrossSection
) -> None:
    sections = tlgc.encode(reach_demos, cross_section=kind).sections
    factor = np.full(sections.n_sections, 1.7)
    before, after = sections.to_arrays(), sections.scaled(factor).to_arrays()
    assert before.keys() == after.keys()
    assert before.keys() <= _similar.LENGTHS | _similar.TURNS.keys() | _similar.KEPT
    for key, value in before.items():
        want = 1.7 * value if key in _similar.LENGTHS else value
        np.testing.assert_allclose(after[key], want, rtol=1e-15, err_msg=key)
    assert _similar.LENGTHS & before.keys()
