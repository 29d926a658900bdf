"""The image of a model's cross-sections under a TPS map (paper Algorithm 3).

Notation as :mod:`tlgc._tps`. Boundary samples ``(x, y)`` of section ``i`` (in
its old (n, b) plane) are mapped by ``z`` and projected onto the new plane,
giving ``(u, v)``. The least-squares 2x2 map ``A_i`` of ``(x, y) -> (u, v)``
decides the new section: the exact image under ``A_i`` (a circle: the circle
through the far end of the image ellipse; an ellipse: the image ellipse; a
spline: its pieces mapped coefficient by coefficient), enlarged where needed to
enclose every mapped sample. A fold (``det A_i <= 0``) is refused.

A spline's samples are its vertices (the pieces' starts) and, where the map is
not linear at the section's scale, the middles of its pieces. They depend on
the old sections only, so they (and their Gram matrices) are kept with the
sections, weakly, for every later generalization of the same model; the
sections are mapped in blocks of a few tens of thousands of samples.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from tlgc._tps import ThinPlateSpline
from tlgc.cross_sections import (
    CircleSections,
    CrossSections,
    EllipseSections,
    SplineSections,
)
from tlgc.cylinder import GeneralizedCylinder
from tlgc.exceptions import InvalidInput

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

# Boundary samples per circle or ellipse.
_RING = 16
# Spline samples (vertices and middles) per block of sections, about a dozen
# arrays of this length live at once: fewer blocks spend less in numpy's call
# overhead, larger ones outgrow what the allocator keeps between calls (fresh
# megabytes fault in page by page). Two blocks for pick_place (1490 x 48).
_BLOCK_SAMPLES = 36864
# Kernel weights below this [m] leave the map affine to round-off: no section
# will need its middles.
_AFFINE = 1e-12


def linear_image(
    sections: CrossSections, linear: FloatArray, factor: FloatArray | None = None
) -> CrossSections:
    """Return the exact image of each section under its 2x2 map (det > 0).

    A circle becomes the circle through the far end of its image ellipse; an
    ellipse ``Rot(phi) diag(a, b)`` becomes the ellipse of the SVD of
    ``A Rot(phi) diag(a, b)``; a spline's pieces are mapped coefficient by
    coefficient (:meth:`SplineSections.transformed`). ``factor`` (n,), if
    given, then scales them (:meth:`CrossSections.scaled`).
    """
    if isinstance(sections, SplineSections):
        return sections.transformed(linear, factor)
    if isinstance(sections, CircleSections):
        a, b = linear[:, 0, 0], linear[:, 0, 1]
        c, d = linear[:, 1, 0], linear[:, 1, 1]
        top = 0.5 * (np.hypot(a + d, c - b) + np.hypot(a - d, b + c))  # sigma_1
        new: CrossSections = CircleSections(sections.radii * top)
    elif isinstance(sections, EllipseSections):
        ca, sa = np.cos(sections.angle), np.sin(sections.angle)
        axes = np.stack((np.stack((ca, -sa), 1), np.stack((sa, ca), 1)), 1)
        u, sv, _ = np.linalg.svd(linear @ (axes * sections.semi_axes[:, None, :]))
        new = EllipseSections(sv, np.arctan2(u[:, 1, 0], u[:, 0, 0]))
    else:
        raise InvalidInput(f"cannot map sections of kind {sections.kind!r}")
    return new if factor is None else new.scaled(factor)


def _gram_inverse(
    x: FloatArray, y: FloatArray, weight: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Weighted samples ``x w``, ``y w`` (r, m) and their inverse Gram matrices."""
    xw, yw = x * weight, y * weight
    gram = np.stack(
        (
            np.stack(((xw * x).sum(1), (xw * y).sum(1)), 1),
            np.stack(((yw * x).sum(1), (yw * y).sum(1)), 1),
        ),
        1,
    )
    return xw, yw, np.linalg.inv(gram)


class _Fold(Exception):
    """A local map with a non-positive determinant, at row ``args[0]``."""


def _local_maps(
    xw: FloatArray, yw: FloatArray, gram_inv: FloatArray, u: FloatArray, v: FloatArray
) -> FloatArray:
    """Least-squares 2x2 maps (r, 2, 2) of the samples to ``(u, v)``, (r, m).

    Raises :class:`_Fold` at the first map that is not orientation-preserving.
    """
    cross = np.stack(
        (
            np.stack(((u * xw).sum(1), (u * yw).sum(1)), 1),
            np.stack(((v * xw).sum(1), (v * yw).sum(1)), 1),
        ),
        1,
    )
    linear = np.asarray(cross @ gram_inv, dtype=np.float64)
    det = linear[:, 0, 0] * linear[:, 1, 1] - linear[:, 0, 1] * linear[:, 1, 0]
    if (det <= 0.0).any():
        raise _Fold(int(np.argmax(det <= 0.0)))
    return linear


