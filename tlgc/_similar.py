"""A generalized skill that is a similar copy of its skill shares its blend factors.

A similarity ``x -> s R x + t`` (:class:`tlgc.similarity.Similarity`) maps a
model onto an exact image when :func:`tlgc.generalize` moves one or two
landmarks, or all of them rigidly (the paper's object and box, with the object
left where it was): the directrix and the demonstrations go by the similarity,
the frames turn by ``R`` and the sections scale by ``s``. Every point's
membership ratio (:func:`tlgc.contains`) is then its preimage's ratio, and the
blend factors of ``correspondence="demos"`` (:mod:`tlgc.blend_factors`), fitted
on ratios alone, are the same for both. So the copy takes its original's
(computed there if need be, once for every copy), and the first reproduction
after a landmark moved does not fit them again: on ``pick_place`` with splines
that fit is about 60 ms, the reproduction 2 ms.

:func:`tlgc.generalize` notes the model it started from (:func:`note_source`);
whether the new one is a similar copy of it is decided on their arrays, once,
when the factors are first asked for (:func:`original`): the least-squares
similarity of the two directrices must map the directrix and the kept
demonstrations onto the new ones, turn the frames onto the new frames and scale
the sections onto the new sections, all within :data:`TOLERANCE` of their size
(round-off). A map that bends the skill fails that, and the new model fits its
own factors. So does a model rebuilt from a file; the two fits agree to
round-off.
"""

from __future__ import annotations

import numpy as np

from tlgc.cylinder import GeneralizedCylinder
from tlgc.similarity import similarity_from_landmarks

__all__ = ["KEPT", "LENGTHS", "TOLERANCE", "TURNS", "note_source", "original"]

#: Relative difference below which two arrays are the same up to round-off.
TOLERANCE = 1e-9
# The arrays of CrossSections.to_arrays, by what a similarity does to them.
#: Lengths: scaled.
LENGTHS = frozenset({"radii", "semi_axes", "coefs"})
#: Angles [rad], kept, each the same a period apart (an ellipse's axes a half
#: turn apart, a spline's angles a turn apart), [rad].
TURNS = {"angle": np.pi, "start_angle": 2.0 * np.pi, "knot_angles": 2.0 * np.pi}
#: Parameters and counts: kept.
KEPT = frozenset({"breaks", "n_pieces"})

_SOURCE = "generalized_from"
_ORIGINAL = "similar_original"


def note_source(old: GeneralizedCylinder, new: GeneralizedCylinder) -> None:
    """Note on ``new`` that it was generalized from ``old``."""
    new._cache[_SOURCE] = old


def original(model: GeneralizedCylinder) -> GeneralizedCylinder | None:
    """Return the model ``model`` is a similar copy of, or None (module notes).

    Decided once (cached). The first of a chain of similar copies is returned,
    so the chain shares one fit.
    """
    known = model._cache.get(_ORIGINAL)
    if known is not None:
        return known if isinstance(known, GeneralizedCylinder) else None
    source = model._cache.get(_SOURCE)
    found: GeneralizedCylinder | None = None
    if isinstance(source, GeneralizedCylinder) and _is_similar_copy(source, model):
        found = original(source) or source
    model._cache[_ORIGINAL] = found if found is not None else False
    return found


def _is_similar_copy(old: GeneralizedCylinder, new: GeneralizedCylinder) -> bool:
    """Whether ``new`` is ``old`` under one similarity, to :data:`TOLERANCE`."""
    if (
        new.profile != old.profile
        or new.trim != old.trim
        or new.sections.kind != old.sections.kind
        or new.demos.shape != old.demos.shape
        or new.directrix.shape != old.directrix.shape
        or new.sections.n_sections != old.sections.n_sections
    ):
        return False
    sim = similarity_from_landmarks(old.directrix, new.directrix)
    if not (
        _same(sim.apply(old.directrix), new.directrix)
        and _same(sim.apply(old.trimmed_demos), new.trimmed_demos)
        and _same(np.einsum("ab,kbc->kac", sim.rotation, old.frames), new.frames)
    ):
        return False
    want, got = old.sections.to_arrays(), new.sections.to_arrays()
    return want.keys() == got.keys() and all(
        _same(want[k], got[k], sim.scale if k in LENGTHS else 1.0, TURNS.get(k))
        for k in want
    )


def _same(
    want: np.ndarray, got: np.ndarray, scale: float = 1.0, period: float | None = None
) -> bool:
    """Whether ``got`` is ``scale * want`` to :data:`TOLERANCE` of its largest value.

    ``period``: the arrays are angles, the same ``period`` apart. In place on
    one temporary (spline coefficients run to megabytes).
    """
    if want.shape != got.shape:
        return False
    diff = np.multiply(want, scale, dtype=np.float64)
    size = max(float(diff.max(initial=0.0)), -float(diff.min(initial=0.0)))
    # Angles are of order one radian, even where they are all near zero.
    tol = TOLERANCE * (max(size, 1.0) if period is not None else max(size, 1e-300))
    diff -= got
    np.abs(diff, out=diff)
    if period is not None and diff.max(initial=0.0) > tol:
        half = 0.5 * period
        diff += half
        np.fmod(diff, period, out=diff)
        diff -= half
        np.abs(diff, out=diff)
    return bool(diff.max(initial=0.0) <= tol)
