"""Learn a generalized cylinder from demonstrations (paper §4.1, Algorithm 1).

Pipeline of the ``paper`` profile: align the demonstrations (:mod:`tlgc.align`),
take their mean as the directrix (paper §4.1.1), attach rotation-minimising frames
(:mod:`tlgc.frames`), find where the demonstrations cross each section plane
(:mod:`tlgc.crossings`), fit one cross-section per sample through those effective
points (:mod:`tlgc.fit`), enlarge every section by ``margin`` about the
directrix, then drop the trimmed samples. The ``reference`` profile reproduces
the authors' MATLAB demo (:mod:`tlgc.reference`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import numpy.typing as npt

from tlgc import (
    _checks,
    _section_ratio,
    align,
    crossings,
    fit,
    frames,
    leads,
    quaternions,
)
from tlgc.cross_sections import SECTION_KINDS, CrossSections, SectionKind
from tlgc.cylinder import PROFILES, GeneralizedCylinder, Profile
from tlgc.exceptions import InvalidInput
from tlgc.orientation import fit_tube

FloatArray = npt.NDArray[np.float64]

DEFAULT_MARGIN = 0.05
# Default floor of a section's half-width, as a fraction of the diagonal of the
# demonstrations' bounding box along their principal axes.
DEFAULT_MIN_THICKNESS_FRACTION = 1e-3
# A spread whose anisotropy is below this fraction of it has no axis.
_ISOTROPIC = 1e-9
# Sections between two whose spread sets the frames' turn (spread_turn).
_TURN_STRIDE = 4


def default_min_thickness(demos: FloatArray) -> float:
    """Return the default ``min_thickness`` of demonstrations (n_demos, n, 3), [m].

    :data:`DEFAULT_MIN_THICKNESS_FRACTION` of the diagonal of their bounding box
    along their principal axes, so that it does not depend on the world frame
    (along the world's axes, a rotated copy of the same demonstrations got a
    floor up to a tenth different, and sections where it holds differed).
    """
    # Coordinates as rows: reductions along axis 0 of (n, 3) are slow.
    rows = np.ascontiguousarray(demos.reshape(-1, 3).T)
    rows -= rows.mean(axis=1, keepdims=True)
    _, axes = np.linalg.eigh(rows @ rows.T)
    along = axes.T @ rows
    extent = along.max(axis=1) - along.min(axis=1)
    return DEFAULT_MIN_THICKNESS_FRACTION * float(np.linalg.norm(extent))


def encode(
    demos: Any,
    *,
    orientations: Sequence[npt.ArrayLike] | None = None,
    cross_section: SectionKind = "spline",
    profile: Profile = "paper",
    n_points: int | None = None,
    trim: tuple[int, int] = (0, 0),
    alignment: align.Alignment = "resample",
    times: Sequence[npt.ArrayLike] | None = None,
    margin: float = DEFAULT_MARGIN,
    min_thickness: float | None = None,
) -> GeneralizedCylinder:
    """Encode demonstrations as a generalized cylinder.

    Parameters
    ----------
    demos : sequence of array-like (n_i, 3), or array-like (n_demos, n, 3)
        Demonstrations, points as rows, in [m]; at least 2, each of at least 4
        points. Lengths may differ.
    orientations : sequence of array-like (n_i, 4) or (n_i, 3, 3), optional
        The tool's orientation at every sample of each demonstration
        (``world_R_tool``): unit quaternions, scalar-last ``(x, y, z, w)`` as
        scipy, ROS and Foxglove order them (``q`` and ``-q`` are one rotation),
        or rotation matrices. They are aligned with the positions and the model
        gets a mean orientation and a cone per sample (:mod:`tlgc.orientation`);
        ``paper`` profile only.
    cross_section : {"spline", "circle", "ellipse"}
        Kind of cross-section (paper default: closed spline).
    profile : {"paper", "reference"}
        ``"paper"`` does what the paper describes, with every demonstration inside
        its cylinder; ``"reference"`` reproduces the authors' MATLAB demo,
        quirks included (see :mod:`tlgc.reference`): it aligns like ``paper`` but
        ignores ``margin`` and ``min_thickness`` (the authors' additive 5 % margin
        applies) and has no ellipse.
    n_points : int, optional
        Common length after alignment; default the longest demonstration.
    trim : (int, int)
        Samples dropped at the start and at the end after frames and sections
        are computed (the authors' ``idx = [i1, i2]`` is ``(i1 - 1, i2)``).
    alignment : {"resample", "dtw"}
        Cubic-spline resampling over time, or dynamic time warping after it.
    times : sequence of array-like (n_i,), optional
        Time stamps of each demonstration, [s], strictly increasing.
    margin : float
        Relative enlargement of every section about the directrix (``paper``
        profile), so that the demonstrations stay inside between sample planes.
    min_thickness : float, optional
        Smallest half-width of a section, [m]; default 1e-3 of the diagonal of
        the demonstrations' bounding box along their principal axes
        (:func:`default_min_thickness`). Sections of planar or collinear
        demonstrations get this thickness instead of degenerating.

    Returns
    -------
    GeneralizedCylinder

    Raises
    ------
    InvalidInput
        On any malformed argument (the message names it).
    """
    cross_section = _checks.check_option(cross_section, "cross_section", SECTION_KINDS)  # type: ignore[assignment]
    profile = _checks.check_option(profile, "profile", PROFILES)  # type: ignore[assignment]
    method = _checks.check_option(alignment, "alignment", align.ALIGNMENTS)
    raw = _checks.as_demos(demos)
    stamps = (
        _checks.as_times(times, [len(d) for d in raw]) if times is not None else None
    )
    if n_points is None:
        n_points = max(len(d) for d in raw)
    n_points = _checks.check_positive_int(
        n_points, "n_points", minimum=_checks.MIN_DEMO_POINTS
    )
    head, tail = _checks.check_trim(trim, n_points)
    margin = _checks.check_scalar(margin, "margin", low=0.0)
    turns = None
    if orientations is not None:
        if profile == "reference":
            raise InvalidInput(
                "orientations need profile 'paper'; the authors' code (profile "
                "'reference') has none"
            )
        turns = as_demo_orientations(orientations, [len(d) for d in raw])
    aligned, aligned_q = align.align_poses(raw, turns, n_points, method, stamps)  # type: ignore[arg-type]
    del turns  # before the sections' temporaries
    if min_thickness is None:
        min_thickness = default_min_thickness(aligned)
    min_thickness = _checks.check_scalar(
        min_thickness, "min_thickness", low=0.0, low_open=True
    )
    if profile == "reference":
        from tlgc import reference

        return reference.encode_reference(aligned, cross_section, (head, tail))
    return encode_aligned(
        aligned,
        cross_section=cross_section,
        trim=(head, tail),
        margin=margin,
        min_thickness=min_thickness,
        extra_options={"alignment": method},
        orientations=aligned_q,
    )


def as_demo_orientations(orientations: Any, lengths: Sequence[int]) -> list[FloatArray]:
    """Return one ``(n_i, 4)`` unit quaternion array per demonstration.

    Raises
    ------
    InvalidInput
        Another number of arrays than demonstrations, another count than the
        demonstration's samples, or what :func:`tlgc.quaternions.as_quaternions`
        refuses; the message names ``orientations[j]``.
    """
    if (isinstance(orientations, np.ndarray) and orientations.ndim >= 3) or (
        isinstance(orientations, Sequence) and not isinstance(orientations, str)
    ):
        items = list(orientations)
    else:
        raise InvalidInput(
            "orientations must be a sequence of (n_i, 4) or (n_i, 3, 3) arrays, one "
            f"per demo, got {type(orientations).__name__}"
        )
    if len(items) != len(lengths):
        raise InvalidInput(
            f"orientations must hold one array per demo ({len(lengths)}), got "
            f"{len(items)}"
        )
    out = []
    for j, (item, n) in enumerate(zip(items, lengths, strict=True)):
        q = quaternions.as_quaternions(item, f"orientations[{j}]")
        if q.shape != (n, 4):
            raise InvalidInput(
                f"orientations[{j}] must hold one orientation per sample of demo "
                f"{j} ({n}), got shape {np.shape(item)}"
            )
        out.append(q)
    return out


def spread_turn(local: FloatArray) -> float:
    """Return the turn about the tangents that puts the normals along the spread.

    A rotation-minimising frame is fixed up to one turn about the tangents,
    which :func:`tlgc.frames.rotation_minimizing_frames` takes from the world's
    axes: a rotated copy of the same demonstrations got frames turned another
    way, and the spline sections, sampled at fixed angles of their frames, came
    out another shape (a reproduction moved by up to 16 % of the demos' spread).
    The turn returned puts the normals along the principal axis of the
    sections' second moments (:func:`tlgc.fit.second_moments`), summed along
    the skill (every :data:`_TURN_STRIDE`-th section) in the frames the points
    are given in (which differ from the turned ones by the same angle
    everywhere): where the demonstrations spread most, a direction that turns
    with them. Its sign is free (a half turn keeps every section's shape: their
    sampling angles come in opposite pairs). 0 where the spread has no axis
    (isotropic).

    Parameters
    ----------
    local : array, shape (n_points, m, 2)
        The sections' effective points in rotation-minimising frames, before any
        trim (the trim drops samples after the frames are made).
    """
    # Every few sections are plenty for one direction along the whole skill.
    moment = fit.second_moments(local[::_TURN_STRIDE]).sum(axis=0)
    spread = moment[0, 0] + moment[1, 1]
    stretch = np.hypot(moment[0, 0] - moment[1, 1], 2.0 * moment[0, 1])
    if not stretch > _ISOTROPIC * spread:
        return 0.0
    return float(0.5 * np.arctan2(2.0 * moment[0, 1], moment[0, 0] - moment[1, 1]))


def _turn_local(local: FloatArray, angle: float) -> FloatArray:
    """Local coordinates (n, m, 2) in frames turned by ``angle`` (frames.turned)."""
    if angle == 0.0:
        return local
    c, s = np.cos(angle), np.sin(angle)
    x, y = local[..., 0], local[..., 1]
    return np.stack((c * x + s * y, c * y - s * x), axis=-1)


def encode_aligned(
    aligned: FloatArray,
    *,
    cross_section: SectionKind,
    trim: tuple[int, int],
    margin: float,
    min_thickness: float,
    extra_options: dict[str, object] | None = None,
    orientations: FloatArray | None = None,
) -> GeneralizedCylinder:
    """Encode already aligned and validated demonstrations (``paper`` profile).

    Parameters
    ----------
    aligned : array, shape (n_demos, n_points, 3)
    cross_section, trim, margin, min_thickness
        As in :func:`encode`, already validated.
    extra_options : dict, optional
        Stored in :attr:`GeneralizedCylinder.options` beside these options.
    orientations : array, shape (n_demos, n_points, 4), optional
        Aligned, sign-continuous orientations (world, ``x, y, z, w``), kept by
        the model (not copied).
    """
    directrix = aligned.mean(axis=0)
    carried = frames.rotation_minimizing_frames(directrix)
    head, tail = trim
    keep = slice(head, len(directrix) - tail)
    points = crossings.section_points(aligned, directrix, carried[:, :, 0])
    local = crossings.local_coordinates(points, directrix, carried)
    turn = spread_turn(local)
    world_R_frame = frames.turned(carried, turn)
    if cross_section != "circle":  # a circle's radius does not turn
        local = _turn_local(local, turn)
    tube = (
        None
        if orientations is None
        else fit_tube(orientations, world_R_frame, keep, margin=margin)
    )
    sections: CrossSections
    if cross_section == "circle":
        sections = fit.fit_circles(local, min_thickness)
    elif cross_section == "ellipse":
        sections = fit.fit_ellipses(local, min_thickness)
    else:
        sections = fit.fit_splines(local, min_thickness)
    sections = sections.scaled(np.full(sections.n_sections, 1.0 + margin))
    kept = directrix[keep].copy()
    options: dict[str, object] = {"margin": margin, "min_thickness": min_thickness}
    options.update(extra_options or {})
    model = GeneralizedCylinder(
        directrix=kept,
        frames=world_R_frame[keep].copy(),
        arc_length=frames.arc_length(kept),
        sections=sections.select(keep),
        demos=aligned.copy(),
        trim=trim,
        profile="paper",
        options=options,
        orientations=tube,
    )
    return _cover_leads(model)


def _cover_leads(model: GeneralizedCylinder) -> GeneralizedCylinder:
    """``model``, its end sections widened where a lead sample lies outside it.

    A demonstration that starts (ends) at another depth than the others has
    samples in the lead-in (lead-out, :mod:`tlgc.leads`); where one of them is
    outside the cylinder, the end section is scaled to hold it in its sweep.
    """
    n_sec = model.sections.n_sections
    c, frame = model.directrix[:n_sec], model.frames[:n_sec]
    demos = model.trimmed_demos
    lead_in, lead_out = model.lead_samples
    rows, cols = np.nonzero(lead_in | lead_out)
    pts = demos[rows, cols]
    # Most lie in an end section's sweep; the others are asked in full.
    ask = np.flatnonzero(_section_ratio.lead_ratio(model, pts) > 1.0)
    if len(ask):
        r = _section_ratio.ratios(model, pts[ask], cols[ask])
        ask = ask[r > 1.0]
    outside = np.zeros(demos.shape[:2], dtype=bool)
    outside[rows[ask], cols[ask]] = True
    found = (demos[outside & lead_in], demos[outside & lead_out])
    factors = leads.cover(
        model.sections, found, c, frame, fit.smoothing_half_width(n_sec)
    )
    if factors is None:
        return model
    return replace(model, sections=model.sections.scaled(factors))
