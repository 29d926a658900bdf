"""Generalization (TPS vs LTE shape distortion, paper Fig. 10 / §5.2) and timings.

Run: ``.venv/bin/python benchmarks/bench_generalize.py``. Uses the paper's
pick-and-place demonstrations when they are present (1490-point model), else a
synthetic 1500-point reach.

Distortion of a generalized model ``m'`` against the original ``m``, after the
best similarity ``(s, R)`` between the two directrices is allowed for:

* ``lap``: ``|L m' - s R L m| / |s R L m|``, the relative change of the umbrella
  Laplacian coordinates (the local shape of the path);
* ``sec``: the largest ``|rho'_i / (s rho_i) - 1|`` over sections and rays (the
  change of the cross-sections' size and shape beyond the uniform scale).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from functools import partial

import numpy as np

import tlgc
from tlgc import _memory
from tlgc.similarity import similarity_from_landmarks


def _model(kind: str) -> tlgc.GeneralizedCylinder:
    if tlgc.data.paper_data_dir() is not None:
        demos, trim = tlgc.data.load_paper_dataset("pick_place")
        return tlgc.encode(demos, trim=trim, cross_section=kind)  # type: ignore[arg-type]
    demos_list = tlgc.data.synthetic_demos(
        "reach", n_demos=4, n_points=1500, rng=np.random.default_rng(0)
    )
    return tlgc.encode(demos_list, cross_section=kind)  # type: ignore[arg-type]


def _laplacian(p: np.ndarray) -> np.ndarray:
    d = p.copy()
    d[1:-1] -= 0.5 * (p[:-2] + p[2:])
    d[0] -= p[1]
    d[-1] -= p[-2]
    return d


def _rays(model: tlgc.GeneralizedCylinder, n: int = 16) -> np.ndarray:
    k = model.sections.n_sections
    theta = np.broadcast_to(np.linspace(-3.0, 3.0, n), (k, n))
    index = np.broadcast_to(np.arange(k)[:, None], (k, n))
    return model.sections.radius_at(index, theta)


def distortion(
    before: tlgc.GeneralizedCylinder, after: tlgc.GeneralizedCylinder
) -> tuple[float, float]:
    sim = similarity_from_landmarks(before.directrix, after.directrix)
    expected = sim.scale * _laplacian(before.directrix) @ sim.rotation.T
    lap = np.linalg.norm(_laplacian(after.directrix) - expected) / np.linalg.norm(
        expected
    )
    # Sections are compared ray by ray in their own frames (the frames' twist
    # follows R, so the same local angle is the same material direction).
    sec = np.abs(_rays(after) / (sim.scale * _rays(before)) - 1.0).max()
    return float(lap), float(sec)


def distortion_table(model: tlgc.GeneralizedCylinder) -> None:
    d = model.directrix
    k = model.n_points
    chord = d[-1] - d[0]
    side = np.cross(chord, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    scenarios = {
        "object + box (2 landmarks)": [0, k - 1],
        "pick part pinned + box (5)": [0, k // 10, k // 5, 3 * k // 10, k - 1],
    }
    print(
        f"\nDistortion as the box moves sideways ({k}-point model, "
        f"{model.length:.2f} m long)"
    )
    for title, index in scenarios.items():
        print(f"\n  {title}")
        print("    move [m] | TPS lap   TPS sec   | LTE lap   LTE sec   | landmark err")
        src = d[index]
        for move in (0.02, 0.05, 0.1, 0.2, 0.4, 0.8):
            tgt = src.copy()
            tgt[-1] = tgt[-1] + move * side
            row = []
            err = 0.0
            for method in ("tps", "lte"):
                try:
                    out = tlgc.generalize(model, src, tgt, method=method)  # type: ignore[arg-type]
                except tlgc.InvalidInput as exc:
                    row.append(f"{'refused: ' + str(exc)[:12]:>19}")
                    continue
                lap, sec = distortion(model, out)
                row.append(f"{lap:8.2e}  {sec:8.2e}")
                err = max(err, float(np.abs(out.directrix[index] - tgt).max()))
            print(f"    {move:8.2f} | {row[0]} | {row[1]} | {err:.1e}")


def _times_ms(fn: Callable[[], object], repeat: int = 30) -> tuple[float, float]:
    """Median and minimum of ``repeat`` calls after a warm-up, [ms]."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times)), 1e3 * float(np.min(times))


