"""The demonstrated orientations of the tool along the skill: a cone per sample.

Notation: ``F_i`` is section ``i``'s frame (``world_R_frame``, columns t, n, b) as
a quaternion, ``q_ji`` demo ``j``'s tool orientation at sample ``i`` (world), and
``l_ji = F_i^-1 q_ji`` the same in the section's frame. Quaternions are unit and
scalar-last ``(x, y, z, w)`` (:mod:`tlgc.quaternions`).

The model holds, per directrix sample, the mean ``m_i`` of the ``l_ji`` (the
chordal mean: the normalised sum once the signs agree, which is the rotation
closest to all of them in the Frobenius norm, Hartley et al. 2013) and the
*spread* ``sigma_i``: the largest geodesic angle of a demo from ``m_i``, enlarged
by ``margin`` and at least ``min_spread``. So the demonstrated orientations at
sample ``i`` are inside the cone (a ball in the rotation-vector space about
``m_i``)

    { F_i m_i exp(d) : |d| <= sigma_i }

Chosen over a principal-axes (anisotropic) cone because it does not depend on
how the tool's axes are named, needs one number per sample, and every demo lies
inside by construction; it is looser where the demos turned about one axis only.
Because ``m_i`` is expressed in the section frame, it moves with the frames when
the skill is generalized (a landmark that turns turns the tool).

Reproduction (:func:`tlgc.poses.reproduce_orientations`) keeps the start's offset
``d_0 = log(m_0^-1 F_0^-1 q_0)`` in direction and follows the position's strategy
in its ratio ``|d| / sigma``: ``q_i = F_i m_i exp(eta_i sigma_i d_0 / |d_0|)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from tlgc import quaternions as quat
from tlgc.exceptions import InvalidInput

FloatArray = npt.NDArray[np.float64]

#: Default enlargement of the cone, relative (as the sections' margin).
DEFAULT_SPREAD_MARGIN = 0.05
#: Default smallest cone, [rad] (1 degree): demos that all hold the same
#: orientation still leave a reproduction room for round-off.
DEFAULT_MIN_SPREAD = float(np.deg2rad(1.0))


@dataclass(frozen=True)
class OrientationTube:
    """The demonstrated tool orientations of a skill: a mean and a cone per sample.

    Attributes
    ----------
    mean : array, shape (n_points, 4)
        ``m_i``: the mean orientation at each directrix sample, in that
        sample's section frame (``frame_R_tool``), unit, scalar-last
        ``(x, y, z, w)``, sign-continuous along the skill.
    spread : array, shape (n_points,)
        ``sigma_i``: the cone's half-angle about ``m_i``, [rad], in ``(0, pi]``.
    demos : array, shape (n_demos, n_samples, 4)
        The aligned demonstrated orientations (world, ``x, y, z, w``), before
        trimming, like :attr:`GeneralizedCylinder.demos`.
    """

    mean: FloatArray
    spread: FloatArray
    demos: FloatArray

    def __post_init__(self) -> None:
        k = self.mean.shape[0]
        if self.mean.shape != (k, 4):
            raise InvalidInput(
                f"orientation mean must be (n_points, 4), got {self.mean.shape}"
            )
        if self.spread.shape != (k,):
            raise InvalidInput(
                f"orientation spread must be ({k},), got {self.spread.shape}"
            )
        if self.demos.ndim != 3 or self.demos.shape[2] != 4:
            raise InvalidInput(
                f"orientation demos must be (n_demos, n, 4), got {self.demos.shape}"
            )
        for name in ("mean", "spread", "demos"):
            arr = getattr(self, name)
            if not np.isfinite(arr).all():
                raise InvalidInput(f"orientation {name} must be finite")
        if not ((self.spread > 0.0) & (self.spread <= np.pi)).all():
            raise InvalidInput(
                f"orientation spread must lie in (0, pi], got "
                f"[{self.spread.min():.6g}, {self.spread.max():.6g}]"
            )
        for arr in (self.mean, self.spread, self.demos):
            arr.setflags(write=False)

    @property
    def n_points(self) -> int:
        """Number of directrix samples."""
        return int(self.mean.shape[0])

    def turned(self, turn: FloatArray) -> OrientationTube:
        """Return the tube whose demos turned with their frames (the mean stays).

        Parameters
        ----------
        turn : array, shape (n_samples, 3, 3)
            ``new_F_i old_F_i^T`` at each untrimmed sample.
        """
        q = quat.multiply(quat.from_matrix(turn)[None], self.demos)
        return OrientationTube(self.mean, self.spread, quat.continuous(q))


def frame_quaternions(world_R_frame: FloatArray) -> FloatArray:
    """Return the section frames ``(n, 3, 3)`` as sign-continuous quaternions (n, 4)."""
    out = quat.continuous(quat.from_matrix(world_R_frame), axis=0)
    out.setflags(write=False)
    return out


def fit_tube(
    aligned: FloatArray,
    world_R_frame: FloatArray,
    keep: slice,
    *,
    margin: float = DEFAULT_SPREAD_MARGIN,
    min_spread: float = DEFAULT_MIN_SPREAD,
) -> OrientationTube:
    """Fit the mean orientation and its cone at each kept sample.

    Parameters
    ----------
    aligned : array, shape (n_demos, n_samples, 4)
        Aligned, sign-continuous demonstrated orientations (world). Kept as the
        tube's ``demos`` (not copied, and made read-only): pass an array of
        your own.
    world_R_frame : array, shape (n_samples, 3, 3)
        The untrimmed section frames.
    keep : slice
        The kept samples.
    margin, min_spread : float
        Relative enlargement of every cone, and its smallest half-angle [rad].
    """
    # All demos at sample i share the frame F_i, and left multiplication by
    # F_i^-1 is linear and keeps inner products: the mean and the angles are
    # computed in the world, and only the mean is taken into the section frames.
    world = aligned[:, keep]
    # Every demo on demo 0's side, sample by sample, then the chordal mean: the
    # sum demo after demo (x + (-y) is x - y exactly).
    opposite = np.einsum("jic,ic->ji", world, world[0]) < 0.0
    total = np.array(world[0])
    for j in range(1, len(world)):
        if opposite[j].any():
            total += np.where(opposite[j][:, None], -world[j], world[j])
        else:
            total += world[j]
    norm = np.sqrt(np.einsum("ic,ic->i", total, total))
    if (norm <= 1e-9 * len(world)).any():
        i = int(np.argmax(norm <= 1e-9 * len(world)))
        raise InvalidInput(
            f"orientations have no mean at sample {i}: the demos' orientations "
            "there cancel out (opposite rotations)"
        )
    mean = total / norm[:, None]
    # The angle of unit q from unit m is 2 arccos |<q, m>|.
    cos_half = np.abs(np.einsum("jic,ic->ji", world, mean)).min(axis=0)
    angles = 2.0 * np.arccos(np.minimum(cos_half, 1.0))
    spread = np.minimum(np.maximum(angles * (1.0 + margin), min_spread), np.pi)
    local = quat.inverse_times(quat.from_matrix(world_R_frame[keep]), mean)
    quat.make_continuous(local, axis=0)
    return OrientationTube(local, spread, aligned)
