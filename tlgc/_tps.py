"""The 3-D thin-plate-spline map of paper eq. 11 and the image of a model's sections.

Notation: ``L`` landmarks move from ``source`` to ``target``, both ``(L, 3)`` in
[m]. The map is ``z(x) = S(x) + b + A x~ + sum_n w_n phi(|x~ - p~_n|)`` with the
3-D kernel ``phi(r) = -r``, ``S`` the landmarks' similarity
(:mod:`tlgc.similarity`) and ``x~ = (x - centre) / spread`` coordinates centred
on and scaled by the source landmarks; ``lambda`` is added to the kernel
diagonal. The TPS part is fitted to what ``S`` leaves over, in minimum norm, so
with fewer than four (or coplanar) landmarks the affine part is the smallest
change that meets them.

Sections: boundary samples ``(x, y)`` of section ``i`` (in its old (n, b) plane)
are mapped by ``z`` and projected onto the new plane, giving ``(u, v)``. The
least-squares 2x2 map ``A_i`` of ``(x, y) -> (u, v)`` decides the new section:
the exact image under ``A_i`` (a circle: the circle through the far end of the
image ellipse; an ellipse: the image ellipse; a spline: its pieces mapped
coefficient by coefficient), enlarged where needed to enclose every mapped
sample. A fold (``det A_i <= 0``) is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial.distance import cdist

from tlgc import _checks
from tlgc.cross_sections import (
    CircleSections,
    CrossSections,
    EllipseSections,
    SplineSections,
)
from tlgc.cylinder import GeneralizedCylinder
from tlgc.exceptions import InvalidInput
from tlgc.similarity import Similarity, similarity_from_landmarks

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

# Boundary samples per circle or ellipse for the TPS section map.
_RING = 12


@dataclass(frozen=True)
class ThinPlateSpline:
    """The 3-D TPS map ``z`` of :func:`thin_plate_spline` (module notation).

    Attributes
    ----------
    similarity : Similarity
        ``S``.
    centre : array, shape (3,)
        Centroid of the source landmarks, [m].
    spread : float
        RMS distance of the source landmarks from their centroid (1 for one
        landmark), [m]; coordinates are ``x~ = (x - centre) / spread``.
    source : array, shape (L, 3)
        Source landmarks in those coordinates.
    weights : array, shape (L, 3)
        Kernel weights ``w_n``, [m].
    affine : array, shape (4, 3)
        ``[b; A]`` acting on ``[1, x~]``, [m].
    """

    similarity: Similarity
    centre: FloatArray
    spread: float
    source: FloatArray
    weights: FloatArray
    affine: FloatArray

    def __call__(self, points: FloatArray) -> FloatArray:
        """Map points of shape (n, 3)."""
        x = (points - self.centre) / self.spread
        r = cdist(x, self.source)
        return np.asarray(
            self.similarity.apply(points)
            - r @ self.weights
            + self.affine[0]
            + x @ self.affine[1:],
            dtype=np.float64,
        )

    def in_planes(
        self,
        origin: FloatArray,
        axes: FloatArray,
        x: FloatArray,
        y: FloatArray,
        centre: FloatArray,
        new_axes: FloatArray,
    ) -> tuple[FloatArray, FloatArray]:
        """Map points given in planes and project them onto other planes.

        For plane ``i`` and sample ``j``: ``w = z(o_i + x_ij e1_i + y_ij e2_i) -
        c_i`` and ``(u_ij, v_ij) = (w . f1_i, w . f2_i)``, as :meth:`__call__`
        computes them (to round-off), without forming the points: the affine
        part of ``z`` is folded into a 2-D affine map per plane, and each kernel
        distance is summed coordinate by coordinate.

        Parameters
        ----------
        origin : array, shape (r, 3)
            ``o_i``, [m].
        axes : array, shape (r, 3, 2)
            Columns ``e1_i, e2_i`` (orthonormal).
        x, y : array, shape (r, m)
            Coordinates along them, [m].
        centre : array, shape (r, 3)
            ``c_i``, [m].
        new_axes : array, shape (r, 3, 2)
            Columns ``f1_i, f2_i``.

        Returns
        -------
        u, v : array, shape (r, m)
            [m].
        """
        sim = self.similarity
        # z(p) = p L + shift - sum_n w_n |(p - centre) / spread - p_n| (row vectors).
        a = self.affine[1:] / self.spread
        lin = sim.scale * sim.rotation.T + a
        shift = sim.translation + self.affine[0] - self.centre @ a
        base = origin @ lin + shift - centre
        # Samples along axis 0 and planes along axis 1: every numpy loop runs
        # along the (many) planes.
        xt, yt = np.ascontiguousarray(x.T), np.ascontiguousarray(y.T)
        out = []
        for k in range(2):
            f = new_axes[:, :, k]
            g = f @ lin.T
            plane = (axes[:, :, 0] * g).sum(axis=1) * xt
            plane += (axes[:, :, 1] * g).sum(axis=1) * yt
            plane += (base * f).sum(axis=1)
            out.append(plane)
        u, v = out
        wu = new_axes[:, :, 0] @ self.weights.T  # (r, L)
        wv = new_axes[:, :, 1] @ self.weights.T
        q = (origin - self.centre) / self.spread
        a1 = axes[:, :, 0] / self.spread
        a2 = axes[:, :, 1] / self.spread
        # The samples in the landmarks' coordinates, once for every landmark.
        scaled = []
        for k in range(3):
            coord = xt * a1[:, k]
            coord += yt * a2[:, k]
            coord += q[:, k]
            scaled.append(coord)
        t = np.empty_like(xt)
        d2 = np.empty_like(xt)
        for n, p in enumerate(self.source):
            for k in range(3):
                np.subtract(scaled[k], p[k], out=t if k else d2)
                if k:
                    np.square(t, out=t)
                    d2 += t
                else:
                    np.square(d2, out=d2)
            np.sqrt(d2, out=d2)
            np.multiply(d2, wu[:, n], out=t)
            u -= t
            np.multiply(d2, wv[:, n], out=t)
            v -= t
        return np.ascontiguousarray(u.T), np.ascontiguousarray(v.T)


def thin_plate_spline(
    source: npt.ArrayLike, target: npt.ArrayLike, regularization: float = 0.0
) -> ThinPlateSpline:
    """Fit the TPS map taking ``source`` to ``target`` (eq. 11; module notation).

    Parameters
    ----------
    source, target : array-like, shape (L, 3)
        Landmarks, [m]; distinct, ``L >= 1``.
    regularization : float
        ``lambda >= 0`` [m], added to the kernel matrix's diagonal. ``0``
        interpolates the landmarks.

    Returns
    -------
    ThinPlateSpline

    Raises
    ------
    InvalidInput
        Mismatched or non-finite landmarks, duplicated ones, a negative
        ``regularization``.
    """
    src, tgt = _checks.as_landmarks(source, target)
    lam = _checks.check_scalar(regularization, "regularization", low=0.0)
    sim = similarity_from_landmarks(src, tgt)
    centre = src.mean(axis=0)
    spread = float(np.sqrt(((src - centre) ** 2).sum(axis=1).mean())) or 1.0
    x = (src - centre) / spread
    n = len(x)
    system = np.zeros((n + 4, n + 4))
    system[:n, :n] = -np.linalg.norm(x[:, None] - x[None], axis=2) + (
        lam / spread
    ) * np.eye(n)
    system[:n, n] = system[n, :n] = 1.0
    system[:n, n + 1 :] = x
    system[n + 1 :, :n] = x.T
    rhs = np.zeros((n + 4, 3))
    rhs[:n] = tgt - sim.apply(src)
    # Minimum norm: the null space is the affine part that the landmarks leave
    # free (fewer than four, or coplanar), and centring keeps b out of it.
    sol = np.linalg.lstsq(system, rhs, rcond=1e-12)[0]
    return ThinPlateSpline(
        sim,
        centre,
        spread,
        x,
        np.array(sol[:n], dtype=np.float64),
        np.array(sol[n:], dtype=np.float64),
    )


def linear_image(sections: CrossSections, linear: FloatArray) -> CrossSections:
    """Return the exact image of each section under its 2x2 map (det > 0).

    A circle becomes the circle through the far end of its image ellipse; an
    ellipse ``Rot(phi) diag(a, b)`` becomes the ellipse of the SVD of
    ``A Rot(phi) diag(a, b)``; a spline's pieces are mapped coefficient by
    coefficient (:meth:`SplineSections.transformed`).
    """
    if isinstance(sections, CircleSections):
        a, b = linear[:, 0, 0], linear[:, 0, 1]
        c, d = linear[:, 1, 0], linear[:, 1, 1]
        top = 0.5 * (np.hypot(a + d, c - b) + np.hypot(a - d, b + c))  # sigma_1
        return CircleSections(sections.radii * top)
    if isinstance(sections, EllipseSections):
        ca, sa = np.cos(sections.angle), np.sin(sections.angle)
        axes = np.stack((np.stack((ca, -sa), 1), np.stack((sa, ca), 1)), 1)
        u, sv, _ = np.linalg.svd(linear @ (axes * sections.semi_axes[:, None, :]))
        return EllipseSections(sv, np.arctan2(u[:, 1, 0], u[:, 0, 0]))
    if not isinstance(sections, SplineSections):
        raise InvalidInput(f"cannot map sections of kind {sections.kind!r}")
    return sections.transformed(linear)


def _boundary_samples(
    sections: CrossSections, middles: bool = False
) -> tuple[FloatArray, FloatArray]:
    """Local boundary samples (n, m, 2) and their weights (n, m) (0: padding).

    ``_RING`` angles for circles and ellipses; a spline's vertices (its pieces'
    starts), or with ``middles`` its pieces' middles.
    """
    n = sections.n_sections
    if isinstance(sections, SplineSections):
        pieces = np.arange(sections.coefs.shape[1]) < sections.n_pieces[:, None]
        if not middles:
            return np.array(sections.coefs[:, :, 0]), pieces.astype(np.float64)
        h = 0.5 * np.diff(sections.breaks, axis=1)
        local = np.empty((*sections.coefs.shape[:2], 2))
        for axis in (0, 1):
            a0, a1, a2, a3 = (sections.coefs[:, :, d, axis] for d in range(4))
            local[..., axis] = a0 + h * (a1 + h * (a2 + h * a3))
        return local, pieces.astype(np.float64)
    # Half-step angles, off 0 and pi.
    theta = (np.arange(_RING) + 0.5) * (2.0 * np.pi / _RING)
    index = np.broadcast_to(np.arange(n)[:, None], (n, _RING))
    rho = sections.radius_at(index, np.broadcast_to(theta, (n, _RING)))
    local = np.stack((rho * np.cos(theta), rho * np.sin(theta)), axis=-1)
    return local, np.ones((n, _RING))


def _mapped(
    model: GeneralizedCylinder,
    z: ThinPlateSpline,
    centres: FloatArray,
    world_R_frame: FloatArray,
    rows: IntArray,
    local: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Map local samples (r, m, 2) of sections ``rows``; new local (u, v), (r, m)."""
    return z.in_planes(
        model.directrix[rows],
        model.frames[rows, :, 1:],
        local[..., 0],
        local[..., 1],
        centres[rows],
        world_R_frame[rows, :, 1:],
    )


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
    sec = model.sections
    n = sec.n_sections
    local, weight = _boundary_samples(sec)
    every = np.arange(n)
    u, v = _mapped(model, z, centres, world_R_frame, every, local)
    x, y = local[..., 0], local[..., 1]
    xw, yw = x * weight, y * weight
    gram = np.stack(
        (
            np.stack(((xw * x).sum(1), (xw * y).sum(1)), 1),
            np.stack(((yw * x).sum(1), (yw * y).sum(1)), 1),
        ),
        1,
    )
    cross = np.stack(
        (
            np.stack(((u * xw).sum(1), (u * yw).sum(1)), 1),
            np.stack(((v * xw).sum(1), (v * yw).sum(1)), 1),
        ),
        1,
    )
    linear = cross @ np.linalg.inv(gram)
    det = linear[:, 0, 0] * linear[:, 1, 1] - linear[:, 0, 1] * linear[:, 1, 0]
    if (det <= 0.0).any():
        i = int(np.argmax(det <= 0.0))
        raise InvalidInput(
            f"target: the TPS map folds the cylinder at section {i} (its local "
            "map has a non-positive determinant); move the landmarks less, add "
            "regularization, or use method='lte'"
        )
    new = linear_image(sec, linear)
    # Where the map is linear at the section's scale (a similarity, an affine
    # TPS) the image is exact; elsewhere the samples decide the enlargement.
    lin_u = linear[:, 0, 0, None] * x + linear[:, 0, 1, None] * y
    lin_v = linear[:, 1, 0, None] * x + linear[:, 1, 1, None] * y
    miss = (np.sqrt((u - lin_u) ** 2 + (v - lin_v) ** 2) * weight).max(axis=1)
    rows = np.flatnonzero(miss > 1e-9 * np.abs(local).max(axis=(1, 2)))
    if len(rows) == 0:
        return new
    every_row = len(rows) == n
    if not every_row:
        u, v, weight = u[rows], v[rows], weight[rows]
    if isinstance(sec, SplineSections):
        mid, mid_weight = _boundary_samples(sec, middles=True)
        mu, mv = _mapped(
            model, z, centres, world_R_frame, rows, mid if every_row else mid[rows]
        )
        u, v = np.hstack((u, mu)), np.hstack((v, mv))
        weight = np.hstack((weight, mid_weight if every_row else mid_weight[rows]))
        # The new loop is A times the old one, so a sample w lies as far out
        # of it as A^-1 w lies out of the old loop: the old loop's (uniform,
        # fast) table answers, exactly.
        inv = np.linalg.inv(linear if every_row else linear[rows])
        u, v = (
            inv[:, 0, 0, None] * u + inv[:, 0, 1, None] * v,
            inv[:, 1, 0, None] * u + inv[:, 1, 1, None] * v,
        )
    real = weight > 0.0
    if not real.all():
        # Padding samples (weight 0) take the direction of a real one.
        some = np.argmax(real, axis=1)[:, None]
        u = np.where(real, u, np.take_along_axis(u, some, axis=1))
        v = np.where(real, v, np.take_along_axis(v, some, axis=1))
    index = np.broadcast_to(rows[:, None], u.shape)
    if isinstance(sec, SplineSections):
        bound = sec.radius_toward(index, u, v)
    else:
        bound = new.radius_at(index, np.arctan2(v, u))
    factor = np.ones(n)
    reach = np.sqrt(u * u + v * v)
    factor[rows] = np.maximum((weight * reach / bound).max(axis=1), 1.0)
    return new if (factor == 1.0).all() else new.scaled(factor)