def _fold_error(section: int) -> InvalidInput:
    return InvalidInput(
        f"target: the TPS map folds the cylinder at section {section} (its local "
        "map has a non-positive determinant); move the landmarks less, add "
        "regularization, or use method='lte'"
    )


def _non_linear_rows(
    linear: FloatArray,
    x: FloatArray,
    y: FloatArray,
    u: FloatArray,
    v: FloatArray,
    weight: FloatArray,
    size: FloatArray,
) -> IntArray:
    """Rows (r,) whose samples (r, m) the local map misses by more than round-off.

    Where the map is linear at the section's scale (a similarity, an affine
    TPS) the image is exact; elsewhere the samples decide the enlargement.
    ``size`` (r,) is each section's largest local coordinate.
    """
    lin_u = linear[:, 0, 0, None] * x + linear[:, 0, 1, None] * y
    lin_v = linear[:, 1, 0, None] * x + linear[:, 1, 1, None] * y
    miss = (np.sqrt((u - lin_u) ** 2 + (v - lin_v) ** 2) * weight).max(axis=1)
    return np.flatnonzero(miss > 1e-9 * size)


def _map_rings(
    model: GeneralizedCylinder,
    z: ThinPlateSpline,
    centres: FloatArray,
    world_R_frame: FloatArray,
) -> CrossSections:
    """:func:`map_sections` of circles and ellipses (samples at ``_RING`` angles)."""
    sec = model.sections
    n = sec.n_sections
    # Half-step angles, off 0 and pi.
    theta = (np.arange(_RING) + 0.5) * (2.0 * np.pi / _RING)
    index = np.broadcast_to(np.arange(n)[:, None], (n, _RING))
    rho = sec.radius_at(index, np.broadcast_to(theta, (n, _RING)))
    x, y = rho * np.cos(theta), rho * np.sin(theta)
    u, v = z.in_planes(
        model.directrix, model.frames[:, :, 1:], x, y, centres, world_R_frame[:, :, 1:]
    )
    weight = np.ones(x.shape)
    try:
        linear = _local_maps(*_gram_inverse(x, y, weight), u, v)
    except _Fold as fold:
        raise _fold_error(fold.args[0]) from None
    new = linear_image(sec, linear)
    size = np.maximum(np.abs(x).max(axis=1), np.abs(y).max(axis=1))
    rows = _non_linear_rows(linear, x, y, u, v, weight, size)
    if len(rows) == 0:
        return new
    if len(rows) < n:
        u, v = u[rows], v[rows]
    bound = new.radius_at(np.broadcast_to(rows[:, None], u.shape), np.arctan2(v, u))
    factor = np.ones(n)
    factor[rows] = np.maximum((np.sqrt(u * u + v * v) / bound).max(axis=1), 1.0)
    return new if (factor == 1.0).all() else new.scaled(factor)


@dataclass(frozen=True)
class _SplineSamples:
    """The samples of spline sections (module notes), ``n`` sections of ``m``.

    Attributes
    ----------
    x, y : array, shape (n, m)
        Vertices; padding (beyond a loop's pieces) is zero.
    weight : array, shape (n, m)
        1 for a vertex, 0 for padding.
    xw, yw, gram_inv : array, shape (n, m), (n, m), (n, 2, 2)
        :func:`_gram_inverse` of the vertices.
    size : array, shape (n,)
        Largest vertex coordinate of each section, [m].
    columns : array, shape (2, 2 m, n)
        ``x`` then ``y`` of the vertices then the pieces' middles, samples along
        axis 1 and sections along axis 2.
    weight_columns : array, shape (2 m, n)
        Their weights.
    """

    x: FloatArray
    y: FloatArray
    weight: FloatArray
    xw: FloatArray
    yw: FloatArray
    gram_inv: FloatArray
    size: FloatArray
    columns: FloatArray
    weight_columns: FloatArray

    @classmethod
    def of(cls, sec: SplineSections) -> _SplineSamples:
        """Return the samples of ``sec``."""
        m = sec.coefs.shape[1]
        x, y = (np.array(sec.coefs[:, :, 0, axis]) for axis in (0, 1))
        weight = (np.arange(m) < sec.n_pieces[:, None]).astype(np.float64)
        h = 0.5 * np.diff(sec.breaks, axis=1)
        columns = np.empty((2, 2 * m, sec.n_sections))
        for axis in (0, 1):
            a0, a1, a2, a3 = (sec.coefs[:, :, d, axis] for d in range(4))
            columns[axis, :m] = a0.T
            columns[axis, m:] = (a0 + h * (a1 + h * (a2 + h * a3))).T
        return cls(
            x,
            y,
            weight,
            *_gram_inverse(x, y, weight),
            np.maximum(np.abs(x).max(axis=1), np.abs(y).max(axis=1)),
            columns,
            np.concatenate((weight.T, weight.T)),
        )


_SAMPLES: weakref.WeakKeyDictionary[SplineSections, _SplineSamples] = (
    weakref.WeakKeyDictionary()
)


