"""Conversions between messages (:mod:`schemas`) and tlgc's arrays and models.

The only place where both meet: :mod:`schemas` never imports tlgc. Orientations
are unit quaternions, scalar-last ``(x, y, z, w)``, on both sides.
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Sequence
from typing import Any, Final

import msgpack

import tlgc
from schemas.base import Array
from schemas.refinement import CorrectionPair
from schemas.skills import CylinderGeometry, EncodeOptions, LearnRequest

ORIENTATION_MEMBER: Final = "orientation/mean.npy"


def encode_kwargs(options: EncodeOptions) -> dict[str, Any]:
    """Return the keyword arguments of ``tlgc.encode`` for ``options``.

    Options left at None are left out, so that tlgc's own defaults apply.
    """
    return {k: v for k, v in options.model_dump().items() if v is not None}


def encode(req: LearnRequest) -> tlgc.GeneralizedCylinder:
    """Run ``tlgc.encode`` on the demonstrations (and orientations) of a request.

    Raises
    ------
    tlgc.TLGCError
        If tlgc refuses the demonstrations, their orientations or the options.
    """
    return tlgc.encode(
        req.demo_arrays(),
        orientations=req.orientation_arrays(),
        times=req.time_arrays(),
        **encode_kwargs(req.options),
    )


def geometry(model: tlgc.GeneralizedCylinder) -> CylinderGeometry:
    """Return the directrix, frames and arc length of a model as arrays.

    A model with orientations also gives its mean orientation at each point,
    in the world (``world_R_frame`` times the section-frame mean).
    """
    orientations = None
    if model.orientations is not None:
        from scipy.spatial.transform import Rotation

        world = Rotation.from_matrix(model.frames) * Rotation.from_quat(
            model.orientations.mean
        )
        orientations = Array.from_numpy(world.as_quat())
    return CylinderGeometry(
        directrix=Array.from_numpy(model.directrix),
        frames=Array.from_numpy(model.frames),
        arc_length=Array.from_numpy(model.arc_length),
        orientations=orientations,
    )


def has_orientation(model: bytes) -> bool:
    """Tell whether a model in tlgc's format holds orientations, without loading it.

    The format (:mod:`tlgc.io`) is a zip of ``.npy`` members; a skill learnt with
    orientations has the ``orientation/`` ones.
    """
    with zipfile.ZipFile(io.BytesIO(model)) as archive:
        return ORIENTATION_MEMBER in archive.namelist()


def corrections_to_bytes(pairs: Sequence[CorrectionPair]) -> bytes:
    """Encode correction pairs for the store (msgpack of their messages)."""
    if not pairs:
        return b""
    packed: bytes = msgpack.packb([p.model_dump() for p in pairs], use_bin_type=True)
    return packed


def corrections_from_bytes(data: bytes) -> list[CorrectionPair]:
    """Decode what :func:`corrections_to_bytes` stored."""
    if not data:
        return []
    return [
        CorrectionPair.model_validate(obj) for obj in msgpack.unpackb(data, raw=False)
    ]


def correction(pair: CorrectionPair) -> tlgc.Correction:
    """Return the tlgc constraint of a correction pair.

    A pair with orientations gives a correction that also imposes the taught
    orientations where the teacher turned the tool (``Correction.turned``).

    Raises
    ------
    tlgc.InvalidInput
        If tlgc refuses the pair.
    """

    def turns(field: Array | None) -> Any:
        return None if field is None else field.to_numpy()

    return tlgc.Correction.from_pair(
        pair.original.to_numpy(),
        pair.corrected.to_numpy(),
        threshold=pair.threshold,
        label=pair.label,
        original_orientations=turns(pair.original_orientations),
        corrected_orientations=turns(pair.corrected_orientations),
        angle_threshold=pair.angle_threshold,
    )
