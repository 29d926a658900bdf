"""The methods compared, each as ``learn(demo_set) -> fitted`` and
``reproduce(fitted, start) -> path (K, 3)``.

Time is the sample index scaled to [0, 1] for every time-based baseline (the
paper's data has no time stamps); every method learns from and is judged on the
same trimmed samples, and returns one point per sample. The formulations,
stated exactly (see ``benchmarks/README.md``):

* TLGC: ``tlgc.encode(raw, cross_section=..., trim=...)`` (the paper's pipeline,
  frames and sections on the full length, then trimmed) and
  ``tlgc.reproduce(model, start, strategy=...)``; a start outside the first
  cross-section is moved onto its boundary (``outside="clamp"``), and counted.
* DMP: ``movement_primitives.dmp.DMP`` (Ijspeert et al. 2013 transformation
  system, library defaults ``alpha_y = 25``, ``beta_y = 6.25``, no smooth scaling,
  ``tau = 1``, ``dt = 1 / (K - 1)``, ``n_weights_per_dim`` = the setting).
  Multi-demonstration fit: the forcing-term targets of every demonstration (the
  library's ``determine_forces``, each with its own start and goal) are regressed
  jointly by least squares on the library's design matrix; on the common time
  grid that is the mean of the per-demonstration weights. Goal: the demos' mean
  end point; start: the given start; ``open_loop()``.
* ProMP: ``movement_primitives.promp.ProMP(3, n_weights_per_dim)`` learnt by its
  ``imitate`` (EM over all demonstrations), then
  ``condition_position(start, t=0)`` (exact, zero observation covariance); the
  reproduction is the conditioned mean trajectory.
* GMM/GMR: a GMM over ``(t, x, y, z)`` of all samples, fitted by
  scikit-learn's ``GaussianMixture`` (full covariances, k-means initialisation,
  fixed seed) and handed to ``gmr.GMM``, whose ``predict`` conditions on ``t``:
  one mean path ``mu(t)`` for every start. GMR cannot start from a given point;
  the modification used here adds the start offset ``p0 - mu(0)`` blended out
  with a minimum-jerk weight ``1 - (10 t^3 - 15 t^4 + 6 t^5)``, so the path starts
  at ``p0`` and ends on ``mu(1)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

import tlgc
from benchmarks.compare.datasets import DemoSet

FloatArray = npt.NDArray[np.float64]

INSTALL = "pip install -e '.[baselines]'  (or ./benchmarks/run)"
#: Seed of every stochastic fit (the GMM's initialisation).
SEED = 0
#: ProMP also runs with these basis functions on every set (beside the set's).
PROMP_SETTINGS = (10, 20)


def require_baselines() -> None:
    """Import the baselines' packages, or raise ImportError with the install command."""
    try:
        import gmr  # noqa: F401
        import movement_primitives  # noqa: F401
        import pytransform3d  # noqa: F401  (movement_primitives imports it)
        import sklearn  # noqa: F401
    except ImportError as exc:
        raise ImportError(
            f"the baselines extra is not installed ({exc.name} is missing): {INSTALL}"
        ) from exc


@dataclass(frozen=True)
class Method:
    """One method at one setting.

    Attributes
    ----------
    family : {"TLGC", "DMP", "ProMP", "GMR"}
    setting : str
        Cross-section and strategy (TLGC) or the number of basis functions or
        components (baselines).
    learn, reproduce : callables
    """

    family: str
    setting: str
    learn: Callable[[DemoSet], Any]
    reproduce: Callable[[Any, FloatArray], FloatArray]

    @property
    def name(self) -> str:
        return f"{self.family} {self.setting}"


def _times(n_points: int) -> FloatArray:
    return np.linspace(0.0, 1.0, n_points)


# TLGC -----------------------------------------------------------------------------


@dataclass
class _TLGCFit:
    model: tlgc.GeneralizedCylinder
    strategy: str
    correspondence: str
    clamped: int = 0


def tlgc_method(cross_section: str, strategy: str, correspondence: str) -> Method:
    """TLGC with one cross-section type, strategy and correspondence."""

    def learn(demo_set: DemoSet) -> _TLGCFit:
        model = tlgc.encode(
            demo_set.raw,
            cross_section=cross_section,  # type: ignore[arg-type]
            trim=demo_set.trim,
        )
        if correspondence == "demos":
            # What the first reproduction computes once per model (its start
            # hull and blend factors): part of learning, timed with it.
            tlgc.correspondence.shrink(model)
        return _TLGCFit(model, strategy, correspondence)

    def reproduce(fit: _TLGCFit, start: FloatArray) -> FloatArray:
        kwargs: dict[str, Any] = {
            "strategy": fit.strategy,
            "correspondence": fit.correspondence,
        }
        try:
            return tlgc.reproduce(fit.model, start, **kwargs)
        except tlgc.InvalidInput:
            fit.clamped += 1
            return tlgc.reproduce(fit.model, start, outside="clamp", **kwargs)

    return Method(
        "TLGC", f"{cross_section} {strategy} {correspondence}", learn, reproduce
    )


# DMP ------------------------------------------------------------------------------


