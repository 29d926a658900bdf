"""Refine a learnt skill by new demonstrations (paper §6.1), and keep its revisions.

Notation: :func:`add_demo` and :func:`replace_demo` return the re-encoded model.
The stored aligned demonstrations are reused as they are; only the new one is
aligned (cubic resampling to the model's ``n_samples``, then dynamic time warping
onto the first stored demo if the model used ``alignment="dtw"``). The
directrix, frames and sections are recomputed, since every one of them depends
on the mean. The model's ``options["revision"]`` (0 when absent) grows by one;
earlier model objects and files are untouched, and :class:`ModelHistory` keeps
them. Constraint-based refinement (§6.2) lives in :mod:`tlgc.corrections`
(re-exported here).
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from tlgc import _checks, align, io
from tlgc.corrections import (
    DEFAULT_THRESHOLD_FRACTION,
    Correction,
    apply_corrections,
    as_corrections,
)
from tlgc.cylinder import GeneralizedCylinder
from tlgc.encode import (
    DEFAULT_MARGIN,
    as_demo_orientations,
    default_min_thickness,
    encode_aligned,
)
from tlgc.exceptions import InvalidInput

__all__ = [
    "DEFAULT_THRESHOLD_FRACTION",
    "Correction",
    "History",
    "ModelHistory",
    "add_demo",
    "apply_corrections",
    "as_corrections",
    "replace_demo",
    "revision",
]

FloatArray = npt.NDArray[np.float64]


def revision(model: GeneralizedCylinder) -> int:
    """Return ``model.options["revision"]`` (0 when absent)."""
    value = model.options.get("revision", 0)
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InvalidInput(f"model options['revision'] must be an int, got {value!r}")
    return int(value)


def _aligned(
    model: GeneralizedCylinder, demo: Any, orientation: Any
) -> tuple[FloatArray, FloatArray | None]:
    arr = _checks.as_points(demo, "demo")
    if len(arr) < _checks.MIN_DEMO_POINTS:
        raise InvalidInput(
            f"demo must have at least {_checks.MIN_DEMO_POINTS} points, got {len(arr)}"
        )
    if not (np.abs(arr - arr[0]).max(axis=0) > 0.0).any():
        raise InvalidInput(f"demo does not move: all its {len(arr)} points are equal")
    tube = model.orientations
    if (tube is None) != (orientation is None):
        raise InvalidInput(
            "orientation must be given for a skill learnt with orientations, and "
            f"only for one; this skill has {'none' if tube is None else 'them'}"
        )
    turns = None
    if orientation is not None:
        turns = as_demo_orientations([orientation], [len(arr)])[0]
    n = model.demos.shape[1]
    if model.options.get("alignment") == "dtw":
        pair = None if tube is None or turns is None else [tube.demos[0], turns]
        pos, rot = align.align_poses([model.demos[0], arr], pair, n, "dtw")
        return pos[1], None if rot is None else rot[1]
    rot = None if turns is None else align.resample_orientations(turns, n)
    return align.resample(arr, n), rot


def _reencode(
    model: GeneralizedCylinder,
    demos: FloatArray,
    orientations: FloatArray | None = None,
) -> GeneralizedCylinder:
    options = dict(model.options)
    options["revision"] = revision(model) + 1
    if model.profile == "reference":
        from tlgc import reference

        new = reference.encode_reference(demos, model.cross_section, model.trim)
        return dataclasses.replace(new, options={**new.options, **options})
    margin = _checks.check_scalar(
        options.pop("margin", DEFAULT_MARGIN), "options['margin']", low=0.0
    )
    thickness = options.pop("min_thickness", None)
    if thickness is None:
        thickness = default_min_thickness(demos)
    return encode_aligned(
        demos,
        cross_section=model.sections.kind,  # type: ignore[arg-type]
        trim=model.trim,
        margin=margin,
        min_thickness=_checks.check_scalar(
            thickness, "options['min_thickness']", low=0.0, low_open=True
        ),
        extra_options=options,
        orientations=orientations,
    )


def add_demo(
    model: GeneralizedCylinder,
    demo: npt.ArrayLike,
    *,
    orientation: npt.ArrayLike | None = None,
) -> GeneralizedCylinder:
    """Return the model re-encoded with one more demonstration (paper §6.1).

    Parameters
    ----------
    model : GeneralizedCylinder
    demo : array-like, shape (n_i, 3)
        The new (e.g. corrected) demonstration, [m]; any length ``>= 4``.
    orientation : array-like, shape (n_i, 4) or (n_i, 3, 3), optional
        Its tool orientations (unit quaternions, scalar-last ``x, y, z, w``, or
        rotation matrices): required for a skill learnt with orientations,
        refused for one without.

    Returns
    -------
    GeneralizedCylinder
        Same options, cross-section kind and trim; ``revision + 1``.

    Raises
    ------
    InvalidInput
        On a malformed demonstration.
    """
    new, turns = _aligned(model, demo, orientation)
    tube = model.orientations
    stacked = None
    if tube is not None and turns is not None:
        stacked = np.concatenate((tube.demos, turns[None]))
    return _reencode(model, np.concatenate((model.demos, new[None])), stacked)


def replace_demo(
    model: GeneralizedCylinder,
    index: int,
    demo: npt.ArrayLike,
    *,
    orientation: npt.ArrayLike | None = None,
) -> GeneralizedCylinder:
    """Return the model re-encoded with demonstration ``index`` replaced (§6.1).

    Parameters
    ----------
    model : GeneralizedCylinder
    index : int
        Which demonstration, ``-n_demos <= index < n_demos``.
    demo : array-like, shape (n_i, 3)
        Its replacement, [m].
    orientation : array-like, shape (n_i, 4) or (n_i, 3, 3), optional
        Its tool orientations, as for :func:`add_demo`.

    Returns
    -------
    GeneralizedCylinder
        ``revision + 1``. A replacement equal to the stored demo (after
        alignment) reuses the model's arrays instead of re-encoding.

    Raises
    ------
    InvalidInput
        On a bad index or a malformed demonstration.
    """
    n = model.n_demos
    if isinstance(index, bool) or not isinstance(index, int | np.integer):
        raise InvalidInput(f"index must be an integer, got {index!r}")
    if not -n <= index < n:
        raise InvalidInput(f"index must be in [{-n}, {n}), got {index}")
    new, turns = _aligned(model, demo, orientation)
    tube = model.orientations
    same_turns = tube is None or (
        turns is not None and np.array_equal(turns, tube.demos[index])
    )
    if np.array_equal(new, model.demos[index]) and same_turns:
        options = {**model.options, "revision": revision(model) + 1}
        return dataclasses.replace(model, options=options)
    demos = model.demos.copy()
    demos[index] = new
    stacked = None
    if tube is not None and turns is not None:
        stacked = tube.demos.copy()
        stacked[index] = turns
    return _reencode(model, demos, stacked)


class ModelHistory:
    """The revisions of one skill, in memory or in a directory of model files.

    Each recorded model is stored as its file format (:func:`tlgc.save`), so a
    revision reads back bit for bit, whatever happens to the object later.

    Parameters
    ----------
    directory : path-like, optional
        Where to keep ``revision-000003.npz`` files; in memory when omitted.
    """

    def __init__(self, directory: str | os.PathLike[str] | None = None) -> None:
        self._memory: dict[int, bytes] = {}
        self._directory = Path(directory) if directory is not None else None
        if self._directory is not None:
            self._directory.mkdir(parents=True, exist_ok=True)

    def _file(self, rev: int) -> Path:
        return Path(self._directory or ".") / f"revision-{rev:06d}.npz"

    def revisions(self) -> list[int]:
        """Return the recorded revision numbers, ascending."""
        if self._directory is None:
            return sorted(self._memory)
        return sorted(
            int(p.stem.split("-")[1]) for p in self._directory.glob("revision-*.npz")
        )

    def __len__(self) -> int:
        return len(self.revisions())

    def __contains__(self, rev: object) -> bool:
        return rev in self.revisions()

    def record(self, model: GeneralizedCylinder) -> int:
        """Store ``model`` under its revision and return that number.

        Raises
        ------
        InvalidInput
            If that revision is already recorded (revisions are never rewritten).
        """
        rev = revision(model)
        if rev in self:
            raise InvalidInput(f"revision {rev} is already recorded; refine it first")
        if self._directory is None:
            self._memory[rev] = io.model_to_bytes(model)
            return rev
        fd, tmp = tempfile.mkstemp(dir=self._directory, suffix=".tmp")
        with os.fdopen(fd, "wb") as handle:
            io.save(model, handle)
        os.replace(tmp, self._file(rev))
        return rev

    def load(self, rev: int | None = None) -> GeneralizedCylinder:
        """Return revision ``rev`` (the latest when omitted).

        Raises
        ------
        InvalidInput
            If it was never recorded.
        """
        known = self.revisions()
        if not known:
            raise InvalidInput("the history is empty: record a model first")
        rev = known[-1] if rev is None else rev
        if rev not in known:
            raise InvalidInput(f"revision {rev} is not recorded; have {known}")
        if self._directory is None:
            return io.model_from_bytes(self._memory[rev])
        return io.load(self._file(rev))


History = ModelHistory
