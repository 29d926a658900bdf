"""Messages that refine a skill: a corrected demonstration or a correction pair.

A driver that executes a reproduction with a :class:`RefineTarget` sends what
the robot did as a :class:`CorrectionPair` to the learner.

A refinement makes a new revision of a skill (paper §6): a corrected
demonstration re-encodes it, an original/corrected pair is kept beside the
unchanged model as a constraint on its reproductions. Points are rows in [m],
world frame. Orientations are unit quaternions, scalar-last ``(x, y, z, w)`` as
ROS, Foxglove and scipy, one row per point
(:data:`schemas.orientation.Quaternions`); a skill learnt with orientations
needs them in its corrections, one without refuses them.
"""

from __future__ import annotations

from typing import Annotated, Literal, TypeAlias

from pydantic import Field, model_validator

from schemas.base import Message, Model, Points
from schemas.fields import RequestId, Revision, SkillName, Times
from schemas.orientation import Quaternions

__all__ = [
    "MAX_CORRECTIONS",
    "CorrectedDemo",
    "Correction",
    "CorrectionPair",
    "RefineTarget",
    "Refinement",
]

# Correction pairs a skill keeps. Their cost grows with their cube (applying
# them tries every set of up to three: 92 sets for 8 pairs, 1350 for 20).
MAX_CORRECTIONS = 8


class CorrectionPair(Model):
    """A reproduction and its correction by the user (paper §6).

    ``tlgc.Correction.from_pair(original, corrected, threshold=threshold,
    label=label, original_orientations=..., corrected_orientations=...,
    angle_threshold=angle_threshold)`` rebuilds the constraint; a ``corrected``
    of another length is resampled to the length of ``original`` (its
    orientations on the sphere, with it).

    Attributes
    ----------
    original : Array, float (K, 3), [m]
        The reproduction that was played back.
    corrected : Array, float (K', 3), [m]
        What the user made of it.
    original_orientations : Array, float (K, 4), optional
        The tool's orientation (``world_R_tool``) at each point of
        ``original``, unit quaternions scalar-last ``(x, y, z, w)``: required
        by a skill with orientation, refused by one without; with
        ``corrected_orientations`` or not at all.
    corrected_orientations : Array, float (K', 4), optional
        The orientation the user held at each point of ``corrected``, as
        ``original_orientations``. Where it is turned from the original by
        more than ``angle_threshold``, later reproductions take it.
    threshold : float, optional
        Correction vectors at or below this length constrain nothing, [m];
        default tlgc's (1 % of the largest).
    angle_threshold : float, optional
        Turns at or below this angle leave the orientation free, [rad];
        default tlgc's (1 % of the largest).
    label : str
    """

    kind: Literal["pair"] = "pair"
    original: Points
    corrected: Points
    original_orientations: Quaternions | None = None
    corrected_orientations: Quaternions | None = None
    threshold: Annotated[float, Field(ge=0)] | None = None
    angle_threshold: Annotated[float, Field(ge=0)] | None = None
    label: Annotated[str, Field(max_length=256)] = ""

    @model_validator(mode="after")
    def _check_orientations(self) -> CorrectionPair:
        before, after = self.original_orientations, self.corrected_orientations
        if (before is None) != (after is None):
            given, missing = (
                ("original_orientations", "corrected_orientations")
                if after is None
                else ("corrected_orientations", "original_orientations")
            )
            raise ValueError(f"{given} needs {missing}: pass both or neither")
        for field, turns, points in (
            ("original_orientations", before, self.original),
            ("corrected_orientations", after, self.corrected),
        ):
            if turns is not None and turns.shape[0] != points.shape[0]:
                path = field.split("_")[0]
                raise ValueError(
                    f"{field} has {turns.shape[0]} quaternions, {path} "
                    f"{points.shape[0]} points"
                )
        return self

    @property
    def has_orientation(self) -> bool:
        """The pair carries orientations (a correction of a posed skill)."""
        return self.original_orientations is not None


class RefineTarget(Model):
    """Send what the robot did, as a correction of this reproduction, to the learner.

    Attributes
    ----------
    skill : str
    base_revision : int, optional
        The revision that was reproduced; the learner refuses the correction if
        the skill has moved on.
    original : Array, float (K, 3), [m]
        The reproduction that was played back.
    original_orientations : Array, float (K, 4), optional
        Its orientations (a skill with orientation), unit quaternions
        ``(x, y, z, w)``; the result then carries the corrected ones.
    path_times : Array, float (K,), [s]
        When the trajectory passes each point of ``original``; the corrected
        path is the end effector at these times.
    threshold : float, optional
        Passed on to the correction pair (:attr:`CorrectionPair.threshold`), [m].
    angle_threshold : float, optional
        Passed on to the correction pair
        (:attr:`CorrectionPair.angle_threshold`), [rad].
    label : str
    """

    skill: SkillName
    base_revision: Annotated[int, Field(ge=1)] | None = None
    original: Points
    original_orientations: Quaternions | None = None
    path_times: Times
    threshold: Annotated[float, Field(ge=0)] | None = None
    angle_threshold: Annotated[float, Field(ge=0)] | None = None
    label: Annotated[str, Field(max_length=256)] = ""

    @model_validator(mode="after")
    def _check_lengths(self) -> RefineTarget:
        turns = self.original_orientations
        if turns is not None and turns.shape[0] != self.original.shape[0]:
            raise ValueError(
                f"original has {self.original.shape[0]} points but "
                f"original_orientations {turns.shape[0]} quaternions"
            )
        if self.original.shape[0] != self.path_times.shape[0]:
            raise ValueError(
                f"original has {self.original.shape[0]} points but path_times "
                f"{self.path_times.shape[0]} times"
            )
        if self.original.shape[0] < 2:
            raise ValueError("original needs at least 2 points")
        return self


class CorrectedDemo(Model):
    """A corrected demonstration: appended, or replacing demo ``replace_index``.

    Attributes
    ----------
    demo : Array, float (n, 3), [m]
    orientation : Array, float (n, 4), optional
        The tool's orientation at each point of ``demo`` (``world_R_tool``, unit
        quaternions scalar-last ``(x, y, z, w)``): required by a skill with
        orientation, refused by one without.
    replace_index : int, optional
        Index of the demonstration it replaces; None appends it.
    """

    kind: Literal["demo"] = "demo"
    demo: Points
    orientation: Quaternions | None = None
    replace_index: Annotated[int, Field(ge=0)] | None = None

    @model_validator(mode="after")
    def _check_orientation(self) -> CorrectedDemo:
        n = self.demo.shape[0]
        if self.orientation is not None and self.orientation.shape[0] != n:
            raise ValueError(
                f"orientation has {self.orientation.shape[0]} quaternions, demo {n} "
                "points"
            )
        return self


Correction: TypeAlias = Annotated[
    CorrectedDemo | CorrectionPair, Field(discriminator="kind")
]


class Refinement(Message):
    """Refine a skill, making a new revision (paper §6).

    Attributes
    ----------
    name : str
    base_revision : int, optional
        The revision the correction was made against; the refinement is refused
        if the skill has moved on. None applies it to the latest revision.
    correction : CorrectedDemo or CorrectionPair
        Told apart by ``kind``: ``"demo"`` or ``"pair"``.
    request_id : str, optional
        Client-generated id; the learner answers a repeat with the first outcome.
    """

    schema_version: Literal[1] = 1
    name: SkillName
    base_revision: Revision | None = None
    correction: Correction
    request_id: RequestId | None = None
