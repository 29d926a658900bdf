"""The learner's limits: what a skill needs, so that each accepted request is cheap.

Each limit comes from what a skill needs, with room to spare, and is set so that
the largest accepted request of each kind takes under 2 s and 500 MB on a
2-core machine (``benchmarks/bench_limits.py`` measures it). A request over a
limit is refused before any work, as :class:`tlgc.InvalidInput` (the
``invalid_input`` error), naming the argument, its value and the limit.

Notation: ``n_demos`` demonstrations of ``n_i`` raw samples each, aligned to
``n_points`` samples (``N``, the directrix length ``K`` of the model).
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt

import tlgc
from schemas.refinement import MAX_CORRECTIONS, CorrectedDemo, CorrectionPair
from schemas.skills import MAX_DEMOS, EncodeOptions, LearnRequest

__all__ = [
    "MAX_ALIGNED_SAMPLES",
    "MAX_COORDINATE",
    "MAX_CORRECTIONS",
    "MAX_DEMOS",
    "MAX_DEMO_POINTS",
    "MAX_DTW_CELLS",
    "MAX_DTW_N_POINTS",
    "MAX_MARGIN",
    "MAX_N_POINTS",
    "MAX_REFERENCE_SAMPLES",
    "MAX_THICKNESS",
    "MAX_TIME",
    "MAX_TOTAL_POINTS",
    "check_correction",
    "check_learn",
]

# A demonstration recorded for 100 s at 1 kHz; resampling is linear in it.
MAX_DEMO_POINTS: Final = 100_000
# Raw samples of one request (9.6 MB of float64 points, within the learner's
# 16 MiB payload limit): e.g. 4 demonstrations of 100 s at 1 kHz.
MAX_TOTAL_POINTS: Final = 400_000
# Directrix points: a reproduction's length. 2000 is 1 mm steps over 2 m; a
# spline model costs about 2.7 kB per point and per demonstration.
MAX_N_POINTS: Final = 2_000
# n_demos * n_points: the aligned demonstrations every section is fitted to.
MAX_ALIGNED_SAMPLES: Final = 100_000
# The same with profile "reference" (the authors' sampler, about 3 times dearer).
MAX_REFERENCE_SAMPLES: Final = 20_000
# Dynamic time warping holds an (n_points, n_points) cost matrix per demo pair
# (about 40 bytes per cell) and fills it in n_points steps of Python.
MAX_DTW_N_POINTS: Final = 1_000
MAX_DTW_CELLS: Final = 2_000_000  # (n_demos - 1) * n_points**2
# Coordinates whose squares and products stay far from float64's range, [m].
MAX_COORDINATE: Final = 1e4
MAX_TIME: Final = 1e10  # |time stamp|, [s] (Unix time in seconds fits)
MAX_MARGIN: Final = 10.0  # relative enlargement of a section
MAX_THICKNESS: Final = 100.0  # smallest section half-width, [m]


def _refuse(argument: str, value: object, limit: object, what: str) -> None:
    raise tlgc.InvalidInput(f"{argument} {what} {value}; the limit is {limit}")


def check_points(points: npt.NDArray[np.float64], argument: str) -> None:
    """Refuse more than :data:`MAX_DEMO_POINTS` samples or a coordinate too large.

    Raises
    ------
    tlgc.InvalidInput
    """
    if len(points) > MAX_DEMO_POINTS:
        _refuse(argument, len(points), MAX_DEMO_POINTS, "has n_points")
    if points.size:
        largest = float(np.abs(points).max())
        if largest > MAX_COORDINATE:
            _refuse(argument, f"{largest:.3g} m", f"{MAX_COORDINATE:g} m", "reaches")


def check_options(options: EncodeOptions, n_demos: int, n_points: int) -> None:
    """Refuse options whose cost or values are beyond the limits.

    Parameters
    ----------
    options : EncodeOptions
    n_demos : int
    n_points : int
        The aligned length: ``options.n_points`` or the longest demonstration.

    Raises
    ------
    tlgc.InvalidInput
    """
    where = (
        "options.n_points"
        if options.n_points is not None
        else ("n_points (the longest demonstration, the default of options.n_points)")
    )
    if n_points > MAX_N_POINTS:
        _refuse(where, n_points, MAX_N_POINTS, "is")
    reference = options.profile == "reference"
    budget = MAX_REFERENCE_SAMPLES if reference else MAX_ALIGNED_SAMPLES
    if n_demos * n_points > budget:
        _refuse(
            "n_demos * n_points" + (" with profile 'reference'" if reference else ""),
            f"{n_demos} * {n_points} = {n_demos * n_points}",
            budget,
            "is",
        )
    if options.alignment == "dtw":
        if n_points > MAX_DTW_N_POINTS:
            _refuse(f"{where} with alignment 'dtw'", n_points, MAX_DTW_N_POINTS, "is")
        cells = (n_demos - 1) * n_points**2
        if cells > MAX_DTW_CELLS:
            _refuse(
                "(n_demos - 1) * n_points**2 with alignment 'dtw'",
                cells,
                MAX_DTW_CELLS,
                "is",
            )
    if options.margin is not None and options.margin > MAX_MARGIN:
        _refuse("options.margin", f"{options.margin:g}", f"{MAX_MARGIN:g}", "is")
    if options.min_thickness is not None and options.min_thickness > MAX_THICKNESS:
        _refuse(
            "options.min_thickness",
            f"{options.min_thickness:g} m",
            f"{MAX_THICKNESS:g} m",
            "is",
        )
    for i, cut in enumerate(options.trim):
        if cut > n_points:
            _refuse(f"options.trim[{i}]", cut, f"n_points ({n_points})", "is")


def check_learn(req: LearnRequest) -> None:
    """Refuse a learn beyond the limits, before any work.

    Raises
    ------
    tlgc.InvalidInput
        Naming the argument, its value and the limit.
    """
    lengths = [d.shape[0] for d in req.demos]
    total = sum(lengths)
    if total > MAX_TOTAL_POINTS:
        _refuse("demos", total, MAX_TOTAL_POINTS, "hold points in all:")
    for i, demo in enumerate(req.demo_arrays()):
        check_points(demo, f"demos[{i}]")
    for i, stamps in enumerate(req.time_arrays() or []):
        if stamps.size and float(np.abs(stamps).max()) > MAX_TIME:
            largest = float(np.abs(stamps).max())
            _refuse(f"times[{i}]", f"{largest:.3g} s", f"{MAX_TIME:g} s", "reaches")
    n_points = req.options.n_points or max(lengths)
    check_options(req.options, len(req.demos), n_points)


def _check_pair_orientations(pair: CorrectionPair, has_orientation: bool) -> None:
    """Refuse a pair whose orientations do not match the skill's.

    Raises
    ------
    tlgc.InvalidInput
        Naming ``correction.original_orientations``: missing for a skill learnt
        with orientations, or given for one without.
    """
    if has_orientation and not pair.has_orientation:
        raise tlgc.InvalidInput(
            "correction.original_orientations and correction.corrected_orientations "
            "are missing, but the skill was learnt with orientations: a pair "
            "corrects its poses (unit quaternions x, y, z, w)"
        )
    if pair.has_orientation and not has_orientation:
        raise tlgc.InvalidInput(
            "correction.original_orientations and correction.corrected_orientations "
            "were given, but the skill was learnt without orientations: send the "
            "positions only"
        )


def check_correction(
    correction: CorrectedDemo | CorrectionPair,
    *,
    n_demos: int,
    n_points: int,
    options: EncodeOptions,
    n_corrections: int,
    has_orientation: bool = False,
) -> None:
    """Refuse a correction that does not fit the model it refines, or its limits.

    Parameters
    ----------
    correction : CorrectedDemo or CorrectionPair
    n_demos, n_points : int
        Of the model refined.
    options : EncodeOptions
        The model's (a corrected demo re-encodes with them).
    n_corrections : int
        Correction pairs the model already has.
    has_orientation : bool
        The model holds orientations: a pair must carry them, and must not
        otherwise (tlgc checks a corrected demo's itself).

    Raises
    ------
    tlgc.InvalidInput
    """
    if isinstance(correction, CorrectionPair):
        original = correction.original.to_numpy()
        if len(original) != n_points:
            raise tlgc.InvalidInput(
                f"correction.original has {len(original)} points but the model has "
                f"{n_points}; a pair corrects a reproduction of this model"
            )
        _check_pair_orientations(correction, has_orientation)
        check_points(original, "correction.original")
        corrected = correction.corrected.to_numpy()
        check_points(corrected, "correction.corrected")
        # Every pair is kept with every later revision and sent with each get.
        if len(corrected) > MAX_N_POINTS:
            _refuse(
                "correction.corrected", len(corrected), MAX_N_POINTS, "has n_points"
            )
        if n_corrections + 1 > MAX_CORRECTIONS:
            _refuse(
                "the skill's correction pairs",
                n_corrections + 1,
                MAX_CORRECTIONS,
                "would number",
            )
        return
    check_points(correction.demo.to_numpy(), "correction.demo")
    if correction.replace_index is None:
        n_demos += 1
        if n_demos > MAX_DEMOS:
            _refuse("the skill's demonstrations", n_demos, MAX_DEMOS, "would number")
    elif correction.replace_index >= n_demos:
        raise tlgc.InvalidInput(
            f"correction.replace_index is {correction.replace_index} but the model "
            f"has {n_demos} demonstrations"
        )
    check_options(options, n_demos, n_points)
