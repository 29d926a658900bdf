"""Correction pairs of skills with orientation: from the wire into the store.

Quaternions are unit, scalar-last ``(x, y, z, w)``; a pair carries the played
back orientations and the taught ones exactly when its skill has orientation.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import tlgc
from schemas import (
    Array,
    CorrectionPair,
    LearnRequest,
    ModelRequest,
    Refinement,
    from_wire,
    to_wire,
)
from services.common import convert as _convert
from services.common.transport import error_reply
from services.learner.handler import Learner, learner_errors
from services.learner.store import SqliteModelStore

TURN = Rotation.from_rotvec((0.0, 0.0, 0.4))  # what the teacher's hand turned
BUMP = slice(20, 40)  # the samples the teacher moved and turned


@pytest.fixture(scope="module")
def poses() -> tuple[list[np.ndarray], list[np.ndarray]]:
    return tlgc.data.synthetic_poses(
        "pour", n_demos=4, n_points=60, rng=np.random.default_rng(11)
    )


@pytest.fixture
def learner(
    tmp_path: Path, poses: tuple[list[np.ndarray], list[np.ndarray]]
) -> Iterator[Learner]:
    with SqliteModelStore(tmp_path / "skills.sqlite3") as store:
        learner = Learner(store)
        positions, orientations = poses
        learner.learn(
            LearnRequest.from_arrays("pour", positions, orientations=orientations)
        )
        learner.learn(LearnRequest.from_arrays("reach", positions))
        yield learner


def played_back(learner: Learner) -> tlgc.Poses:
    """A reproduction of the pour from its directrix's start (poses)."""
    model = tlgc.model_from_bytes(learner.get_model(ModelRequest(name="pour")).model)
    reproduced = tlgc.reproduce(model, model.directrix[0])
    assert isinstance(reproduced, tlgc.Poses)
    return reproduced


def corrected(reproduced: tlgc.Poses) -> tuple[np.ndarray, np.ndarray]:
    """The pair's corrected side: moved up and turned about z over ``BUMP``."""
    points = reproduced.positions.copy()
    points[BUMP, 2] += 0.03
    turns = Rotation.from_quat(reproduced.orientations)
    taught = turns.as_quat()
    taught[BUMP] = (TURN * turns[BUMP]).as_quat()
    return points, taught


def posed_pair(reproduced: tlgc.Poses, **fields: object) -> CorrectionPair:
    points, taught = corrected(reproduced)
    return CorrectionPair(
        original=Array.from_numpy(reproduced.positions),
        corrected=Array.from_numpy(points),
        original_orientations=Array.from_numpy(reproduced.orientations),
        corrected_orientations=Array.from_numpy(taught),
        **fields,  # type: ignore[arg-type]
    )


def test_a_posed_pair_is_kept_with_its_orientations(learner: Learner) -> None:
    reproduced = played_back(learner)
    pair = posed_pair(reproduced, angle_threshold=0.05)
    wire = to_wire(Refinement(name="pour", base_revision=1, correction=pair))
    reply = learner.refine(from_wire(Refinement, wire))
    assert (reply.info.revision, reply.info.n_corrections) == (2, 1)
    assert reply.info.has_orientation
    # The store gives the pair back as it came, orientations and all.
    (kept,) = learner.get_model(ModelRequest(name="pour")).corrections
    assert kept == pair
    fix = _convert.correction(kept)
    assert fix.orientations is not None
    assert fix.turned is not None
    # Turned where the teacher turned the tool (0.4 rad > 0.05 rad), nowhere else.
    expected = np.zeros(reproduced.positions.shape[0], dtype=bool)
    expected[BUMP] = True
    np.testing.assert_array_equal(fix.turned, expected)
    _, taught = corrected(reproduced)
    np.testing.assert_allclose(fix.orientations, taught, atol=1e-15)  # renormalised
    # tlgc's own array form keeps them too.
    back = tlgc.Correction.from_arrays(fix.to_arrays())
    assert back.orientations is not None
    np.testing.assert_array_equal(back.orientations, fix.orientations)
    np.testing.assert_array_equal(back.turned, fix.turned)


def test_the_kept_pair_turns_the_next_reproduction_where_the_teacher_did(
    learner: Learner,
) -> None:
    reproduced = played_back(learner)
    learner.refine(Refinement(name="pour", correction=posed_pair(reproduced)))
    stored = learner.get_model(ModelRequest(name="pour"))
    model = tlgc.model_from_bytes(stored.model)
    fixes = [_convert.correction(p) for p in stored.corrections]
    again = tlgc.reproduce(model, model.directrix[0], corrections=fixes)
    assert isinstance(again, tlgc.Poses)
    _, taught = corrected(reproduced)
    angle = (
        Rotation.from_quat(again.orientations).inv() * Rotation.from_quat(taught)
    ).magnitude()
    assert angle.max() < 1e-9  # taught where turned, unchanged (= taught) elsewhere
    before = (
        Rotation.from_quat(reproduced.orientations[BUMP]).inv()
        * Rotation.from_quat(again.orientations[BUMP])
    ).magnitude()
    np.testing.assert_allclose(before, TURN.magnitude(), atol=1e-9)


@pytest.mark.parametrize(
    ("skill", "named"),
    [
        ("pour", "are missing, but the skill was learnt with orientations"),
        ("reach", "were given, but the skill was learnt without orientations"),
    ],
)
def test_a_pair_whose_orientations_do_not_fit_its_skill_is_refused_by_name(
    learner: Learner, skill: str, named: str
) -> None:
    reproduced = played_back(learner)
    pair = posed_pair(reproduced)
    if skill == "pour":
        pair = pair.model_copy(
            update={"original_orientations": None, "corrected_orientations": None}
        )
    with pytest.raises(tlgc.InvalidInput) as info:
        learner.refine(Refinement(name=skill, correction=pair))
    err = error_reply(info.value, "tlgc.Refinement/v1", learner_errors)
    assert err.code == "invalid_input"
    assert "correction.original_orientations" in err.message
    assert named in err.message
    # Nothing was stored, and the learner goes on serving.
    assert learner.get_model(ModelRequest(name=skill)).info.revision == 1
    ok = posed_pair(reproduced)
    assert learner.refine(Refinement(name="pour", correction=ok)).info.revision == 2


def test_a_position_pair_of_a_position_skill_is_unchanged(learner: Learner) -> None:
    reproduced = played_back(learner)
    points, _ = corrected(reproduced)
    pair = CorrectionPair(
        original=Array.from_numpy(reproduced.positions),
        corrected=Array.from_numpy(points),
    )
    reply = learner.refine(Refinement(name="reach", correction=pair))
    assert reply.info.n_corrections == 1
    (kept,) = learner.get_model(ModelRequest(name="reach")).corrections
    fix = _convert.correction(kept)
    assert fix.orientations is None
    assert fix.turned is None