def _spline_samples(sec: SplineSections) -> _SplineSamples:
    """:class:`_SplineSamples` of ``sec``, made once while ``sec`` lives."""
    found = _SAMPLES.get(sec)
    if found is None:
        found = _SAMPLES[sec] = _SplineSamples.of(sec)
    return found


def _map_spline_block(
    model: GeneralizedCylinder,
    z: ThinPlateSpline,
    centres: FloatArray,
    world_R_frame: FloatArray,
    part: slice,
    curved: bool,
) -> tuple[FloatArray, FloatArray]:
    """Local maps (r, 2, 2) and enlargements (r,) of the spline sections ``part``.

    With ``curved`` the middles are mapped with the vertices (every section
    will need them). ``*_t`` arrays have samples along axis 0 and sections
    along axis 1.
    """
    sec = model.sections
    assert isinstance(sec, SplineSections)
    samples = _spline_samples(sec)
    m = samples.x.shape[1]
    x, y, weight = samples.x[part], samples.y[part], samples.weight[part]
    r = len(x)
    origin, axes = model.directrix[part], model.frames[part, :, 1:]
    centre, new_axes = centres[part], world_R_frame[part, :, 1:]
    xt, yt = samples.columns[:, : 2 * m if curved else m, part]
    u_t, v_t = z.in_planes_columns(origin, axes, xt, yt, centre, new_axes)
    u, v = np.ascontiguousarray(u_t[:m].T), np.ascontiguousarray(v_t[:m].T)
    linear = _local_maps(
        samples.xw[part], samples.yw[part], samples.gram_inv[part], u, v
    )
    rows = _non_linear_rows(linear, x, y, u, v, weight, samples.size[part])
    factor = np.ones(r)
    if len(rows) == 0:
        return linear, factor
    pick = slice(None) if len(rows) == r else rows
    w_t = samples.weight_columns[:, part][:, pick]
    if curved:
        u_t, v_t = u_t[:, pick], v_t[:, pick]
    else:
        xt, yt = samples.columns[:, m:, part][:, :, pick]
        mu_t, mv_t = z.in_planes_columns(
            origin[pick], axes[pick], xt, yt, centre[pick], new_axes[pick]
        )
        u_t = np.concatenate((u_t[:, pick], mu_t))
        v_t = np.concatenate((v_t[:, pick], mv_t))
    # The new loop is A times the old one, so a sample w lies as far out of it
    # as A^-1 w lies out of the old loop: the old loop's (uniform, fast) table
    # answers, exactly.
    inv = np.linalg.inv(linear[pick])
    u_t, v_t = (
        inv[:, 0, 0] * u_t + inv[:, 0, 1] * v_t,
        inv[:, 1, 0] * u_t + inv[:, 1, 1] * v_t,
    )
    real = w_t > 0.0
    if not real.all():
        # Padding samples (weight 0) take the direction of a real one.
        some = np.argmax(real, axis=0)[None, :]
        u_t = np.where(real, u_t, np.take_along_axis(u_t, some, axis=0))
        v_t = np.where(real, v_t, np.take_along_axis(v_t, some, axis=0))
    index = np.arange(part.start, part.start + r)[pick]
    bound = sec.radius_toward(index[None, :], u_t, v_t)
    reach = np.sqrt(u_t * u_t + v_t * v_t)
    factor[rows] = np.maximum((w_t * reach / bound).max(axis=0), 1.0)
    return linear, factor


def _map_splines(
    model: GeneralizedCylinder,
    z: ThinPlateSpline,
    centres: FloatArray,
    world_R_frame: FloatArray,
) -> SplineSections:
    """:func:`map_sections` of splines, in blocks of sections."""
    sec = model.sections
    assert isinstance(sec, SplineSections)
    n, m = sec.coefs.shape[:2]
    curved = bool(np.abs(z.weights).max(initial=0.0) > _AFFINE)
    linear = np.empty((n, 2, 2))
    factor = np.empty(n)
    block = max(1, _BLOCK_SAMPLES // (2 * m))
    for lo in range(0, n, block):
        part = slice(lo, min(lo + block, n))
        try:
            linear[part], factor[part] = _map_spline_block(
                model, z, centres, world_R_frame, part, curved
            )
        except _Fold as fold:
            raise _fold_error(lo + fold.args[0]) from None
    return sec.transformed(linear, None if (factor == 1.0).all() else factor)


def map_sections(
    model: GeneralizedCylinder,
    z: ThinPlateSpline,
    centres: FloatArray,
    world_R_frame: FloatArray,
) -> CrossSections:
    """Sections of the model mapped by ``z`` into the new frames (module notes).

    Boundary samples are mapped and projected into the new section planes;
    each section becomes the exact image of its least-squares 2x2 map of the
    samples, enlarged where needed to enclose them (and, for splines, the
    mapped middles of their pieces).
    """
    if isinstance(model.sections, SplineSections):
        return _map_splines(model, z, centres, world_R_frame)
    return _map_rings(model, z, centres, world_R_frame)
