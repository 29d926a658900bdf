"""Constraint-based refinement of reproductions (paper §6.2).

Notation: a :class:`Correction` holds the refinement matrix ``V`` (stored as rows
``v_i = p'_i - p_i``, shape ``(K, 3)``) of an original reproduction ``p`` and its
kinesthetically corrected version ``p'``. It is kept beside the model, never in
it. Rule (ALGORITHM.md §7, first reading): wherever ``|v_i|`` exceeds
``threshold``, only the half-space ``H_i = {x : (x - p'_i) . v_i >= 0}`` is
allowed, i.e. the side of the "constraining plane" through ``p'_i`` that the
correction pushed towards; a point of a new reproduction outside it is projected
onto the plane. Chosen over "add ``v_i`` from the first crossing" because it acts
pointwise: it moves a point only if it crosses, and only as far as the plane, so
a path that stays on the allowed side is returned bit for bit and one that
crosses is changed only where it does (reading two would also shift its later
points that never cross, and would carry them further than the plane); it is
idempotent and turns the original reproduction exactly into the corrected one;
and several corrections combine by intersecting their half-spaces, independently
of their order (each point is projected exactly onto the intersection). Within
the constrained stretch the result is continuous; where the constraint begins or
ends (the first or last sample with ``|v_i| > threshold``) a path that lies
beyond the plane there steps onto it, the discontinuity the paper notes (§6.2).

A correction may carry orientation (skills learnt with orientations): the
orientations the teacher held, and the samples where they turned the tool away
from the played-back orientation by more than a threshold. There the new
reproduction takes the taught orientation (a person who turns the tool means
"hold it like this here"); elsewhere its orientation is unchanged. As for
positions, this is idempotent and turns the original into the corrected. With
several corrections turning one sample, the last one wins.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from itertools import combinations
from typing import Any

import numpy as np
import numpy.typing as npt

from tlgc import _checks, align, quaternions
from tlgc.exceptions import InvalidInput, NoFeasibleReproduction

FloatArray = npt.NDArray[np.float64]

#: Default threshold of a correction, as a fraction of its largest vector: smaller
#: vectors (sensor noise off the corrected stretch) constrain nothing.
DEFAULT_THRESHOLD_FRACTION = 0.01


# Feasibility slack of the half-space projection, relative to the path's scale.
_SLACK = 1e-12


@dataclasses.dataclass(frozen=True, eq=False)
class Correction:
    """A constraint-based refinement: the refinement matrix of a corrected path.

    Build one with :meth:`from_pair`. See the module notes for the rule.

    Attributes
    ----------
    original : array, shape (K, 3)
        The reproduction the teacher corrected, ``p``, [m].
    vectors : array, shape (K, 3)
        ``v_i = p'_i - p_i`` (the paper's ``V``, one row per sample), [m].
    threshold : float
        Samples with ``|v_i| <= threshold`` carry no constraint, [m].
    label : str
        A name for listing constraints.
    orientations : array, shape (K, 4), optional
        The orientations the teacher held (world, unit, scalar-last
        ``x, y, z, w``).
    turned : array of bool, shape (K,), optional
        Samples whose orientation the correction imposes (with
        ``orientations``; default all of them).
    """

    original: FloatArray
    vectors: FloatArray
    threshold: float = 0.0
    label: str = ""
    orientations: FloatArray | None = None
    turned: npt.NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        original = _checks.as_points(self.original, "original")
        vectors = _checks.as_points(self.vectors, "vectors")
        if vectors.shape != original.shape:
            raise InvalidInput(
                f"vectors must have the shape of original {original.shape}, "
                f"got {vectors.shape}"
            )
        threshold = _checks.check_scalar(self.threshold, "threshold", low=0.0)
        if not isinstance(self.label, str):
            raise InvalidInput(f"label must be a str, got {type(self.label).__name__}")
        for arr in (original, vectors):
            arr.setflags(write=False)
        object.__setattr__(self, "original", original)
        object.__setattr__(self, "vectors", vectors)
        object.__setattr__(self, "threshold", threshold)
        if self.orientations is None:
            if self.turned is not None:
                raise InvalidInput("turned needs orientations")
            return
        turns = quaternions.as_quaternions(self.orientations, "orientations")
        turned = (
            np.ones(len(original), dtype=bool)
            if self.turned is None
            else np.array(self.turned, dtype=bool)
        )
        if turns.shape != (len(original), 4) or turned.shape != (len(original),):
            raise InvalidInput(
                f"orientations and turned must have {len(original)} samples, as "
                f"original, got shapes {turns.shape} and {turned.shape}"
            )
        for arr in (turns, turned):
            arr.setflags(write=False)
        object.__setattr__(self, "orientations", turns)
        object.__setattr__(self, "turned", turned)

    @classmethod
    def from_pair(
        cls,
        original: npt.ArrayLike,
        corrected: npt.ArrayLike,
        *,
        threshold: float | None = None,
        resample: bool = True,
        label: str = "",
        original_orientations: npt.ArrayLike | None = None,
        corrected_orientations: npt.ArrayLike | None = None,
        angle_threshold: float | None = None,
    ) -> Correction:
        """Build the constraint from a reproduction and its corrected version.

        Parameters
        ----------
        original : array-like, shape (K, 3)
            The reproduction that was played back, [m].
        corrected : array-like, shape (K', 3)
            What the teacher made of it, [m]. When ``K' != K`` it is resampled
            to ``K`` samples by a cubic spline over its normalised sample index
            (the playback's time), as demonstrations are.
        threshold : float, optional
            ``|v_i|`` at or below which sample ``i`` is unconstrained, [m];
            default ``1 %`` of the largest ``|v_i|``.
        resample : bool
            ``False`` refuses ``K' != K`` instead.
        label : str
        original_orientations, corrected_orientations : array-like, optional
            The played-back and the taught orientations, ``(K, 4)`` and
            ``(K', 4)`` (unit, ``x, y, z, w``) or rotation matrices; both or
            neither. The taught ones are resampled with the path.
        angle_threshold : float, optional
            Turn [rad] at or below which a sample's orientation is left free;
            default ``1 %`` of the largest turn.

        Raises
        ------
        InvalidInput
            Malformed or non-finite paths, fewer than 2 samples, or different
            lengths with ``resample=False``.
        """
        p = _checks.as_points(original, "original")
        q = _checks.as_points(corrected, "corrected")
        if len(p) < 2 or len(q) < 2:
            raise InvalidInput(
                f"original and corrected need at least 2 samples, got {len(p)} "
                f"and {len(q)}"
            )
        if len(q) != len(p):
            if not resample:
                raise InvalidInput(
                    f"corrected must have the {len(p)} samples of original, got "
                    f"{len(q)} (pass resample=True to resample it)"
                )
            q = align.resample(q, len(p))
        v = q - p
        if threshold is None:
            threshold = DEFAULT_THRESHOLD_FRACTION * float(
                np.linalg.norm(v, axis=1).max()
            )
        if (original_orientations is None) != (corrected_orientations is None):
            raise InvalidInput(
                "original_orientations and corrected_orientations go together: "
                "pass both or neither"
            )
        if original_orientations is None or corrected_orientations is None:
            return cls(p, v, threshold, label)
        before, after = _orientation_pair(
            original_orientations, corrected_orientations, len(p), len(q), resample
        )
        angle = quaternions.angle_between(before, after)
        if angle_threshold is None:
            angle_threshold = DEFAULT_THRESHOLD_FRACTION * float(angle.max())
        limit = _checks.check_scalar(angle_threshold, "angle_threshold", low=0.0)
        return cls(p, v, threshold, label, after, angle > limit)

    @property
    def n_points(self) -> int:
        """Number of samples ``K``."""
        return int(self.original.shape[0])

    @property
    def corrected(self) -> FloatArray:
        """The corrected path ``p' = p + v``, shape (K, 3), [m]."""
        return np.asarray(self.original + self.vectors, dtype=np.float64)

    @property
    def active(self) -> npt.NDArray[np.bool_]:
        """Samples that carry a half-space, shape (K,)."""
        return np.asarray(np.linalg.norm(self.vectors, axis=1) > self.threshold)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Return the arrays that define the correction (``.npz`` friendly)."""
        out = {
            "original": self.original,
            "vectors": self.vectors,
            "threshold": np.array(self.threshold),
            "label": np.array(self.label),
        }
        if self.orientations is not None and self.turned is not None:
            out["orientations"] = self.orientations
            out["turned"] = self.turned
        return out

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> Correction:
        """Rebuild a correction from :meth:`to_arrays` output."""
        try:
            return cls(
                np.array(arrays["original"]),
                np.array(arrays["vectors"]),
                float(arrays["threshold"]),
                str(arrays.get("label", "")),
                arrays.get("orientations"),
                arrays.get("turned"),
            )
        except KeyError as exc:
            raise InvalidInput(f"correction arrays must hold {exc}") from exc


def _orientation_pair(
    original: npt.ArrayLike,
    corrected: npt.ArrayLike,
    k: int,
    k_taught: int,
    resample: bool,
) -> tuple[FloatArray, FloatArray]:
    before = quaternions.as_quaternions(original, "original_orientations")
    after = quaternions.as_quaternions(corrected, "corrected_orientations")
    if before.shape != (k, 4) or after.shape != (k_taught, 4):
        raise InvalidInput(
            f"original_orientations and corrected_orientations must have one "
            f"orientation per sample ({k} and {k_taught}), got {before.shape} and "
            f"{after.shape}"
        )
    if k_taught != k and resample:
        after = align.resample_orientations(after, k)
    return before, after


def apply_orientation_corrections(
    orientations: FloatArray, corrections: Sequence[Correction]
) -> FloatArray:
    """Impose the taught orientations of ``corrections`` (module notes).

    Parameters
    ----------
    orientations : array, shape (k, K, 4)
        Reproduced orientations (``x, y, z, w``).
    corrections : sequence of Correction
        Validated, each with ``K`` samples; those without orientations are
        skipped.
    """
    out = np.array(orientations)
    for fix in corrections:
        if fix.orientations is not None and fix.turned is not None:
            out[:, fix.turned] = fix.orientations[fix.turned]
    return quaternions.continuous(out, axis=1) if len(corrections) else out


def as_corrections(corrections: Any) -> list[Correction]:
    """Return ``corrections`` as a list, or raise naming the bad entry."""
    if isinstance(corrections, Correction):
        return [corrections]
    if not isinstance(corrections, Sequence) or isinstance(corrections, str | bytes):
        raise InvalidInput(
            "corrections must be a sequence of tlgc.Correction, got "
            f"{type(corrections).__name__}"
        )
    for j, item in enumerate(corrections):
        if not isinstance(item, Correction):
            raise InvalidInput(
                f"corrections[{j}] must be a tlgc.Correction, got {type(item).__name__}"
            )
    return list(corrections)


def _project(x: FloatArray, normals: FloatArray, gap: FloatArray) -> FloatArray:
    """Project points (p, 3) onto ``{y : normals . y >= h}``; ``gap = h - n . x``.

    ``normals`` (p, m, 3) are unit or zero (no constraint, ``gap = -inf``). The
    projection makes at most three constraints active; every active set is tried
    and the feasible KKT point kept (it is unique: the set is convex).
    """
    m = normals.shape[1]
    best = np.full(len(x), np.inf)
    out = np.full(x.shape, np.nan)
    tol = _SLACK * max(float(np.abs(x).max()), 1.0)
    for size in range(1, min(m, 3) + 1):
        for subset in combinations(range(m), size):
            ns = normals[:, subset]  # (p, s, 3)
            gram = ns @ ns.transpose(0, 2, 1)
            g = gap[:, subset]
            ok = (np.abs(np.linalg.det(gram)) > 1e-12) & np.isfinite(g).all(axis=1)
            if not ok.any():
                continue
            mu = np.zeros(g.shape)
            mu[ok] = np.linalg.solve(gram[ok], g[ok][..., None])[..., 0]
            y = x + np.einsum("ps,psd->pd", mu, ns)
            feasible = ok & (mu >= -tol).all(axis=1)
            feasible &= (gap - (normals * (y - x)[:, None]).sum(axis=2) <= tol).all(1)
            dist = np.linalg.norm(y - x, axis=1)
            better = feasible & (dist < best)
            out[better], best[better] = y[better], dist[better]
    return out


def apply_corrections(
    path: npt.ArrayLike, corrections: Sequence[Correction]
) -> FloatArray:
    """Apply constraint-based refinements to a reproduction (module notes).

    Parameters
    ----------
    path : array-like, shape (K, 3) or (k, K, 3)
        Reproduction(s), [m].
    corrections : sequence of Correction
        Each with ``K`` samples; all must hold at once.

    Returns
    -------
    array, same shape as ``path``
        Points inside every allowed half-space are unchanged (bit for bit);
        the others are projected onto the intersection of the half-spaces.

    Raises
    ------
    InvalidInput
        A malformed path, or a correction of another length.
    NoFeasibleReproduction
        Corrections whose half-spaces do not meet at some sample.
    """
    fixes = as_corrections(corrections)
    arr = np.array(path, dtype=np.float64)
    if arr.ndim not in (2, 3) or arr.shape[-1] != 3:
        raise InvalidInput(f"path must have shape (K, 3) or (k, K, 3), got {arr.shape}")
    _checks.check_finite(arr, "path")
    if not fixes:
        return arr
    k_points = arr.shape[-2]
    for j, fix in enumerate(fixes):
        if fix.n_points != k_points:
            raise InvalidInput(
                f"corrections[{j}] has {fix.n_points} samples but the path has "
                f"{k_points}; build it from a reproduction of this model"
            )
    active = np.stack([fix.active for fix in fixes])  # (m, K)
    length = np.stack([np.linalg.norm(fix.vectors, axis=1) for fix in fixes])
    normals = (
        np.stack([fix.vectors for fix in fixes])
        / np.where(active, length, 1.0)[..., None]
    )
    normals[~active] = 0.0
    offsets = (normals * np.stack([fix.corrected for fix in fixes])).sum(axis=2)
    flat = arr.reshape(-1, k_points, 3)
    gap = offsets[None] - np.einsum("mkd,bkd->bmk", normals, flat)
    gap = np.where(active[None], gap, -np.inf)
    violated = (gap > 0.0).any(axis=1)  # (b, K)
    if not violated.any():
        return arr
    b, i = np.nonzero(violated)
    moved = _project(flat[b, i], normals[:, i].transpose(1, 0, 2), gap[b, :, i])
    if np.isnan(moved).any():
        bad = int(i[int(np.argmax(np.isnan(moved[:, 0])))])
        which = np.flatnonzero(active[:, bad]).tolist()
        raise NoFeasibleReproduction(
            f"corrections {which} contradict each other at sample {bad}: their "
            "allowed half-spaces do not meet"
        )
    flat[b, i] = moved
    return arr
