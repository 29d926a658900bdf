"""The 3-D thin-plate-spline map of paper eq. 11.

Notation: ``L`` landmarks move from ``source`` to ``target``, both ``(L, 3)`` in
[m]. The map is ``z(x) = S(x) + b + A x~ + sum_n w_n phi(|x~ - p~_n|)`` with the
3-D kernel ``phi(r) = -r``, ``S`` the landmarks' similarity
(:mod:`tlgc.similarity`) and ``x~ = (x - centre) / spread`` coordinates centred
on and scaled by the source landmarks; ``lambda`` is added to the kernel
diagonal. The TPS part is fitted to what ``S`` leaves over, in minimum norm, so
with fewer than four (or coplanar) landmarks the affine part is the smallest
change that meets them.

The image of a model's sections under ``z`` is :mod:`tlgc._tps_sections`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial.distance import cdist

from tlgc import _checks
from tlgc.similarity import Similarity, similarity_from_landmarks

FloatArray = npt.NDArray[np.float64]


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
        # Samples along axis 0 and planes along axis 1: every numpy loop runs
        # along the (many) planes.
        u, v = self.in_planes_columns(
            origin,
            axes,
            np.ascontiguousarray(x.T),
            np.ascontiguousarray(y.T),
            centre,
            new_axes,
        )
        return np.ascontiguousarray(u.T), np.ascontiguousarray(v.T)

    def in_planes_columns(
        self,
        origin: FloatArray,
        axes: FloatArray,
        xt: FloatArray,
        yt: FloatArray,
        centre: FloatArray,
        new_axes: FloatArray,
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`in_planes` with samples along axis 0, planes along axis 1.

        ``xt``, ``yt`` and the ``u``, ``v`` returned have shape (m, r); the
        numbers are those of :meth:`in_planes`, to the bit.
        """
        sim = self.similarity
        # z(p) = p L + shift - sum_n w_n |(p - centre) / spread - p_n| (row vectors).
        a = self.affine[1:] / self.spread
        lin = sim.scale * sim.rotation.T + a
        shift = sim.translation + self.affine[0] - self.centre @ a
        base = origin @ lin + shift - centre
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
        scaled = np.empty((3, *xt.shape))
        for k in range(3):
            coord = scaled[k]
            np.multiply(xt, a1[:, k], out=coord)
            coord += yt * a2[:, k]
            coord += q[:, k]
        diff = np.empty_like(scaled)
        t = np.empty_like(xt)
        d2 = np.empty_like(xt)
        for n, p in enumerate(self.source):
            np.subtract(scaled, p[:, None, None], out=diff)
            np.square(diff, out=diff)
            np.add(diff[0], diff[1], out=d2)
            d2 += diff[2]
            np.sqrt(d2, out=d2)
            np.multiply(d2, wu[:, n], out=t)
            u -= t
            np.multiply(d2, wv[:, n], out=t)
            v -= t
        return u, v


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
