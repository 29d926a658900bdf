"""The encoded skill: a generalized cylinder (paper §3.2, eq. 5).

``Psi(u, v) = c(u) + rho(u, v)``: a directrix ``c`` with a cross-section in the
normal plane of each of its samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal, TypeAlias

import numpy as np
import numpy.typing as npt

from tlgc import leads
from tlgc.cross_sections import CrossSections
from tlgc.exceptions import InvalidInput
from tlgc.orientation import OrientationTube

FloatArray = npt.NDArray[np.float64]
Profile: TypeAlias = Literal["paper", "reference"]
PROFILES: tuple[Profile, ...] = ("paper", "reference")


@dataclass(frozen=True)
class GeneralizedCylinder:
    """Encoded skill: a directrix with a cross-section at each of its points.

    All arrays are read-only. Build one with :func:`tlgc.encode`.

    Attributes
    ----------
    directrix : array, shape (n_points, 3)
        The mean demonstration after trimming, [m].
    frames : array, shape (n_points, 3, 3)
        ``world_R_frame`` at each directrix point; columns are the tangent ``t``,
        the normal ``n`` and the binormal ``b`` (right-handed).
    arc_length : array, shape (n_points,)
        Arc length ``u`` along the directrix from its first kept point, [m].
    sections : CrossSections
        One cross-section per directrix point (see :mod:`tlgc.cross_sections`).
        The ``reference`` profile with splines has ``n_points - 1`` sections.
    demos : array, shape (n_demos, n_samples, 3)
        The aligned demonstrations, before trimming, [m].
    trim : tuple of int
        ``(head, tail)`` samples dropped from the aligned length ``n_samples``.
    profile : {"paper", "reference"}
        How the model was built.
    options : dict
        The remaining encode options, so that the model can be rebuilt.
    orientations : OrientationTube or None
        The demonstrated tool orientations (a mean and a cone per directrix
        sample, :mod:`tlgc.orientation`), for a skill learnt with them.

    Notes
    -----
    The cylinder also holds a *lead-in* and a *lead-out* (:attr:`lead`): the
    demonstrations start and end at different depths along the skill, so some
    of their first samples lie before the first section's plane and some of
    their last after the last one. The first (last) section is swept straight
    along its tangent over those depths, so that every kept demonstration
    sample lies inside.
    """

    directrix: FloatArray
    frames: FloatArray
    arc_length: FloatArray
    sections: CrossSections
    demos: FloatArray
    trim: tuple[int, int] = (0, 0)
    profile: Profile = "paper"
    options: dict[str, object] = field(default_factory=dict)
    orientations: OrientationTube | None = None
    #: Derived data the stages above compute on first use (never compared, never
    #: saved): the model stays immutable, its caches fill once.
    _cache: dict[str, object] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        k = self.directrix.shape[0]
        if self.directrix.shape != (k, 3):
            raise InvalidInput(
                f"directrix must be (n_points, 3), got {self.directrix.shape}"
            )
        if self.frames.shape != (k, 3, 3):
            raise InvalidInput(f"frames must be ({k}, 3, 3), got {self.frames.shape}")
        if self.arc_length.shape != (k,):
            raise InvalidInput(
                f"arc_length must be ({k},), got {self.arc_length.shape}"
            )
        if self.sections.n_sections not in (k, k - 1):
            raise InvalidInput(
                f"sections must number {k} (or {k - 1}), got {self.sections.n_sections}"
            )
        if self.demos.ndim != 3 or self.demos.shape[2] != 3:
            raise InvalidInput(f"demos must be (n_demos, n, 3), got {self.demos.shape}")
        tube = self.orientations
        if tube is not None and (
            tube.n_points != k or tube.demos.shape[:2] != self.demos.shape[:2]
        ):
            raise InvalidInput(
                f"orientations must have {k} samples and demos of shape "
                f"{self.demos.shape[:2]}, got {tube.n_points} and "
                f"{tube.demos.shape[:2]}"
            )
        for arr in (self.directrix, self.frames, self.arc_length, self.demos):
            arr.setflags(write=False)

    @property
    def cross_section(self) -> str:
        """Kind of the cross-sections: ``"circle"``, ``"ellipse"`` or ``"spline"``."""
        return self.sections.kind

    @property
    def has_orientation(self) -> bool:
        """Whether the skill was learnt with the tool's orientations."""
        return self.orientations is not None

    @property
    def n_points(self) -> int:
        """Number of directrix points ``K`` (the length of a reproduction)."""
        return int(self.directrix.shape[0])

    @property
    def n_demos(self) -> int:
        """Number of demonstrations the model was learnt from."""
        return int(self.demos.shape[0])

    @property
    def length(self) -> float:
        """Length of the directrix, [m]."""
        return float(self.arc_length[-1])

    @cached_property
    def _columns(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Directrix, normals and binormals by coordinate rows, each (3, n_points).

        Contiguous, read-only copies, for loops that run along the samples.
        """
        out = tuple(
            np.ascontiguousarray(a.T)
            for a in (self.directrix, self.frames[:, :, 1], self.frames[:, :, 2])
        )
        for arr in out:
            arr.setflags(write=False)
        return out  # type: ignore[return-value]

    @cached_property
    def lead_samples(self) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
        """Masks (n_demos, n_points) of the kept samples in the lead-in and -out.

        See :func:`tlgc.leads.samples`; :attr:`lead` is their deepest.
        """
        return self._leads[:2]

    @cached_property
    def lead(self) -> tuple[float, float]:
        """Depths of the lead-in and the lead-out, ``(before, after)``, [m], ``>= 0``.

        ``before``: the largest distance behind the first section's plane (along
        its tangent) of a kept demonstration sample in that demonstration's first
        half that is not yet past the plane for the last time; ``after``: the same
        beyond the last section's plane, in the second half, from where the
        demonstration first passes it.
        """
        lead_in, lead_out, ahead, beyond = self._leads
        half = ahead.shape[1]
        before = -float(np.where(lead_in[:, :half], ahead, 0.0).min(initial=0.0))
        after = float(np.where(lead_out[:, half:], beyond, 0.0).max(initial=0.0))
        return before, after

    @cached_property
    def _leads(
        self,
    ) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], FloatArray, FloatArray]:
        n_sec = self.sections.n_sections
        return leads.samples(
            self.trimmed_demos, self.directrix[:n_sec], self.frames[:n_sec]
        )

    @property
    def tangents(self) -> FloatArray:
        """Unit tangents, shape (n_points, 3)."""
        return np.asarray(self.frames[:, :, 0], dtype=np.float64)

    @property
    def trimmed_demos(self) -> FloatArray:
        """The aligned demonstrations over the kept samples, (n_demos, n_points, 3)."""
        head, tail = self.trim
        return np.asarray(
            self.demos[:, head : self.demos.shape[1] - tail], dtype=np.float64
        )
