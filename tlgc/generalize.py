"""Generalize a skill to new landmark positions (paper §4.3, Algorithms 3 and 4).

Notation: ``L`` landmarks move from ``source`` (where they were during the
demonstrations) to ``target`` (where they are now), both ``(L, 3)`` in [m]. The
model's directrix ``m`` is mapped to ``m'``, the frames are recomputed on ``m'``
(rotation-minimising, on the untrimmed directrix, then trimmed as at encoding)
and every cross-section is re-expressed in the new (n, b) planes. ``S`` is the
landmarks' least-squares similarity ``s R x + t`` (eq. 15,
:mod:`tlgc.similarity`).

* ``"tps"`` (Algorithm 3, eq. 11): ``z(x) = S(x) + b + A x~ + sum_n w_n phi(|x - p_n|)``
  with the 3-D kernel ``phi(r) = -r``, regularization ``lambda`` on the kernel
  diagonal (:mod:`tlgc._tps`). The TPS part is fitted to what ``S`` leaves over.
  With four or more landmarks in general position this is exactly the classic
  TPS (it reproduces affine maps, so ``S`` cancels out). With one, two or three
  landmarks, or coplanar ones, the affine part is underdetermined: the rule is
  the minimum-norm affine correction in coordinates centred on (and scaled by)
  the landmarks, so the map is ``S`` plus the smallest affine change that meets
  them: a translation for one landmark, ``S`` itself for two, ``S`` plus an
  in-plane affine change for three (with at most four landmarks the kernel part
  vanishes, so they are met whatever ``lambda``). To pin an unchanged part of
  the skill, add its points to both ``source`` and ``target``. Sections:
  boundary samples are mapped by ``z`` and projected onto the new section
  plane; each section becomes the exact image of the least-squares 2x2 map of
  its samples (a circle: the circle through the far end of the image ellipse;
  an ellipse: the image ellipse; a spline: its pieces mapped coefficient by
  coefficient), enlarged where needed to enclose every mapped sample. A map
  that folds a section (non-positive determinant) is refused.
* ``"lte"`` (Algorithm 4, eqs. 12-15): umbrella Laplacian ``Delta = L m`` of the
  untrimmed directrix, rotated and scaled by the landmarks' similarity
  (``Delta' = s R Delta``), solved in least squares with every landmark as a
  positional constraint on its nearest directrix sample: hard (by elimination)
  when ``regularization == 0``, otherwise soft with weight ``1/sqrt(lambda)``. A
  landmark off the directrix keeps its offset: its sample goes to
  ``target_n + s R (m_i - source_n)``. Sections keep their shape in the new
  frames, scaled by ``s``; the new frames' twist is fixed by ``R`` at the first
  kept sample.

References
----------
Bookstein (1989); Schulman et al. (2016) for the 3-D TPS; Nierhoff et al. (2016)
for LTE; Umeyama (1991) for the similarity.
"""

from __future__ import annotations

from typing import Literal, TypeAlias

import numpy as np
import numpy.typing as npt
from scipy.linalg import solveh_banded

from tlgc import _checks, frames
from tlgc._similar import note_source
from tlgc._tps import ThinPlateSpline, thin_plate_spline
from tlgc._tps_sections import map_sections
from tlgc.cross_sections import CrossSections
from tlgc.cylinder import GeneralizedCylinder
from tlgc.exceptions import InvalidInput
from tlgc.similarity import Similarity, similarity_from_landmarks

