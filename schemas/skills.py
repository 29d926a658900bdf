"""Messages of the learner: learn, list, get and delete skills.

A skill is a named generalized cylinder with numbered revisions (1, 2, ...).
Learning a name again, or refining it, adds a revision; deleting removes every
revision. Points are rows in [m], world frame; time stamps in [ns] since the
Unix epoch (the clock of MCAP ``log_time``). Orientations are unit quaternions,
scalar-last ``(x, y, z, w)`` as ROS, Foxglove and scipy, one row per point
(:data:`schemas.orientation.Quaternions`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field, model_validator

from schemas.base import Array, Message, Model, Points, shaped
from schemas.fields import RequestId, Revision, SkillName, StampNs, Times
from schemas.orientation import Quaternions
from schemas.refinement import MAX_CORRECTIONS, CorrectionPair
from schemas.vocabulary import Alignment, Profile, SectionKind

if TYPE_CHECKING:  # numpy is imported where arrays are built, not with the messages
    import numpy as np
    import numpy.typing as npt

__all__ = [
    "CylinderGeometry",
    "DeleteReply",
    "DeleteRequest",
    "EncodeOptions",
    "LearnReply",
    "LearnRequest",
    "ListSkillsRequest",
    "ModelReply",
    "ModelRequest",
    "ModelUpdate",
    "SkillInfo",
    "SkillList",
]

# Lengths of the lists in the learner's messages, bounded like arrays so that a
# long list is refused before its items are validated. What a skill needs: a
# handful of demonstrations (the paper uses 3 to 10) and few corrections
# (schemas.refinement.MAX_CORRECTIONS).
MAX_DEMOS = 100


# --- learning ---------------------------------------------------------------


class EncodeOptions(Model):
    """Every option of ``tlgc.encode``; None means tlgc's default.

    Attributes
    ----------
    cross_section : {"spline", "circle", "ellipse"}
    profile : {"paper", "reference"}
    n_points : int, optional
        Common length after alignment; default the longest demonstration.
    trim : (int, int)
        Samples dropped at the start and at the end.
    alignment : {"resample", "dtw"}
    margin : float, optional
        Relative enlargement of every section.
    min_thickness : float, optional
        Smallest half-width of a section, [m].
    """

    cross_section: SectionKind = "spline"
    profile: Profile = "paper"
    n_points: Annotated[int, Field(ge=2, le=1_000_000)] | None = None
    trim: tuple[Annotated[int, Field(ge=0)], Annotated[int, Field(ge=0)]] = (0, 0)
    alignment: Alignment = "resample"
    margin: Annotated[float, Field(ge=0)] | None = None
    min_thickness: Annotated[float, Field(gt=0)] | None = None


class LearnRequest(Message):
    """Learn (or learn again) the skill ``name`` from demonstrations.

    Attributes
    ----------
    name : str
    demos : list of Array, each float (n_i, 3), [m]
        The demonstrations; lengths may differ.
    times : list of Array, each float (n_i,), [s], optional
        Time stamps of each demonstration, strictly increasing.
    orientations : list of Array, each float (n_i, 4), optional
        The tool's orientation (``world_R_tool``) at each point of each
        demonstration, unit quaternions scalar-last ``(x, y, z, w)``; one per
        demonstration, or None for a position-only skill.
    options : EncodeOptions
    request_id : str, optional
        Client-generated id; the learner answers a repeat with the first outcome.
    """

    schema_version: Literal[1] = 1
    name: SkillName
    demos: list[Points] = Field(min_length=1, max_length=MAX_DEMOS)
    times: list[Times] | None = Field(default=None, max_length=MAX_DEMOS)
    orientations: list[Quaternions] | None = Field(default=None, max_length=MAX_DEMOS)
    options: EncodeOptions = EncodeOptions()
    request_id: RequestId | None = None

    @classmethod
    def from_arrays(
        cls,
        name: str,
        demos: Sequence[npt.ArrayLike],
        *,
        times: Sequence[npt.ArrayLike] | None = None,
        orientations: Sequence[npt.ArrayLike] | None = None,
        options: EncodeOptions | None = None,
        request_id: str | None = None,
    ) -> LearnRequest:
        """Build a request from numpy demonstrations (float64 on the wire).

        Parameters
        ----------
        name : str
        demos : sequence of array-like (n_i, 3), [m]
        times : sequence of array-like (n_i,), [s], optional
        orientations : sequence of array-like (n_i, 4), optional
            Unit quaternions, scalar-last ``(x, y, z, w)``.
        options : EncodeOptions, optional
        request_id : str, optional
        """
        import numpy as np

        def arrays(seq: Sequence[npt.ArrayLike]) -> list[Array]:
            return [Array.from_numpy(np.asarray(a, dtype=np.float64)) for a in seq]

        return cls(
            name=name,
            demos=arrays(demos),
            times=arrays(times) if times is not None else None,
            orientations=arrays(orientations) if orientations is not None else None,
            options=options or EncodeOptions(),
            request_id=request_id,
        )

    def demo_arrays(self) -> list[npt.NDArray[np.float64]]:
        """Return the demonstrations as read-only arrays, (n_i, 3) each."""
        return [a.to_numpy() for a in self.demos]

    def time_arrays(self) -> list[npt.NDArray[np.float64]] | None:
        """Return the time stamps as read-only arrays, (n_i,) each, or None."""
        return [a.to_numpy() for a in self.times] if self.times is not None else None

    def orientation_arrays(self) -> list[npt.NDArray[np.float64]] | None:
        """Return the orientations as read-only arrays, (n_i, 4) each, or None."""
        if self.orientations is None:
            return None
        return [a.to_numpy() for a in self.orientations]

    @model_validator(mode="after")
    def _check_lengths(self) -> LearnRequest:
        for field, per_demo, unit in (
            ("times", self.times, "stamps"),
            ("orientations", self.orientations, "quaternions"),
        ):
            if per_demo is None:
                continue
            if len(per_demo) != len(self.demos):
                raise ValueError(
                    f"{field} has {len(per_demo)} entries, demos {len(self.demos)}"
                )
            for i, (a, d) in enumerate(zip(per_demo, self.demos, strict=True)):
                if a.shape[0] != d.shape[0]:
                    raise ValueError(
                        f"{field}[{i}] has {a.shape[0]} {unit}, "
                        f"demos[{i}] {d.shape[0]} points"
                    )
        return self


class SkillInfo(Model):
    """What the store knows about one revision of a skill.

    Attributes
    ----------
    name : str
    revision : int
    kind : {"learned", "refined"}
        How the revision was made.
    created_ns : int
    n_demos : int
        Demonstrations in the model.
    n_points : int
        Directrix points ``K`` (the length of a reproduction).
    n_corrections : int
        Correction pairs kept beside the model.
    has_orientation : bool
        The model holds the tool's orientation: its reproductions are poses
        (positions and orientations), not positions only.
    options : EncodeOptions
        The options the skill was learnt with.
    model_sha256 : str
        SHA-256 of the model bytes (``ModelReply.model``), hex.
    model_size : int
        Size of the model bytes.
    """

    name: SkillName
    revision: Revision
    kind: Literal["learned", "refined"]
    created_ns: StampNs
    n_demos: Annotated[int, Field(ge=0)]
    n_points: Annotated[int, Field(ge=0)]
    n_corrections: Annotated[int, Field(ge=0)] = 0
    has_orientation: bool = False
    options: EncodeOptions
    model_sha256: Annotated[str, Field(pattern=r"^[0-9a-f]{64}$")]
    model_size: Annotated[int, Field(ge=0)]


class LearnReply(Message):
    """The revision a learn or a refinement made, acknowledged once durable.

    Attributes
    ----------
    info : SkillInfo
    encode_s : float
        Time spent in tlgc (encoding), [s].
    """

    schema_version: Literal[1] = 1
    info: SkillInfo
    encode_s: Annotated[float, Field(ge=0)]


# --- listing, getting, deleting ---------------------------------------------


class ListSkillsRequest(Message):
    """List the skills whose name starts with ``prefix`` (all by default)."""

    schema_version: Literal[1] = 1
    prefix: Annotated[str, Field(max_length=128)] = ""


class SkillList(Message):
    """The latest revision of every listed skill, sorted by name, as columns.

    Columns rather than one object per skill: 10,000 skills decode in about
    1.5 ms instead of 50 ms.

    Attributes
    ----------
    names : list of str
    revisions : list of int
        Latest revision of each skill.
    updated_ns : list of int
        When that revision was made.
    """

    schema_version: Literal[1] = 1
    # Plain element types: the learner only lists names it validated when they were
    # learnt, and per-element constraints would double the decoding time.
    names: list[str] = Field(default_factory=list, description="skill names, sorted")
    revisions: list[int] = Field(
        default_factory=list, description="latest revisions (>= 1)"
    )
    updated_ns: list[int] = Field(
        default_factory=list, description="[ns] since the epoch"
    )

    @model_validator(mode="after")
    def _check_columns(self) -> SkillList:
        if not len(self.names) == len(self.revisions) == len(self.updated_ns):
            raise ValueError(
                f"columns differ in length: {len(self.names)} names, "
                f"{len(self.revisions)} revisions, {len(self.updated_ns)} updated_ns"
            )
        return self


class ModelRequest(Message):
    """Get one revision of a skill (the latest by default).

    Attributes
    ----------
    name : str
    revision : int, optional
    include_geometry : bool
        Also send the directrix, frames and arc length as arrays.
    """

    schema_version: Literal[1] = 1
    name: SkillName
    revision: Revision | None = None
    include_geometry: bool = False


class CylinderGeometry(Model):
    """The directrix of a model and its frames, for clients without tlgc.

    Attributes
    ----------
    directrix : Array, float (K, 3), [m]
    frames : Array, float (K, 3, 3)
        ``world_R_frame``; columns are the tangent, normal and binormal.
    arc_length : Array, float (K,), [m]
    orientations : Array, float (K, 4), optional
        The model's mean orientation of the tool at each directrix point,
        ``world_R_tool`` as unit quaternions scalar-last ``(x, y, z, w)``;
        present when the skill has orientation.
    """

    directrix: Points
    frames: Annotated[
        Array, shaped((None, 3, 3)), Field(description="float array, shape (K, 3, 3)")
    ]
    arc_length: Annotated[
        Array, shaped((None,)), Field(description="float array, shape (K,), [m]")
    ]
    orientations: Quaternions | None = None

    @model_validator(mode="after")
    def _check_lengths(self) -> CylinderGeometry:
        k = self.directrix.shape[0]
        if self.frames.shape[0] != k or self.arc_length.shape[0] != k:
            raise ValueError(
                f"directrix has {k} points, frames {self.frames.shape[0]}, "
                f"arc_length {self.arc_length.shape[0]}"
            )
        if self.orientations is not None and self.orientations.shape[0] != k:
            raise ValueError(
                f"directrix has {k} points, orientations {self.orientations.shape[0]}"
            )
        return self


class ModelReply(Message):
    """One revision of a skill.

    Attributes
    ----------
    info : SkillInfo
    model : bytes
        The model in tlgc's versioned ``.npz`` format (``tlgc.model_from_bytes``;
        a zip of ``.npy`` files, readable without tlgc).
    corrections : list of CorrectionPair
        Constraints kept beside the model, oldest first.
    geometry : CylinderGeometry, optional
        Present when the request asked for it.
    """

    schema_version: Literal[1] = 1
    info: SkillInfo
    model: bytes
    corrections: list[CorrectionPair] = Field(
        default_factory=list, max_length=MAX_CORRECTIONS
    )
    geometry: CylinderGeometry | None = None


class DeleteRequest(Message):
    """Delete a skill and every revision of it."""

    schema_version: Literal[1] = 1
    name: SkillName


class DeleteReply(Message):
    """What a delete removed."""

    schema_version: Literal[1] = 1
    name: SkillName
    deleted_revisions: Annotated[int, Field(ge=1)]


# --- events -----------------------------------------------------------------


class ModelUpdate(Message):
    """Published when a skill changes.

    Attributes
    ----------
    name : str
    event : {"learned", "refined", "deleted"}
    revision : int
        The new revision, or the last one that existed before a delete.
    stamp_ns : int
    info : SkillInfo, optional
        The new revision; None after a delete.
    seq : int, optional
        Counts the updates of one learner process from 0 (over every skill),
        so that a recorder can count the updates it missed.
    """

    schema_version: Literal[1] = 1
    name: SkillName
    event: Literal["learned", "refined", "deleted"]
    revision: Revision
    stamp_ns: StampNs
    info: SkillInfo | None = None
    seq: Annotated[int, Field(ge=0)] | None = None
