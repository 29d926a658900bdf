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
    return float(np.mean(tlgc.contains(model, paths)))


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
    """The targets of ``"demos"`` per set and section (rows of :data:`HEADER`).

    Then, per section, the mean over the real sets (the worst start error).
    """
    rows, real = [], []
    for res, check in zip(results, checks, strict=True):
        for section in ("circle", "ellipse", "spline"):
            values = _values(res, check, section)
            if values is not None:
                rows.append((res.demo_set.name, section, *_cells(values)))
                if res.demo_set.kind == "real":
                    real.append((section, values))
    for section in ("circle", "ellipse", "spline"):
        group = np.array([v for sec, v in real if sec == section])
        if len(group) > 1:
            mean = group.mean(axis=0)
            mean[_START_ERROR] = group[:, _START_ERROR].max()
            # Four digits: the spread's target is a comparison of these means.
            name = f"mean of {len(group)} real sets"
            rows.append((name, section, *_cells(mean, digits=4)))
    return table(HEADER, rows)


# Position of the start error among _values' numbers.
_START_ERROR = 10


def _values(
    res: SetResult, check: dict[str, dict[str, float]], section: str
) -> FloatArray | None:
    """The numbers of one row: fractions, spreads, errors in % of the spread, [m]."""
    fixed = _row(res.results, f"TLGC {section} fixed demos")
    conv = _row(res.results, f"TLGC {section} convergent demos")
    if fixed is None or conv is None:
        return None
    f, c = fixed.metrics, conv.metrics
    spread = float(res.as_json()["demo_spread"])  # type: ignore[arg-type]
    promp = _row(res.results, PROMP)
    missing = {"hull": float("nan"), "section": float("nan")}
    in_f = check.get(fixed.method, missing)
    in_c = check.get(conv.method, missing)
    return np.array(
        [
            100 * f["inside"],  # type: ignore[operator]
            100 * in_f["hull"],
            100 * in_c["hull"],
            100 * in_f["section"],
            100 * in_c["section"],
            f["spread_ratio"],
            promp.metrics["spread_ratio"] if promp else float("nan"),
            res.blend_spread,
            100 * f["own_deviation"] / spread,  # type: ignore[operator]
            100 * c["end_error"] / spread,  # type: ignore[operator]
            max(f["max_start_error"], c["max_start_error"]),  # type: ignore[type-var]
        ],
        dtype=np.float64,
    )


def _cells(v: FloatArray, digits: int = 3) -> tuple[str, ...]:
    """The cells of :data:`HEADER` after the set and the section.

    ``digits``: of the three spreads.
    """
    promp = "not run" if np.isnan(v[6]) else f"{v[6]:.{digits}f}"
    return (
        f"{v[0]:.1f}",
        f"{v[1]:.2f} / {v[2]:.2f}",
        f"{v[3]:.2f} / {v[4]:.2f}",
        f"{v[5]:.{digits}f}",
        promp,
        f"{v[7]:.{digits}f}",
        f"{v[8]:.2f}",
        f"{v[_START_ERROR]:.1e}",
        f"{v[9]:.3f}",
    )
