"""Refinement messages: correction pairs that carry the tool's orientation."""

from __future__ import annotations

import json

import msgpack
import numpy as np
import pytest
from pydantic import ValidationError
from scipy.spatial.transform import Rotation

import schemas
from schemas import export
from schemas.base import Array, WireError, from_json, from_wire, to_json, to_wire
from schemas.refinement import CorrectionPair, Refinement

ORIGINAL = np.linspace((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 10)
CORRECTED = np.linspace((0.0, 0.0, 0.0), (1.0, 0.1, 0.0), 7)
BEFORE = Rotation.from_rotvec(np.outer(np.linspace(0, 1, 10), (0, 0.5, 0))).as_quat()
AFTER = Rotation.from_rotvec(np.outer(np.linspace(0, 1, 7), (0, 0.9, 0))).as_quat()


def pair(
    before: np.ndarray | None = BEFORE, after: np.ndarray | None = AFTER
) -> CorrectionPair:
    return CorrectionPair(
        original=Array.from_numpy(ORIGINAL),
        corrected=Array.from_numpy(CORRECTED),
        original_orientations=None if before is None else Array.from_numpy(before),
        corrected_orientations=None if after is None else Array.from_numpy(after),
        angle_threshold=0.01,
    )


def test_the_refinement_messages_have_their_own_home() -> None:
    assert schemas.CorrectionPair is CorrectionPair
    assert schemas.Refinement is Refinement
    assert schemas._MODULE_OF["CorrectedDemo"] == "schemas.refinement"


def test_a_pair_carries_both_orientations_over_the_wire() -> None:
    msg = Refinement(name="pour", base_revision=2, correction=pair())
    for back in (
        from_wire(Refinement, to_wire(msg)),
        from_json(Refinement, to_json(msg)),
    ):
        got = back.correction
        assert isinstance(got, CorrectionPair)
        assert got.has_orientation
        assert got.original_orientations is not None
        assert got.corrected_orientations is not None
        np.testing.assert_array_equal(got.original_orientations.to_numpy(), BEFORE)
        np.testing.assert_array_equal(got.corrected_orientations.to_numpy(), AFTER)
        assert got.angle_threshold == 0.01


def test_a_position_only_pair_has_no_orientations() -> None:
    msg = Refinement(name="reach", correction=pair(None, None))
    back = from_wire(Refinement, to_wire(msg)).correction
    assert isinstance(back, CorrectionPair)
    assert not back.has_orientation
    assert back.corrected_orientations is None
    # A pair stored before the fields existed still decodes.
    plain = CorrectionPair(
        original=Array.from_numpy(ORIGINAL), corrected=Array.from_numpy(CORRECTED)
    )
    old = msgpack.unpackb(to_wire(Refinement(name="reach", correction=plain)))
    for field in ("original_orientations", "corrected_orientations", "angle_threshold"):
        old["correction"].pop(field, None)
    assert from_wire(Refinement, msgpack.packb(old)).correction == plain


def test_orientations_go_together() -> None:
    with pytest.raises(
        ValidationError, match="original_orientations needs corrected_orientations"
    ):
        pair(BEFORE, None)
    with pytest.raises(
        ValidationError, match="corrected_orientations needs original_orientations"
    ):
        pair(None, AFTER)


def test_each_orientation_array_has_its_paths_sample_count() -> None:
    with pytest.raises(
        ValidationError, match="original_orientations has 7 quaternions, original 10"
    ):
        pair(AFTER, AFTER)
    with pytest.raises(
        ValidationError,
        match="corrected_orientations has 10 quaternions, corrected 7",
    ):
        pair(BEFORE, BEFORE)


def test_bad_quaternions_are_refused_naming_the_field() -> None:
    wire = msgpack.unpackb(to_wire(Refinement(name="pour", correction=pair())))
    wire["correction"]["corrected_orientations"] = wire["correction"]["corrected"]
    with pytest.raises(WireError, match=r"corrected_orientations: .*shape \(n, 4\)"):
        from_wire(Refinement, msgpack.packb(wire))
    with pytest.raises(ValidationError, match=r"quaternion 0 .*norm 1, got 1\.1"):
        pair(BEFORE, AFTER * 1.1)
    nan = BEFORE.copy()
    nan[3, 1] = np.nan
    wire = msgpack.unpackb(to_wire(Refinement(name="pour", correction=pair())))
    wire["correction"]["original_orientations"]["data"] = nan.tobytes()
    with pytest.raises(WireError, match=r"original_orientations: .*NaN"):
        from_wire(Refinement, msgpack.packb(wire))
    with pytest.raises(ValidationError, match="angle_threshold"):
        CorrectionPair.model_validate({**pair().model_dump(), "angle_threshold": -1.0})


def test_the_exported_schema_describes_the_orientations() -> None:
    doc = json.loads((export.JSON_DIR / "tlgc.Refinement.v1.json").read_text())
    props = doc["$defs"]["CorrectionPair"]["properties"]
    assert {"original_orientations", "corrected_orientations", "angle_threshold"} <= (
        set(props)
    )
    assert export.check() == []