def _median_ms(fn: Callable[[], object], repeat: int = 30) -> float:
    return _times_ms(fn, repeat)[0]


def timings() -> None:
    print("\nTimings (median / minimum) [ms]")
    for kind in ("spline", "ellipse", "circle"):
        model = _model(kind)
        src = model.directrix[[0, -1]]
        tgt = src + np.array([[0.0, 0.0, 0.0], [0.1, 0.05, 0.0]])
        for method in ("lte", "tps"):
            med, low = _times_ms(
                partial(tlgc.generalize, model, src, tgt, method=method)
            )
            print(
                f"  generalize {model.n_points}-pt {kind:7s} {method}: "
                f"{med:6.2f} / {low:6.2f}  (goal 20)"
            )
        # Five landmarks, one moved: a TPS map that is not a similarity.
        five = model.directrix[np.linspace(0, model.n_points - 1, 5).astype(int)]
        moved = five + np.array([0.0, 0.0, 0.0, 0.0, 1.0])[:, None] * [0.1, 0.05, 0.0]
        med, low = _times_ms(partial(tlgc.generalize, model, five, moved, method="tps"))
        print(
            f"  generalize {model.n_points}-pt {kind:7s} tps, 5 landmarks: "
            f"{med:6.2f} / {low:6.2f}  (goal 20)"
        )
        # The same, then one reproduction (which needs every section's table).
        med, low = _times_ms(
            lambda m=model, f=five, t=moved: tlgc.reproduce(
                tlgc.generalize(m, f, t, method="tps"), t[0]
            )
        )
        print(
            f"  generalize {kind:7s} tps, 5 landmarks, + reproduce 1: "
            f"{med:6.2f} / {low:6.2f}"
        )
        # Two landmarks map by a similarity: the copy takes the model's blend
        # factors (tlgc._similar), fitted once (in the warm-up call).
        med, low = _times_ms(
            lambda m=model, s=src, t=tgt: tlgc.reproduce(tlgc.generalize(m, s, t), t[0])
        )
        print(
            f"  generalize {kind:7s} lte, 2 landmarks, + reproduce 1: "
            f"{med:6.2f} / {low:6.2f}  (a similarity: the model's factors shared)"
        )
        start = tlgc.sample_starts(model, 1, np.random.default_rng(1))[0]
        base = tlgc.reproduce(model, start)
        plain, plain_low = _times_ms(partial(tlgc.reproduce, model, start))
        print(
            f"  reproduce {kind:7s} without obstacles: {plain:6.2f} / {plain_low:6.2f}"
        )
        r = model.sections.max_radius()
        for n in (1, 2, 4):
            idx = (np.linspace(0.3, 0.8, n) * model.n_points).astype(int)
            spheres = [tlgc.Sphere(base[i], 0.3 * r[i]) for i in idx]
            call = partial(tlgc.reproduce, model, start, obstacles=spheres)
            try:
                call()
            except tlgc.NoFeasibleReproduction:
                print(f"  Method I, {n} obstacle(s): refused")
                continue
            ms, low = _times_ms(call)
            print(
                f"  reproduce {kind:7s} Method I, {n} obstacle(s): "
                f"{ms:6.2f} / {low:6.2f}  "
                f"(+{(ms - plain) / n:.2f} per obstacle; goal 1 per obstacle)"
            )
            ms = _median_ms(partial(call, avoidance="deform"), repeat=5)
            print(f"  reproduce {kind:7s} Method II, {n} obstacle(s): {ms:6.2f}")
    rng = np.random.default_rng(2)
    v = rng.normal(size=(10_000, 3))
    clouds = {
        "gaussian": v,
        "cube": rng.uniform(-1.0, 1.0, (10_000, 3)),
        "sphere surface": v / np.linalg.norm(v, axis=1, keepdims=True),
    }
    for name, cloud in clouds.items():
        ms = _median_ms(partial(tlgc.bounding_sphere, cloud))
        print(f"  bounding_sphere of 10,000 points ({name}): {ms:5.2f}  (goal 5)")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--keep-freed-memory",
        action="store_true",
        help="let glibc keep freed memory first (tlgc._memory.keep_freed_memory)",
    )
    if parser.parse_args().keep_freed_memory:
        print(f"freed memory kept by glibc: {_memory.keep_freed_memory()}")
    distortion_table(_model("ellipse"))
    timings()
