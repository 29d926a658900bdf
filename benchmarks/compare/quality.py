"""Run every method on every set from the same starts and measure it."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

import tlgc
from benchmarks.compare import metrics
from benchmarks.compare.datasets import DemoSet, start_points, start_weights
from benchmarks.compare.demo_space import DemoSpace, demo_space
from benchmarks.compare.geometric_space import GeometricSpace, geometric_space
from benchmarks.compare.methods import Method, methods_for

FloatArray = npt.NDArray[np.float64]


@dataclass
class MethodResult:
    """One method on one set: its metrics, timings and reproductions."""

    method: str
    family: str
    setting: str
    learn_s: float
    reproduce_s: list[float]
    metrics: dict[str, object]
    notes: list[str] = field(default_factory=list)
    paths: FloatArray | None = None
    fitted: object = None

    def as_json(self) -> dict[str, object]:
        return {
            "method": self.method,
            "family": self.family,
            "setting": self.setting,
            "learn_s": self.learn_s,
            "reproduce_s": self.reproduce_s,
            "reproduce_median_s": float(np.median(self.reproduce_s)),
            **self.metrics,
            "notes": self.notes,
        }


@dataclass
class SetResult:
    """Every method on one set."""

    demo_set: DemoSet
    starts: FloatArray
    space: DemoSpace
    results: list[MethodResult]
    #: Fraction of the demos' own samples inside the geometric test.
    demos_geometric: float = float("nan")
    #: Spread (over the demos') of the demos blended with each start's own
    #: weights: what a method that blends the demos at fixed weights keeps.
    blend_spread: float = float("nan")

    @property
    def start_spread_ratio(self) -> float:
        """Spread of the starts over that of the demos' first points.

        How much of the demos' initial diversity the ten starts carry (four or
        five of them are the demos' own, the rest lie between them).
        """
        demos = self.demo_set.demos
        return metrics.mean_pairwise_distance(
            self.starts
        ) / metrics.mean_pairwise_distance(demos[:, 0])

    def as_json(self) -> dict[str, object]:
        demos = self.demo_set.demos
        return {
            "name": self.demo_set.name,
            "kind": self.demo_set.kind,
            "units": self.demo_set.units,
            "n_demos": int(demos.shape[0]),
            "n_points": int(demos.shape[1]),
            "trim": list(self.demo_set.trim),
            "settings": list(self.demo_set.settings),
            "starts": self.starts.tolist(),
            "demo_spread": metrics.mean_pairwise_distance(demos),
            "demo_end_spread": metrics.mean_pairwise_distance(demos[:, -1]),
            "start_spread_ratio": self.start_spread_ratio,
            "blend_spread_ratio": self.blend_spread,
            "demo_space_scale": self.space.scale,
            "demos_inside_own_space": float(self.space.contains(demos).mean()),
            "demos_inside_geometric": self.demos_geometric,
            "slack": self.space.slack,
            "methods": [r.as_json() for r in self.results],
        }


def run_method(
    method: Method,
    demo_set: DemoSet,
    starts: FloatArray,
    space: DemoSpace,
    geometric: GeometricSpace | None = None,
    reference: tlgc.GeneralizedCylinder | None = None,
) -> MethodResult:
    """Learn once, reproduce from each start one at a time, and measure."""
    t0 = time.perf_counter()
    fitted = method.learn(demo_set)
    learn_s = time.perf_counter() - t0
    paths, times = [], []
    for start in starts:
        t0 = time.perf_counter()
        path = method.reproduce(fitted, start)
        times.append(time.perf_counter() - t0)
        paths.append(path)
    arr = np.stack(paths)
    if arr.shape[1:] != demo_set.demos.shape[1:]:
        raise RuntimeError(
            f"{method.name} returned paths of shape {arr.shape[1:]}, expected "
            f"{demo_set.demos.shape[1:]}"
        )
    n_demos = demo_set.demos.shape[0]
    notes = []
    clamped = getattr(fitted, "clamped", 0)
    if clamped:
        notes.append(
            f"{clamped} of {len(starts)} starts outside the first cross-section, "
            "moved onto its boundary (outside='clamp')"
        )
    model = getattr(fitted, "model", None) or reference
    in_cylinder = (
        tlgc.contains(model, arr.reshape(-1, 3)).reshape(arr.shape[:2])
        if model is not None
        else None
    )
    return MethodResult(
        method=method.name,
        family=method.family,
        setting=method.setting,
        learn_s=learn_s,
        reproduce_s=times,
        metrics=metrics.evaluate(
            arr,
            starts,
            demo_set.demos,
            space,
            n_own=min(len(starts), n_demos),
            geometric=geometric.inside(arr) if geometric is not None else None,
            in_cylinder=in_cylinder,
        ),
        notes=notes,
        paths=arr,
        fitted=fitted,
    )


def warm_up(baselines: bool) -> None:
    """Run every method once on a tiny set so that imports and caches are not timed."""
    import tlgc

    demos = np.stack(
        tlgc.data.synthetic_demos(
            "reach", n_demos=3, n_points=40, rng=np.random.default_rng(0)
        )
    )
    tiny = DemoSet("warm-up", "synthetic", demos, (0, 0), (2,))
    for method in methods_for((2,), baselines=baselines):
        fitted = method.learn(tiny)
        method.reproduce(fitted, demos[0, 0])


def run_set(demo_set: DemoSet, *, baselines: bool, log: bool = True) -> SetResult:
    """Every method on one set."""
    starts = start_points(demo_set)
    space = demo_space(demo_set.demos)
    # The spline cylinder (the paper's default): its section planes carry the
    # geometric test, and it judges "in cylinder" for the methods without one.
    reference = tlgc.encode(demo_set.raw, cross_section="spline", trim=demo_set.trim)
    geometric = geometric_space(reference)
    results = []
    for method in methods_for(demo_set.settings, baselines=baselines):
        t0 = time.perf_counter()
        results.append(
            run_method(method, demo_set, starts, space, geometric, reference)
        )
        if log:
            print(
                f"  {demo_set.name:17s} {method.name:26s} "
                f"{time.perf_counter() - t0:6.2f} s",
                flush=True,
            )
    demos_geometric = float(geometric.inside(demo_set.demos).mean())
    demos = demo_set.demos
    blends = np.einsum("kj,jid->kid", start_weights(demo_set), demos)
    blend_spread = metrics.mean_pairwise_distance(
        blends
    ) / metrics.mean_pairwise_distance(demos)
    return SetResult(demo_set, starts, space, results, demos_geometric, blend_spread)
