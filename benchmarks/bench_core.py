"""Speed of the core: encode, reproduce one, reproduce a batch; growth in N and n.

Run: ``.venv/bin/python -m benchmarks.bench_core`` (add ``--quick`` for fewer
repeats). Prints markdown tables naming the machine. The headline, on the
authors' ``pick_place`` set, gives the median and the minimum of the repeats (on a
shared machine the minimum is the steadier number); the growth tables are the
sweep of :mod:`benchmarks.compare.speed` (best of a few runs), which
``./benchmarks/run`` also prints.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import tlgc
from benchmarks.compare import report, speed
from tlgc import _memory

KINDS = ("circle", "ellipse", "spline")

RESULTS = Path(__file__).resolve().parent / "results" / "bench_core.md"


def timings(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median and minimum wall time of ``repeats`` calls after a warm-up, [s]."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), float(np.min(times))


def median_time(fn: Callable[[], object], repeats: int) -> float:
    return timings(fn, repeats)[0]


def headline(repeats: int) -> list[str]:
    if tlgc.data.paper_data_dir() is not None:
        demos, trim = tlgc.data.load_paper_dataset("pick_place")
        label = "pick_place (4 demos x 1500 points, the authors' set)"
    else:
        rng = np.random.default_rng(0)
        demos = np.stack(
            tlgc.data.synthetic_demos("helix", n_demos=4, n_points=1500, rng=rng)
        )
        trim = (9, 1)
        label = "synthetic helix (4 demos x 1500 points; the paper's sets are absent)"
    rows = [
        f"Data: {label}.",
        "",
        "Each cell: median / minimum of the repeats. Starts: 'hull' = convex blends "
        "of the demos' first points (inside their start hull), 'section' = uniform "
        "over the first cross-section (`sample_starts`, mostly outside that hull). "
        "The demos' correspondence computes its start hull and blend factors once "
        "per model (the 'prepare' column), before the timed calls.",
        "",
        "| cross-section | correspondence | starts | encode [ms] | prepare [ms] "
        "| reproduce 1 [ms] | reproduce 1000 [ms] "
        "| points/s (batch, from the minimum) |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    rng = np.random.default_rng(1)
    for kind in KINDS:
        enc = timings(
            lambda k=kind: tlgc.encode(demos, cross_section=k, trim=trim), repeats
        )
        model = tlgc.encode(demos, cross_section=kind, trim=trim)
        firsts = model.trimmed_demos[:, 0]
        hull = rng.dirichlet(np.ones(len(firsts)), size=1000) @ firsts
        section = tlgc.sample_starts(model, 1000, rng)
        t0 = time.perf_counter()
        tlgc.barycentric.start_hull(model)
        tlgc.correspondence.shrink(model)
        prepare = time.perf_counter() - t0
        for corr in tlgc.CORRESPONDENCES:
            for label_starts, starts in (("hull", hull), ("section", section)):
                one = timings(
                    lambda m=model, s=starts, c=corr: tlgc.reproduce(
                        m, s[0], correspondence=c, outside="clamp"
                    ),
                    5 * repeats,
                )
                batch = timings(
                    lambda m=model, s=starts, c=corr: tlgc.reproduce(
                        m, s, correspondence=c, outside="clamp"
                    ),
                    max(3, repeats // 3),
                )
                rate = 1000 * model.n_points / batch[1]
                rows.append(
                    f"| {kind} | {corr} | {label_starts} "
                    f"| {1e3 * enc[0]:.1f} / {1e3 * enc[1]:.1f} "
                    f"| {1e3 * prepare:.0f} "
                    f"| {1e3 * one[0]:.3f} / {1e3 * one[1]:.3f} "
                    f"| {1e3 * batch[0]:.0f} / {1e3 * batch[1]:.0f} "
                    f"| {rate / 1e6:.1f} M |"
                )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument(
        "--headline-only", action="store_true", help="skip the growth sweep"
    )
    parser.add_argument(
        "--keep-freed-memory",
        action="store_true",
        help="let glibc keep freed memory first (tlgc._memory.keep_freed_memory): "
        "no page faults for arrays freed and made again",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help=f"also write the printed tables here (default {RESULTS}, which the "
        "README's speed table is checked against, and only with the full repeats: "
        "a --quick run only prints)",
    )
    args = parser.parse_args()
    repeats = 3 if args.quick else 9
    kept = args.keep_freed_memory and _memory.keep_freed_memory()
    memory = (
        "Freed memory kept by glibc (`tlgc._memory.keep_freed_memory`): "
        f"{'yes' if kept else 'no, its defaults'}."
    )
    lines = [report.machine_line(report.machine()), "", memory, "", *headline(repeats)]
    if not args.headline_only:
        lines += ["", report.speed_tables(speed.run_speed())]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    out = args.out or (None if args.quick else RESULTS)
    if out is None:
        print(f"(a --quick run: {RESULTS} is left as it was)")
    else:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)


if __name__ == "__main__":
    main()