def dmp_method(n_weights: int) -> Method:
    """Multi-demonstration DMP from movement_primitives (see the module notes)."""

    def learn(demo_set: DemoSet) -> Any:
        from movement_primitives.dmp import DMP
        from movement_primitives.dmp._dmp import determine_forces

        demos = demo_set.demos
        n_points = demos.shape[1]
        times = _times(n_points)
        dmp = DMP(
            n_dims=3,
            execution_time=1.0,
            dt=1.0 / (n_points - 1),
            n_weights_per_dim=n_weights,
        )
        forces = [
            determine_forces(
                times,
                demo,
                dmp.alpha_y,
                dmp.beta_y,
                dmp.forcing_term.alpha_z,
                False,  # allow_final_velocity
            )[0]
            for demo in demos
        ]
        design = dmp.forcing_term.design_matrix(times)  # (n_weights, K)
        lhs = np.tile(design.T, (len(demos), 1))  # (n K, n_weights)
        rhs = np.concatenate(forces)  # (n K, 3)
        weights = np.linalg.lstsq(lhs, rhs, rcond=None)[0].T  # (3, n_weights)
        dmp.forcing_term.weights_[:, :] = weights
        dmp.configure(start_y=demos[0, 0], goal_y=demos[:, -1].mean(axis=0))
        return dmp

    def reproduce(dmp: Any, start: FloatArray) -> FloatArray:
        dmp.reset()
        dmp.configure(start_y=np.array(start, dtype=np.float64))
        _, path = dmp.open_loop()
        return np.asarray(path, dtype=np.float64)

    return Method("DMP", f"{n_weights} bf", learn, reproduce)


# ProMP ----------------------------------------------------------------------------


@dataclass
class _ProMPFit:
    promp: Any
    n_points: int
    times: FloatArray = field(repr=False, default_factory=lambda: np.zeros(0))


def promp_method(n_weights: int) -> Method:
    """ProMP from movement_primitives conditioned on the start."""

    def learn(demo_set: DemoSet) -> _ProMPFit:
        from movement_primitives.promp import ProMP

        demos = demo_set.demos
        n_points = demos.shape[1]
        promp = ProMP(n_dims=3, n_weights_per_dim=n_weights)
        # ProMP normalises the time arrays in place: hand it copies.
        promp.imitate(np.tile(_times(n_points), (len(demos), 1)), demos.copy())
        return _ProMPFit(promp, n_points)

    def reproduce(fit: _ProMPFit, start: FloatArray) -> FloatArray:
        conditioned = fit.promp.condition_position(
            np.array(start, dtype=np.float64), t=0.0, t_max=1.0
        )
        return np.asarray(
            conditioned.mean_trajectory(_times(fit.n_points)), dtype=np.float64
        )

    return Method("ProMP", f"{n_weights} bf", learn, reproduce)


# GMM/GMR --------------------------------------------------------------------------


@dataclass
class _GMRFit:
    gmm: Any
    times: FloatArray  # (K,)
    blend: FloatArray  # (K,): weight of the start offset


def gmr_oas_method(n_components: int) -> Method:
    """Unmodified GMR: gmr's own EM with oracle-approximating shrinkage, one path."""

    def learn(demo_set: DemoSet) -> _GMRFit:
        from gmr import GMM

        demos = demo_set.demos
        times = _times(demos.shape[1])
        samples = np.concatenate([np.column_stack((times, demo)) for demo in demos])
        gmm = GMM(n_components, random_state=SEED).from_samples(
            samples, oracle_approximating_shrinkage=True
        )
        return _GMRFit(gmm, times, np.zeros_like(times))

    def reproduce(fit: _GMRFit, start: FloatArray) -> FloatArray:
        return np.asarray(
            fit.gmm.predict(np.array([0]), fit.times[:, None]), dtype=np.float64
        )

    return Method("GMR", f"{n_components} comp OAS", learn, reproduce)


def gmr_method(n_components: int) -> Method:
    """GMM (scikit-learn EM) / GMR (gmr) with the start-offset modification."""

    def learn(demo_set: DemoSet) -> _GMRFit:
        from gmr import GMM
        from sklearn.mixture import GaussianMixture

        demos = demo_set.demos
        n_points = demos.shape[1]
        times = _times(n_points)
        samples = np.concatenate([np.column_stack((times, demo)) for demo in demos])
        mixture = GaussianMixture(
            n_components, covariance_type="full", random_state=SEED
        ).fit(samples)
        gmm = GMM(
            n_components,
            priors=mixture.weights_,
            means=mixture.means_,
            covariances=mixture.covariances_,
            random_state=SEED,
        )
        jerk = 10 * times**3 - 15 * times**4 + 6 * times**5
        return _GMRFit(gmm, times, 1.0 - jerk)

    def reproduce(fit: _GMRFit, start: FloatArray) -> FloatArray:
        # The regression does not depend on the start (it could be cached); it is
        # redone here because it is GMR's cost of producing a trajectory.
        mean_path = np.asarray(
            fit.gmm.predict(np.array([0]), fit.times[:, None]), dtype=np.float64
        )
        offset = np.asarray(start, dtype=np.float64) - mean_path[0]
        return mean_path + fit.blend[:, None] * offset

    return Method("GMR", f"{n_components} comp", learn, reproduce)


def methods_for(settings: tuple[int, ...], *, baselines: bool = True) -> list[Method]:
    """Every method of the comparison on a set with these baseline settings."""
    out = [
        tlgc_method(kind, strategy, correspondence)
        for correspondence in tlgc.CORRESPONDENCES
        for kind in ("circle", "ellipse", "spline")
        for strategy in ("fixed", "convergent")
    ]
    if baselines:
        out += [dmp_method(k) for k in settings]
        out += [promp_method(k) for k in sorted({*settings, *PROMP_SETTINGS})]
        out += [gmr_method(k) for k in settings]
        out += [gmr_oas_method(k) for k in settings]
    return out
