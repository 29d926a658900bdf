"""Issue 11's targets for ``correspondence="demos"``: per set, from the comparison.

Beside the ten starts of every method, each TLGC ``"demos"`` model reproduces
from :data:`N_HULL` more starts drawn from the demos' start hull (the convex
hull of their first points: Dirichlet(1) and Dirichlet(0.3) blends of them,
and blends moved along the first tangent to a depth drawn uniformly from the
depths the hull spans there), and from :data:`N_SECTION` starts uniform over
its first cross-section (:func:`tlgc.sample_starts`: most lie outside the
start hull), and :func:`tlgc.contains` of its own cylinder judges every point
of them.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

import tlgc
from benchmarks.compare.quality import MethodResult, SetResult
from benchmarks.compare.report import table
from tlgc.queries import contains_near

FloatArray = npt.NDArray[np.float64]

#: Extra starts from the start hull per set (a third of each kind).
N_HULL = 60
#: Starts uniform over the first cross-section per set.
N_SECTION = 60
#: The ProMP row the spread is compared with.
PROMP = "ProMP 20 bf"

HEADER = (
    "set",
    "section",
    "inside, fixed [%]",
    "hull starts in cylinder, fixed / convergent [%]",
    "section starts in cylinder, fixed / convergent [%]",
    "spread, fixed",
    "ProMP 20 spread",
    "demos blended at the starts' weights",
    "own dev., fixed [% spread]",
    "start err., max [m]",
    "end err., convergent [% spread]",
)


def hull_starts(model: tlgc.GeneralizedCylinder, seed: int) -> FloatArray:
    """:data:`N_HULL` starts (m, 3) from the demos' start hull (module notes)."""
    firsts = model.trimmed_demos[:, 0]
    n = len(firsts)
    rng = np.random.default_rng(seed)
    third = N_HULL // 3
    uniform = rng.dirichlet(np.ones(n), size=third) @ firsts
    edges = rng.dirichlet(np.full(n, 0.3), size=third) @ firsts
    deep = rng.dirichlet(np.ones(n), size=N_HULL - 2 * third) @ firsts
    frame = model.frames[0]
    local = (deep - model.directrix[0]) @ frame
    hull = tlgc.barycentric.start_hull(model)
    lo, hi = tlgc.barycentric.depth_span(hull, local[:, 1:])
    band_lo, band_hi = tlgc.approach.start_band(model)
    lo, hi = np.maximum(lo, band_lo), np.minimum(hi, band_hi)
    depth = lo + rng.uniform(size=len(deep)) * (hi - lo)
    deep += (depth - local[:, 0])[:, None] * frame[:, 0]
    return np.concatenate((uniform, edges, deep))


def inside_fraction(model: tlgc.GeneralizedCylinder, paths: FloatArray) -> float:
    """Fraction of the points of paths (k, K, 3) that :func:`tlgc.contains` holds."""
    k, n_points = paths.shape[:2]
    points = paths.reshape(-1, 3)
    ok = contains_near(model, points, np.tile(np.arange(n_points), k))
    rest = np.flatnonzero(~ok)
    if len(rest):
        ok[rest] = tlgc.contains(model, points[rest])
    return float(ok.mean())


def hull_check(result: SetResult) -> dict[str, dict[str, float]]:
    """Per TLGC ``"demos"`` method: its points inside, from hull and section starts."""
    out = {}
    seed = zlib.crc32(result.demo_set.name.encode()) + 1
    for r in result.results:
        fit = r.fitted
        if r.family != "TLGC" or getattr(fit, "correspondence", None) != "demos":
            continue
        model = fit.model  # type: ignore[attr-defined]
        kinds = {
            "hull": hull_starts(model, seed),
            "section": tlgc.sample_starts(
                model, N_SECTION, np.random.default_rng(seed)
            ),
        }
        out[r.method] = {
            kind: inside_fraction(
                model,
                tlgc.reproduce(
                    model,
                    starts,
                    strategy=fit.strategy,  # type: ignore[attr-defined]
                    correspondence="demos",
                ),
            )
            for kind, starts in kinds.items()
        }
    return out


def _row(results: Sequence[MethodResult], name: str) -> MethodResult | None:
    return next((r for r in results if r.method == name), None)


def targets_table(
    results: Sequence[SetResult], checks: Sequence[dict[str, dict[str, float]]]
) -> str:
    """The targets of ``"demos"`` per set and section (rows of :data:`HEADER`)."""
    rows = []
    for res, check in zip(results, checks, strict=True):
        spread = res.as_json()["demo_spread"]
        promp = _row(res.results, PROMP)
        for section in ("circle", "ellipse", "spline"):
            fixed = _row(res.results, f"TLGC {section} fixed demos")
            conv = _row(res.results, f"TLGC {section} convergent demos")
            if fixed is None or conv is None:
                continue
            f, c = fixed.metrics, conv.metrics
            missing = {"hull": float("nan"), "section": float("nan")}
            in_f = check.get(fixed.method, missing)
            in_c = check.get(conv.method, missing)
            start_err = max(f["max_start_error"], c["max_start_error"])  # type: ignore[type-var]
            rows.append(
                (
                    res.demo_set.name,
                    section,
                    f"{100 * f['inside']:.1f}",  # type: ignore[operator]
                    f"{100 * in_f['hull']:.2f} / {100 * in_c['hull']:.2f}",
                    f"{100 * in_f['section']:.2f} / {100 * in_c['section']:.2f}",
                    f"{f['spread_ratio']:.3f}",
                    f"{promp.metrics['spread_ratio']:.3f}" if promp else "not run",
                    f"{res.blend_spread:.3f}",
                    f"{100 * f['own_deviation'] / spread:.2f}",  # type: ignore[operator]
                    f"{start_err:.1e}",
                    f"{100 * c['end_error'] / spread:.3f}",  # type: ignore[operator]
                )
            )
    return table(HEADER, rows)
