"""The reproduction service generalizes a skill once per landmarks and settings."""

from __future__ import annotations

import numpy as np
import pytest

import tlgc
from schemas.reproduction import Generalization, ReproduceRequest
from services.reproduction.generalized import GeneralizedModels
from services.reproduction.planner import Planner, Scene
from sim_robot import workspace


def reach() -> tlgc.GeneralizedCylinder:
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=4, n_points=200, rng=np.random.default_rng(3)
    )
    placed, _ = workspace.place_demos(np.stack(demos), "common")
    return tlgc.encode(list(placed), cross_section="circle")


def landmarks(
    model: tlgc.GeneralizedCylinder, shift: float = 0.05
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """(source, target): the box at the skill's end moved sideways by ``shift``."""
    a, b = model.directrix[0], model.directrix[-1]
    moved = b + np.array([0.0, shift, 0.0])
    return {"object": a, "box": b}, {"object": a, "box": moved}


SETTINGS = {"min_shift": 1e-3, "method": "lte", "regularization": 0.0}


def test_the_same_landmarks_get_the_same_generalized_model() -> None:
    model = reach()
    source, target = landmarks(model)
    kept = GeneralizedModels()
    first, moved = kept.get(model, source, target, **SETTINGS)  # type: ignore[arg-type]
    # Equal values in new arrays (as each perception message brings them).
    again, moved_again = kept.get(
        model,
        {k: v.copy() for k, v in source.items()},
        {k: v.copy() for k, v in target.items()},
        **SETTINGS,  # type: ignore[arg-type]
    )
    assert again is first
    assert moved == moved_again == ["box"]
    assert (kept.hits, kept.misses) == (1, 1)
    fresh, _ = tlgc.generalize_to_landmarks(model, source, target, **SETTINGS)  # type: ignore[arg-type]
    np.testing.assert_array_equal(first.directrix, fresh.directrix)
    np.testing.assert_array_equal(first.trimmed_demos, fresh.trimmed_demos)


def test_moved_landmarks_other_settings_or_another_model_generalize_again() -> None:
    model = reach()
    source, target = landmarks(model)
    kept = GeneralizedModels()
    first, _ = kept.get(model, source, target, **SETTINGS)  # type: ignore[arg-type]
    nudged = {k: v + 1e-9 for k, v in target.items()}
    assert kept.get(model, source, nudged, **SETTINGS)[0] is not first  # type: ignore[arg-type]
    tps = {**SETTINGS, "method": "tps"}
    assert kept.get(model, source, target, **tps)[0] is not first  # type: ignore[arg-type]
    other = reach()  # equal content, another decoded model
    assert kept.get(other, source, target, **SETTINGS)[0] is not first  # type: ignore[arg-type]
    assert (kept.hits, kept.misses) == (0, 4)


def test_the_oldest_generalization_is_dropped_past_the_size() -> None:
    model = reach()
    source, _ = landmarks(model)
    kept = GeneralizedModels(size=2)
    targets = [landmarks(model, shift)[1] for shift in (0.02, 0.04, 0.06)]
    models = [kept.get(model, source, t, **SETTINGS)[0] for t in targets]  # type: ignore[arg-type]
    # The last two are kept; the first was dropped and is generalized again.
    assert kept.get(model, source, targets[2], **SETTINGS)[0] is models[2]  # type: ignore[arg-type]
    assert kept.get(model, source, targets[1], **SETTINGS)[0] is models[1]  # type: ignore[arg-type]
    assert kept.get(model, source, targets[0], **SETTINGS)[0] is not models[0]  # type: ignore[arg-type]
    assert (kept.hits, kept.misses) == (2, 4)
    with pytest.raises(ValueError, match="size must be at least 1, got 0"):
        GeneralizedModels(size=0)


def test_bad_landmarks_raise_every_time_and_nothing_is_kept() -> None:
    model = reach()
    source, target = landmarks(model)
    target["box"] = np.array([np.nan, 0.0, 0.0])
    kept = GeneralizedModels()
    for _ in range(2):
        with pytest.raises(tlgc.InvalidInput):
            kept.get(model, source, target, **SETTINGS)  # type: ignore[arg-type]
    assert (kept.hits, kept.misses) == (0, 0)


def test_the_planner_reuses_the_generalization_and_plans_the_same() -> None:
    model = reach()
    source, target = landmarks(model)
    scene = Scene(landmarks=target, reference=source)
    req = ReproduceRequest(skill="r", robot="sawyer", generalize=Generalization())
    q = np.array(workspace.READY["sawyer"])
    planner = Planner(robots=("sawyer",))
    plans = [planner.plan(model, req, q, scene=scene) for _ in range(2)]
    assert (planner.generalized.hits, planner.generalized.misses) == (1, 1)
    alone = Planner(robots=("sawyer",)).plan(model, req, q, scene=scene)
    for plan in plans:
        assert plan.moved_landmarks == ["box"]
        np.testing.assert_array_equal(plan.path, alone.path)
        np.testing.assert_array_equal(
            plan.trajectory.positions, alone.trajectory.positions
        )