__all__ = [
    "METHODS",
    "Method",
    "Similarity",
    "ThinPlateSpline",
    "deform_model",
    "generalize",
    "laplacian_deform",
    "similarity_from_landmarks",
    "thin_plate_spline",
    "untrimmed_directrix",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
Method: TypeAlias = Literal["lte", "tps"]
METHODS: tuple[Method, ...] = ("lte", "tps")


def laplacian_deform(
    points: FloatArray,
    indices: IntArray,
    positions: FloatArray,
    *,
    scale: float = 1.0,
    rotation: FloatArray | None = None,
    weight: float | None = None,
) -> FloatArray:
    """Laplacian trajectory editing of a polyline (eqs. 12-14).

    Minimises ``|L P - s R L points|^2`` with ``P[indices] = positions`` (hard,
    ``weight=None``) or ``+ weight^2 |P[indices] - positions|^2`` (soft). Solved
    for the correction ``E = P - s R points``, which minimises ``|L E|^2``: a
    banded (pentadiagonal) positive definite system.

    Parameters
    ----------
    points : array, shape (n, 3)
        The polyline, [m], ``n >= 3``.
    indices : array of int, shape (c,)
        Distinct constrained samples, ``c >= 1``.
    positions : array, shape (c, 3)
        Their new positions, [m].
    scale, rotation : float, array (3, 3)
        The similarity applied to the Laplacian coordinates (eq. 15).
    weight : float, optional
        Soft-constraint weight ``omega``.

    Returns
    -------
    array, shape (n, 3)
    """
    n = len(points)
    rot = np.eye(3) if rotation is None else rotation
    base = scale * points @ rot.T
    shift = (positions - base[indices]).mean(axis=0)
    fixed = np.zeros((n, 3))
    fixed[indices] = positions - base[indices] - shift
    # Bands of L: row k is lower[k] p_{k-1} + p_k + upper[k] p_{k+1}.
    lower = np.full(n, -0.5)
    upper = np.full(n, -0.5)
    lower[0], lower[-1], upper[0], upper[-1] = 0.0, -1.0, -1.0, 0.0
    up_prev = np.concatenate(([0.0], upper[:-1]))
    low_next = np.concatenate((lower[1:], [0.0]))
    band = np.zeros((3, n))
    band[2] = up_prev**2 + 1.0 + low_next**2
    band[1, 1:] = upper[:-1] + lower[1:]
    band[0, 2:] = lower[1:-1] * upper[1:-1]
    if weight is None:
        lp = fixed + lower[:, None] * np.roll(fixed, 1, 0)
        lp += upper[:, None] * np.roll(fixed, -1, 0)
        rhs = -(lp + up_prev[:, None] * np.roll(lp, 1, 0))
        rhs -= low_next[:, None] * np.roll(lp, -1, 0)
        rhs[indices] = fixed[indices]
        band[2, indices] = 1.0
        band[1, indices] = 0.0
        band[1, (indices + 1)[indices < n - 1]] = 0.0
        band[0, indices] = 0.0
        band[0, (indices + 2)[indices < n - 2]] = 0.0
    else:
        rhs = np.zeros((n, 3))
        rhs[indices] = weight**2 * fixed[indices]
        band[2, indices] += weight**2
    correction = solveh_banded(band, rhs, check_finite=False)
    return np.asarray(base + shift + correction, dtype=np.float64)


def untrimmed_directrix(model: GeneralizedCylinder) -> tuple[FloatArray, int, bool]:
    """Return the untrimmed directrix, its first kept index, and if it is the mean.

    A model encoded from demos has ``directrix == demos.mean(0)[head:N - tail]``;
    generalizing the whole mean keeps the frames exactly as encoding made them.
    Otherwise (a hand-built model) the kept directrix itself is returned, with
    index 0 and ``False``.
    """
    head, tail = model.trim
    n = model.demos.shape[1]
    if n - head - tail == model.n_points:
        full = model.demos.mean(axis=0)
        tol = 1e-12 * max(float(np.abs(model.directrix).max()), 1.0)
        if np.abs(full[head : n - tail] - model.directrix).max() <= tol:
            return np.asarray(full, dtype=np.float64), head, True
    return np.array(model.directrix), 0, False


def _frames_like(points: FloatArray, head: int, normal: FloatArray) -> FloatArray:
    """RMF of ``points`` turned about the tangents so frame ``head`` has ``normal``."""
    return frames.turned_to(frames.rotation_minimizing_frames(points), head, normal)


def _assemble(
    model: GeneralizedCylinder,
    full: FloatArray,
    world_R_frame: FloatArray,
    head: int,
    sections: CrossSections,
    demos: FloatArray,
    record: dict[str, object],
) -> GeneralizedCylinder:
    keep = slice(head, head + model.n_points)
    kept = np.array(full[keep])
    options = dict(model.options)
    history = options.get("generalizations")
    options["generalizations"] = [
        *(history if isinstance(history, list) else []),
        record,
    ]
    tube = model.orientations
    if tube is not None:
        # The demos' orientations turn with their frames (trimmed samples with
        # the nearest kept one); the mean, in the section frames, moves with them.
        turn = np.einsum("kab,kcb->kac", world_R_frame[keep], model.frames)
        pad = (head, model.demos.shape[1] - head - model.n_points)
        tube = tube.turned(np.pad(turn, (pad, (0, 0), (0, 0)), mode="edge"))
    out = GeneralizedCylinder(
        directrix=kept,
        frames=np.array(world_R_frame[keep]),
        arc_length=frames.arc_length(kept),
        sections=sections,
        demos=demos,
        trim=model.trim,
        profile=model.profile,
        options=options,
        orientations=tube,
    )
    # Where the map is a similarity (one or two landmarks, or all moved
    # rigidly), the copy shares the model's blend factors (tlgc._similar).
    note_source(model, out)
    return out


def deform_model(
    model: GeneralizedCylinder,
    indices: IntArray,
    positions: FloatArray,
    *,
    similarity: Similarity | None = None,
    weight: float | None = None,
    record: dict[str, object] | None = None,
    with_demos: bool = True,
) -> GeneralizedCylinder:
    """Return ``model`` deformed by LTE with positional constraints.

    Parameters
    ----------
    model : GeneralizedCylinder
    indices : array of int, shape (c,)
        Distinct constrained samples of the untrimmed directrix (the kept sample
        ``i`` is ``model.trim[0] + i``), ``c >= 1``.
    positions : array, shape (c, 3)
        Their new positions, [m].
    similarity : Similarity, optional
        Rotation and scale of the Laplacian coordinates; default the identity.
    weight : float, optional
        Soft-constraint weight (hard constraints by default).
    record : dict, optional
        JSON-able note appended to ``options["generalizations"]``.
    with_demos : bool
        ``False`` keeps the old demos (for a throw-away model that is only
        reproduced from: it saves mapping them).
    """
    sim = similarity or Similarity(1.0, np.eye(3), np.zeros(3))
    full, head, consistent = untrimmed_directrix(model)
    new = laplacian_deform(
        full, indices, positions, scale=sim.scale, rotation=sim.rotation, weight=weight
    )
    world_R_frame = _frames_like(new, head, sim.rotation @ model.frames[0, :, 1])
    sections = model.sections
    if sim.scale != 1.0:
        sections = sections.scaled(np.full(sections.n_sections, sim.scale))
    if not with_demos:
        demos = np.array(model.demos)
    elif consistent:
        # Each sample's offsets turn with its frame (trimmed samples with the
        # nearest kept one), so the new demos' mean is the new directrix.
        turn = np.einsum(
            "kab,kcb->kac", world_R_frame[head : head + model.n_points], model.frames
        )
        pad = (head, model.demos.shape[1] - head - model.n_points)
        turn = np.pad(turn, (pad, (0, 0), (0, 0)), mode="edge")
        offsets = np.einsum("kab,jkb->jka", turn, model.demos - full)
        demos = new + sim.scale * offsets
    else:
        demos = sim.apply(model.demos)
    note: dict[str, object] = {"method": "lte"} if record is None else record
    return _assemble(model, new, world_R_frame, head, sections, demos, note)


def _nearest_samples(full: FloatArray, source: FloatArray) -> IntArray:
    dist = np.linalg.norm(full[None] - source[:, None], axis=2)
    index = np.asarray(np.argmin(dist, axis=1), dtype=np.intp)
    uniq, counts = np.unique(index, return_counts=True)
    if (counts > 1).any():
        k = int(np.argmax(counts > 1))
        others = np.flatnonzero(index == uniq[k]).tolist()
        raise InvalidInput(
            f"source landmarks {others} are all nearest directrix sample "
            f"{int(uniq[k])}; LTE needs landmarks at distinct samples "
            "(merge them, or use method='tps')"
        )
    return index


def generalize(
    model: GeneralizedCylinder,
    source: npt.ArrayLike,
    target: npt.ArrayLike,
    *,
    method: Method = "lte",
    regularization: float = 0.0,
) -> GeneralizedCylinder:
    """Map a skill so that the source landmarks go to the target landmarks.

    Parameters
    ----------
    model : GeneralizedCylinder
        The encoded skill.
    source : array-like, shape (L, 3)
        Landmarks during the demonstrations (e.g. object, box), [m]; distinct.
    target : array-like, shape (L, 3)
        The same landmarks now, [m].
    method : {"lte", "tps"}
        Laplacian trajectory editing (default) or thin-plate splines.
    regularization : float
        ``lambda >= 0``. TPS: added to the kernel diagonal [m]. LTE: the
        landmarks become soft constraints of weight ``1/sqrt(lambda)``. ``0``
        meets the landmarks exactly.

    Returns
    -------
    GeneralizedCylinder
        A new model with the same number of points and section kind; its
        ``options["generalizations"]`` records the call. ``source == target``
        gives the model back (to round-off), and a rigid motion of all the
        landmarks moves the model rigidly.

    Raises
    ------
    InvalidInput
        Mismatched shapes, NaN, duplicated landmarks (or, for LTE, two
        landmarks at one directrix sample), a collapsing or folding map, an
        unknown method.

    References
    ----------
    Paper §4.3, Algorithms 3 and 4.
    """
    method = _checks.check_option(method, "method", METHODS)  # type: ignore[assignment]
    src, tgt = _checks.as_landmarks(source, target)
    lam = _checks.check_scalar(regularization, "regularization", low=0.0)
    record: dict[str, object] = {
        "method": method,
        "source": src.tolist(),
        "target": tgt.tolist(),
        "regularization": lam,
    }
    if method == "lte":
        sim = similarity_from_landmarks(src, tgt)
        full, _, _ = untrimmed_directrix(model)
        index = _nearest_samples(full, src)
        positions = tgt + sim.scale * (full[index] - src) @ sim.rotation.T
        weight = None if lam == 0.0 else 1.0 / np.sqrt(lam)
        return deform_model(
            model, index, positions, similarity=sim, weight=weight, record=record
        )
    z = thin_plate_spline(src, tgt, lam)
    full, head, consistent = untrimmed_directrix(model)
    new = z(full)
    sec0 = model.sections.radius_at(np.zeros(1, dtype=np.intp), np.zeros(1))[0]
    probe = model.directrix[0] + sec0 * model.frames[0, :, 1]
    normal = z(probe[None])[0] - new[head]
    world_R_frame = _frames_like(new, head, normal)
    keep = slice(head, head + model.n_points)
    sections = map_sections(model, z, new[keep], world_R_frame[keep])
    mapped = z(model.demos.reshape(-1, 3)).reshape(model.demos.shape)
    if consistent:
        mapped += new - mapped.mean(axis=0)
    return _assemble(model, new, world_R_frame, head, sections, mapped, record)
