"""Speed of full poses: what orientations add to encode and reproduce.

Run: ``.venv/bin/python -m benchmarks.bench_poses`` (``--quick`` for fewer
repeats, ``--out FILE`` to write the table). Data: ``tlgc.data.synthetic_poses``
("pour", 4 demos x 1500 samples, the size of the authors' pick-and-place set),
encoded with and without its orientations, the two encodes' repeats
alternated, and their ratio is that of the minimums (a slow spell of the
machine falls on both alike and does not set a minimum). Each cell: median /
minimum of the repeats.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import tlgc
from benchmarks.bench_core import timings
from benchmarks.compare import report

KINDS = ("circle", "ellipse", "spline")
RESULTS = Path(__file__).resolve().parent / "results" / "bench_poses.md"


def _cell(t: tuple[float, float], scale: float = 1e3) -> str:
    return f"{t[0] * scale:.2f} / {t[1] * scale:.2f}"


def paired_timings(
    first: Callable[[], object], second: Callable[[], object], repeats: int
) -> tuple[tuple[float, float], tuple[float, float]]:
    """:func:`~benchmarks.bench_core.timings` of two calls, their repeats alternated.

    A slow spell of the machine then falls on both alike.
    """
    first(), second()
    times: tuple[list[float], list[float]] = ([], [])
    for _ in range(repeats):
        for fn, out in zip((first, second), times, strict=True):
            t0 = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t0)
    a, b = (np.asarray(t) for t in times)
    return (float(np.median(a)), float(a.min())), (float(np.median(b)), float(b.min()))


def table(repeats: int) -> list[str]:
    pos, ori = tlgc.data.synthetic_poses("pour", n_demos=4, n_points=1500, rng=0)
    rows = [
        "Data: synthetic pour, 4 demos x 1500 samples. Times in ms, median / minimum; "
        "the two encodes' repeats alternate, and the ratio is of their minimums.",
        "",
        "| cross-section | encode [ms] | encode with orientations [ms] | ratio "
        "| reproduce 1 [ms] | reproduce 1 pose [ms] | 1000 poses [M poses/s] |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    rng = np.random.default_rng(1)
    start, start_q = pos[1][0], ori[1][0]
    for kind in KINDS:
        plain, posed = paired_timings(
            lambda k=kind: tlgc.encode(pos, cross_section=k),
            lambda k=kind: tlgc.encode(pos, orientations=ori, cross_section=k),
            repeats,
        )
        m0 = tlgc.encode(pos, cross_section=kind)  # type: ignore[arg-type]
        m = tlgc.encode(pos, orientations=ori, cross_section=kind)  # type: ignore[arg-type]
        one = timings(lambda m0=m0: tlgc.reproduce(m0, start), 10 * repeats)
        one_pose = timings(
            lambda m=m: tlgc.reproduce(m, start, start_orientation=start_q),
            10 * repeats,
        )
        starts = tlgc.sample_starts(m, 1000, rng)
        batch = timings(lambda m=m, s=starts: tlgc.reproduce(m, s), repeats)
        rate = 1000 * m.n_points / batch[1] / 1e6
        rows.append(
            f"| {kind} | {_cell(plain)} | {_cell(posed)} | {posed[1] / plain[1]:.2f} "
            f"| {_cell(one)} | {_cell(one_pose)} | {rate:.1f} |"
        )
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--out", type=Path, help="also write the table here")
    args = parser.parse_args(argv)
    lines = [
        "# Full poses: what orientations cost",
        "",
        report.machine_line(report.machine()),
        "",
        *table(5 if args.quick else 15),
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out is not None:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
