"""How far a blend of the demonstrations may reach: the factors of ``"demos"``.

Notation: ``X_j[i]`` is demonstration ``j``'s kept sample ``i``, ``c_i`` their
mean (the directrix), ``w`` convex weights (``n`` of them), ``v = w X[i] - c_i``
the blend's offset from the directrix. :mod:`tlgc.correspondence` puts the
reproduction's point ``i`` at

    c_i + s_i lambda(w)^{p_i} v,        lambda(w) = (|w|^2 - 1/n) / (1 - 1/n),

``lambda`` 1 at every demonstration (``w = e_j``) and 0 at the mean (where
``v = 0``). Two factors draw the blends towards the directrix where the
cylinder is not convex enough to hold them (a spline section is concave
between the demonstrations' crossings; a bend folds the sections):

* the *pull* ``p_i >= 0`` shrinks a blend the more the farther its weights
  are from a single demonstration, and never moves a demonstration itself;
* the *squeeze* ``s_i`` in ``[0, 1]`` shrinks every blend alike, the
  demonstrations too. It is needed only where the demonstrations' samples lie
  far apart along the skill (phase): there the segment from a demonstration's
  sample to ``c_i`` can leave the cylinder and come back, so the blends next
  to the demonstration cannot be shrunk continuously into the cylinder without
  moving the demonstration as well.

On most samples ``p_i = 0`` and ``s_i = 1``; the factor is smooth in ``w``.

Both are fitted on *probe weights* (:func:`tlgc._probes.probe_weights`: a
grid on the simplex without its vertices and centre, weights next to each
vertex, and weights along each edge) at every :data:`STRIDE`-th sample, where
the coarse ones find a probe point near the boundary. A probe point of ratio
``r > 1 - MARGIN / 2`` (:func:`tlgc._section_ratio.ratios`, the membership
ratio of :func:`tlgc.contains`) asks to be brought to ``(1 - MARGIN) / r`` of its
offset, which the radial scaling about ``c_i`` nearly gives, and the pull is
raised until every shrunk probe point is within ``1 - MARGIN / 2`` (a few
rounds). Where a row is pulled, the blends next to a demonstration sweep the
segment from it towards ``c_i`` as the weights leave it (``lambda^p`` falls
continuously from 1), so the squeeze is capped where that segment leaves the
cylinder (the fold): at the largest level, on a grid of :data:`_STEP`, below
which the segments of every demonstration are within the bound. Where some
probe point or demonstration is still outside, the squeeze takes the largest
level on that grid for which all of them are within it.
The factors then take the most shrinking value within a stride and follow the
skill's upper envelope (:func:`tlgc.fit.upper_envelope`), so that they never
shrink less than a sample asked; checks of the smoothed factors squeeze the
samples that still fail (a few times: a squeeze that holds a sample need not
hold its neighbour at a value between theirs, the ratio need not grow with the
offset). The margin covers the weights between the probe weights and the
samples between the strides, except where the cylinder folds: every squeezed
sample is checked after the fit at denser weights next to the demonstrations
(:func:`tlgc._probes.check_weights`), and squeezed further where one is not
within the margin (:func:`_folds_checked`). The tests check other weights with
:func:`tlgc.contains`.

The cylinder is fitted to the demonstrations' crossings of the section planes,
not to their samples, so a demonstration's own sample can lie outside (where
it bends sharply between two planes, or the sections fold), or so near the
boundary that the blends next to it leave: every such sample joins the fitted
ones (:func:`_demo_samples_near_the_boundary`), whose probe points are held
within the margin, and whose squeeze draws a sample outside, and the blends
next to it, in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from tlgc import _section_planes, _section_ratio, _similar
from tlgc._probes import check_weights, concentration, probe_weights
from tlgc.cylinder import GeneralizedCylinder
from tlgc.fit import smoothing_half_width, upper_envelope

__all__ = [
    "MARGIN",
    "STRIDE",
    "Factors",
    "concentration",
    "demo_pairs",
    "factors",
    "probe_weights",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

#: Relative margin of the ratio a shrunk probe point is brought to.
MARGIN = 0.03
#: Samples between two whose probe points are computed.
STRIDE = 4
# Rows whose coarse probe points all have ratios below 1 - _SCREEN are not
# tested further.
_SCREEN = 0.1
# Pulls and deficits below this are round-off of the smoothing.
_ROUND_OFF = 1e-12
# Rounds of raising the pull; checks of the smoothed factors; the squeeze's
# grid, and its levels largest first.
_ROUNDS = 4
_CHECKS = 8
_STEP = 0.02
_LEVELS = 1.0 - _STEP * np.arange(1, round(1.0 / _STEP) + 1)


@dataclass(frozen=True)
class Factors:
    """The pull ``p`` and the squeeze ``s`` of every sample (module notes).

    Attributes
    ----------
    pull : array, shape (n_points,)
        ``p_i >= 0``.
    squeeze : array, shape (n_points,)
        ``s_i`` in ``[0, 1]``.
    """

    pull: FloatArray
    squeeze: FloatArray


def factors(model: GeneralizedCylinder) -> Factors:
    """Return the :class:`Factors` of ``model`` (cached on it).

    A similar copy of a model (:mod:`tlgc._similar`: a skill generalized by a
    similarity) takes its original's, computed there if need be.
    """
    cached = model._cache.get("blend_factors")
    if isinstance(cached, Factors):
        return cached
    source = _similar.original(model)
    if source is not None:
        # A similar copy: the same ratios, the same factors.
        model._cache["blend_factors"] = shared = factors(source)
        return shared
    demos = model.trimmed_demos
    n, k = demos.shape[:2]
    pull, squeeze = np.zeros(k), np.ones(k)
    probes, n_coarse = probe_weights(n)
    if len(probes):
        near, outside = _demo_samples_near_the_boundary(model)
        rows = np.union1d(np.append(np.arange(0, k, STRIDE), k - 1), near)
        fit = _Fit(model, probes, rows, n_coarse, np.isin(rows, outside))
        pull, squeeze = _fitted(fit, fit.pulls(), k)
        squeeze = _folds_checked(model, check_weights(n), n_coarse, pull, squeeze)
    for arr in (pull, squeeze):
        arr.setflags(write=False)
    out = Factors(pull, squeeze)
    model._cache["blend_factors"] = out
    return out


def _fitted(fit: _Fit, asked: FloatArray, k: int) -> tuple[FloatArray, FloatArray]:
    """Pull and squeeze (k,) of every sample from the sampled rows' pulls ``asked``.

    Caps the squeeze of the pulled rows at their demonstrations' segments
    (:meth:`_Fit.capped`), squeezes the rows that still fail, smooths, and
    checks again (at most :data:`_CHECKS` times).
    """
    rows, p = fit.rows, asked
    s = fit.capped(p, np.ones(len(rows)))
    bad = np.flatnonzero(fit.failing(p, s))
    pull, squeeze = np.zeros(k), np.ones(k)
    for _ in range(_CHECKS):
        s = fit.squeeze(p, s, bad)
        # The pull: the envelope of the rows' own (smoothing the smoothed pull
        # again widened it at every check).
        pull, squeeze = _smooth(rows, asked, s, k)
        p, smooth = pull[rows], np.minimum(s, squeeze[rows])
        s = fit.capped(p, smooth)
        bad = np.flatnonzero(fit.failing(p, s))
        if len(bad) == 0 and (s == smooth).all():
            break
    return pull, squeeze


def _demo_samples_near_the_boundary(
    model: GeneralizedCylinder,
) -> tuple[IntArray, IntArray]:
    """Return the samples where a demonstration's own sample is near the boundary.

    ``(near, outside)``: the samples (m,) where one has a ratio above
    ``1 - MARGIN / 2``, and those (m',) where one lies outside (above 1). The
    cylinder is fitted to the demonstrations' crossings of the section planes,
    not to their samples: where a demonstration bends sharply between two
    planes, or the sections fold, some of its samples lie outside, or so near
    the boundary that the blends next to them leave (the margin that covers
    the samples between the fitted ones is not there). These samples join the
    fitted ones: their probe points are held within the margin, and the
    squeeze draws a demonstration that lies outside in.
    """
    demos = model.trimmed_demos
    n, k = demos.shape[:2]
    pts, pairs = demos.reshape(-1, 3), demo_pairs(model).ravel()
    # The ratio in the pair the walk found is at least the smallest one
    # (tlgc._section_ratio.ratios), which only the samples above the bound ask.
    planes = _section_planes.planes(model)
    r = _section_ratio.pair_ratio(model, planes, np.ascontiguousarray(pts.T), pairs)
    ask = np.flatnonzero(r > 1.0 - MARGIN / 2)
    if len(ask):
        r[ask] = _section_ratio.ratios(model, pts[ask], pairs[ask])
    r = r.reshape(n, k)
    near = np.flatnonzero((r > 1.0 - MARGIN / 2).any(axis=0))
    return near, np.flatnonzero((r > 1.0).any(axis=0))


def _folds_checked(
    model: GeneralizedCylinder,
    probes: FloatArray,
    n_coarse: int,
    pull: FloatArray,
    squeeze: FloatArray,
) -> FloatArray:
    """``squeeze`` (k,) with every squeezed sample checked, not only the fitted ones.

    Where a squeeze is needed the cylinder folds (module notes), and there it
    can change faster than the margin covers between the fitted samples (a
    helix of three demonstrations 20 cm apart left by 0.8 % two samples after
    the last fitted one), and between the probe weights faster than the margin
    covers there (:func:`check_weights`). So every sample of ``squeeze < 1`` is
    checked at ``probes`` (the check weights) as the fit checks its rows: where
    a probe point or demonstration is not within ``1 - MARGIN / 2``, the sample
    is squeezed further (:meth:`_Fit.squeeze`) and the squeeze smoothed again
    as the fit's (:func:`tlgc.fit.upper_envelope` of ``1 - s``: never less
    shrink), which can squeeze a neighbour, checked in turn. Where all are
    within it, ``squeeze`` is returned as it is.
    """
    width = smoothing_half_width(len(squeeze))
    for _ in range(_CHECKS):
        cols = np.flatnonzero(squeeze < 1.0)
        if len(cols) == 0:
            break
        fit = _Fit(model, probes, cols, n_coarse)
        p, s = pull[cols], squeeze[cols]
        r = fit.ratios(fit.scale(p, s), np.arange(len(cols)))
        bad = np.flatnonzero((r > 1.0 - MARGIN / 2).any(axis=0))
        if len(bad) == 0:
            break
        short = 1.0 - squeeze
        short[cols[bad]] = 1.0 - fit.squeeze(p, s, bad)[bad]
        squeeze = 1.0 - np.minimum(upper_envelope(short, width), 1.0)
    return squeeze


def demo_pairs(model: GeneralizedCylinder) -> IntArray:
    """Section pair (n_demos, n_points) the walk finds for each kept demo sample.

    The start of the walk for blends of them (cached): a demonstration may lie
    far from its own index's plane (phase).
    """
    cached = model._cache.get("demo_pairs")
    if isinstance(cached, np.ndarray):
        return cached
    demos = model.trimmed_demos
    n, k = demos.shape[:2]
    x = np.ascontiguousarray(demos.reshape(-1, 3).T)
    start = np.tile(np.arange(k), n)
    out = _section_ratio.walk(_section_planes.planes(model), x, start).reshape(n, k)
    out.setflags(write=False)
    model._cache["demo_pairs"] = out
    return out


class _Fit:
    """The probe points of the sampled rows, and the questions the fit asks.

    The weights are the probe weights, then the vertices (the demonstrations),
    which only the squeeze moves.
    """

    def __init__(
        self,
        model: GeneralizedCylinder,
        probes: FloatArray,
        rows: IntArray,
        n_coarse: int,
        demos_outside: npt.NDArray[np.bool_] | None = None,
    ) -> None:
        demos = model.trimmed_demos
        weights = np.concatenate((probes, np.eye(demos.shape[0])))
        self.model = model
        self.n_probes = len(probes)
        self.n_coarse = n_coarse
        self.c = model.directrix[rows]
        self.weights = weights
        self.demos = np.ascontiguousarray(demos[:, rows])
        with np.errstate(divide="ignore"):
            self.log_l = np.log(concentration(weights))[:, None]
        self.hint = np.rint(weights @ demo_pairs(model)[:, rows]).astype(np.intp)
        self.rows = rows
        self.tops = np.full(len(rows), np.nan)
        self.demos_outside = (
            np.zeros(len(rows), dtype=bool) if demos_outside is None else demos_outside
        )

    def ratios(self, scale: FloatArray, cols: IntArray) -> FloatArray:
        """Ratios (t, c) of the first t weights at ``scale`` (t, c) in rows ``cols``."""
        t = len(scale)
        c = self.c[cols]
        offsets = np.einsum("tj,jcd->tcd", self.weights[:t], self.demos[:, cols]) - c
        pts = c + scale[:, :, None] * offsets
        r, pairs = _section_ratio.ratios_and_pairs(
            self.model, pts.reshape(-1, 3), self.hint[:t, cols].ravel()
        )
        # Where these points were walked to is where they will be next time.
        self.hint[:t, cols] = pairs.reshape(t, len(cols))
        return r.reshape(t, len(cols))

    def capped(self, p: FloatArray, s: FloatArray) -> FloatArray:
        """``s`` at most the demonstrations' segment tops where ``p > 0``.

        A pulled row shrinks the blends next to a demonstration continuously
        from it towards ``c_i`` (``lambda^p`` falls from 1): the whole segment
        from ``c_i`` to each squeezed demonstration must be inside. Its top is
        the largest level on the squeeze's grid (:data:`_STEP`) below which
        every level holds (computed once per row).
        """
        on = np.flatnonzero(p > 0.0)
        todo = on[np.isnan(self.tops[on])]
        if len(todo):
            self.tops[todo] = self._segment_tops(todo)
        out = s.copy()
        out[on] = np.minimum(s[on], self.tops[on])
        return out

    def _segment_tops(self, cols: IntArray) -> FloatArray:
        """Return the segment tops (c,) of rows ``cols`` (:meth:`capped`)."""
        levels = _LEVELS[::-1][1:]  # ascending, without 0
        n = len(self.demos)
        c = self.c[cols]
        offsets = self.demos[:, cols] - c  # (n, c, 3)
        pts = c + levels[:, None, None, None] * offsets  # (levels, n, c, 3)
        # Between the demonstrations' pairs and the rows' own.
        pairs = levels[:, None, None] * self.hint[-n:, cols]
        pairs += (1.0 - levels[:, None, None]) * self.rows[cols]
        r = _section_ratio.ratios(
            self.model, pts.reshape(-1, 3), np.rint(pairs).astype(np.intp).ravel()
        )
        fails = (r.reshape(len(levels), -1, len(cols)) > 1.0 - MARGIN / 2).any(axis=1)
        first = np.where(fails.any(axis=0), np.argmax(fails, axis=0), len(levels))
        return np.where(first == len(levels), 1.0, np.r_[0.0, levels][first])

    def scale(self, p: FloatArray, s: FloatArray) -> FloatArray:
        """``s lambda^p`` (t + n, len(p)) of every probe weight and vertex."""
        return np.exp(p * self.log_l) * s

    def pulls(self) -> FloatArray:
        """Return the pull of each sampled row, raised until its probe points hold.

        Rows whose coarse probe points are well inside keep 0.
        """
        log_l = self.log_l[: self.n_probes]
        rows = np.arange(len(self.c))
        coarse = self.ratios(np.ones((self.n_coarse, len(rows))), rows)
        cols = rows[coarse.max(axis=0) > 1.0 - _SCREEN]
        p = np.zeros(len(rows))
        if len(cols) == 0:
            return p
        scale = np.ones((self.n_probes, len(cols)))
        r = self.ratios(scale, cols)
        for _ in range(_ROUNDS + 1):
            bad = r > 1.0 - MARGIN / 2
            target = scale * (1.0 - MARGIN) / np.where(bad, np.maximum(r, 1.0), 1.0)
            ask = np.where(bad, np.log(np.maximum(target, 1e-300)) / log_l, 0.0)
            ask = ask.max(axis=0)
            more = np.flatnonzero(ask > p[cols] * (1.0 + 1e-12))
            if len(more) == 0:
                break
            cols = cols[more]
            p[cols] = ask[more]
            scale = np.exp(p[cols] * log_l)
            r = self.ratios(scale, cols)
        return p

    def failing(self, p: FloatArray, s: FloatArray) -> npt.NDArray[np.bool_]:
        """Rows (r,) where a probe point or demonstration is not within its bound.

        The bound is ``1 - MARGIN / 2``, and 1 for the demonstrations of an
        unsqueezed row. A row neither pulled nor squeezed fails where one of its
        demonstrations lies outside: the cylinder is fitted to their crossings
        of the section planes, not to their samples.
        """
        out = self.demos_outside.copy()
        cols = np.flatnonzero((p > 0.0) | (s < 1.0))
        out[cols] = False
        if len(cols):
            r = self.ratios(self.scale(p[cols], s[cols]), cols)
            bound = np.full(r.shape, 1.0 - MARGIN / 2)
            bound[self.n_probes :, s[cols] == 1.0] = 1.0
            out[cols] = (r > bound).any(axis=0)
        return out

    def squeeze(self, p: FloatArray, s: FloatArray, cols: IntArray) -> FloatArray:
        """``s`` with rows ``cols`` at the largest level (below theirs) that holds.

        The levels: ``1 - STEP, 1 - 2 STEP, ..., 0`` (:data:`_STEP`).
        """
        s = s.copy()
        todo = cols
        for level in _LEVELS:
            if len(todo) == 0:
                break
            trial = np.minimum(s[todo], level)
            r = self.ratios(self.scale(p[todo], trial), todo)
            ok = (r <= 1.0 - MARGIN / 2).all(axis=0)
            s[todo[ok]] = trial[ok]
            todo = todo[~ok]
        s[todo] = 0.0
        return s


def _smooth(
    rows: IntArray, p: FloatArray, s: FloatArray, k: int
) -> tuple[FloatArray, FloatArray]:
    """Pull and squeeze of every sample from the sampled rows: never less shrink."""
    width = smoothing_half_width(k)
    out = []
    for values in (p, 1.0 - s):
        spread = _spread_over_strides(rows, values, k)
        if spread.any():
            spread = upper_envelope(spread, width)
            # The running mean leaves round-off where every value was 0.
            spread[spread < _ROUND_OFF] = 0.0
        out.append(spread)
    return out[0], 1.0 - np.minimum(out[1], 1.0)


def _spread_over_strides(rows: IntArray, values: FloatArray, k: int) -> FloatArray:
    """Values at ``rows`` spread to every sample: the largest within a stride."""
    if len(rows) == 1:
        return np.full(k, values[0])
    pair = np.maximum(values[:-1], values[1:])
    out = np.repeat(pair, np.diff(rows))
    out = np.append(out, values[-1])
    # A row between two strides takes the larger of both sides.
    out[rows[1:-1]] = np.maximum(pair[:-1], pair[1:])
    return np.asarray(out, dtype=np.float64)
