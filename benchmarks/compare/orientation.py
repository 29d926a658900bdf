"""``python -m benchmarks.compare.orientation``: TLGC's orientations vs CartesianDMP.

Both synthetic pose skills of ``tlgc.data.synthetic_poses`` ("pour", "pick"), with
several seeds; every method learns the same demos and reproduces from the same
starts (each demo's own first pose, then Dirichlet blends); the metrics are those
of :mod:`benchmarks.compare.pose_metrics`, the methods those of
:mod:`benchmarks.compare.pose_methods`. Prints markdown tables that name the
machine and writes them to ``benchmarks/results/compare_orientation.md``.
"""

from __future__ import annotations

import argparse
import sys
import time
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

import tlgc
from benchmarks.compare import report
from benchmarks.compare.demo_space import demo_space
from benchmarks.compare.pose_methods import (
    PoseMethod,
    PoseSet,
    chordal_mean,
    pose_methods,
)
from benchmarks.compare.pose_metrics import demo_ball, evaluate_poses
from tlgc import quaternions as quat

FloatArray = npt.NDArray[np.float64]

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results" / "compare_orientation.md"
SKILLS = ("pour", "pick")
SEEDS = (0, 1, 2, 3, 4)
N_DEMOS = 5
N_POINTS = 200
N_STARTS = 10
DMP_WEIGHTS = (10, 20)
INSTALL = "pip install -e '.[baselines]'  (or ./benchmarks/run)"

HOW = """\
- **Data.** `tlgc.data.synthetic_poses(skill, n_demos={n_demos}, n_points={n_points},
  rng=seed)` for the skills {skills} and the seeds {seeds}: {n_sets} sets. Positions
  in m, orientations `world_R_tool`. Time is the sample index scaled to [0, 1].
- **Starts.** {n_starts} per set, the same for every method: each demo's own first
  pose, then seeded Dirichlet(1, …, 1) weights `w`: the position `w @ p_first`, the
  orientation the chordal mean of the first orientations with the same weights
  (on the first one's side, weighted sum, normalised).
- **Quaternions.** `tlgc` is scalar-last `(x, y, z, w)`; movement_primitives (and
  pytransform3d under it) is scalar-**first** `(w, x, y, z)`. The adapter
  reorders the components going in and coming out
  (`benchmarks/compare/pose_methods.py`: `to_wxyz`, `to_xyzw`) and nothing else.
  It also renormalises the DMP's quaternions, round-off only, because
  `tlgc.contains` checks unit norm to 1e-6.
- **TLGC**: `tlgc.encode(positions, orientations=..., cross_section=...)`, then
  `tlgc.reproduce(model, p0, start_orientation=q0, strategy="fixed"|"convergent")`
  with the default correspondence, `"demos"`. The orientations do not depend on
  the correspondence; the positions do (the main comparison runs `"polar"` too).
  A start outside the first section or cone is moved onto its boundary
  (`outside="clamp"`), counted in the notes by which part was outside.
- **CartesianDMP**: `movement_primitives.dmp.CartesianDMP(execution_time=1,
  dt=1/(K-1), n_weights_per_dim=k)`, library defaults otherwise (α_y = 25,
  β_y = 6.25, no smooth scaling, int_dt = 0.001). The library imitates one demo
  at a time. **Choice**: the forcing-term targets of every demo (the library's
  `determine_forces` for the position, `determine_forces_quaternion` for the
  orientation, each demo with its own start and goal) are regressed jointly by
  least squares on the library's design matrix. On the common time grid this
  equals the mean of the per-demo weights (not a fit to the mean demo). Goal: the
  demos' mean end position and the chordal mean of their end orientations;
  start: the given pose; `open_loop()`.
- **Metrics**, index by index, mean over the starts and then over the sets.
  *orient. nearest demo*: the mean geodesic angle to the demo nearest in
  orientation. *in cone*: the fraction of samples whose orientation lies inside
  the cone of its index (`tlgc.contains(..., orientations=, index=)`) of one
  TLGC model of the same demos (spline; the cone does not depend on the
  section), so every method is judged by the same cone (largest demo-to-mean
  angle + 5 %, at least 1°); *own / between*: from the demos' own starts / from
  the blends. *in demo ball*: TLGC-free, computed by the benchmark: at each
  index, within the largest angle of a demo from the demos' chordal mean (no
  margin; slack 1e-6 relative, round-off). *pos. inside*: the main comparison's
  time-indexed hull of the demos (`benchmarks/compare/demo_space.py`, +5 %);
  *pos. in cylinder*: `tlgc.contains` of the same spline model. *start err.*:
  of the first pose to the requested one (mm / deg); *end err.*: of the last
  pose to the demos' mean end position / chordal mean end orientation.
  *orient. end spread*: the mean pairwise angle of the last orientations over
  the demos' own. *learn*: one fit; *reproduce*: the median over the starts of
  one trajectory. Both after an untimed warm-up of every method.
"""

HEADER = (
    "method",
    "orient. nearest demo [deg]",
    "in cone [%]",
    "cone own / between [%]",
    "in demo ball [%]",
    "pos. inside [%]",
    "pos. in cylinder [%]",
    "start err. [mm / deg]",
    "end err. [mm / deg]",
    "orient. end spread",
    "learn [ms]",
    "reproduce [ms]",
)


@dataclass
class MethodRow:
    """One method on one set: its metrics and times."""

    method: str
    metrics: dict[str, float]
    learn_s: float
    reproduce_s: float
    notes: list[str] = field(default_factory=list)


@dataclass
class SetRun:
    """Every method on one pose set, and how its own demos score."""

    pose_set: PoseSet
    rows: list[MethodRow]
    demos_in_cone: float
    demos_in_ball: float


def pose_set(skill: str, seed: int, n_demos: int, n_points: int) -> PoseSet:
    """The demos of one skill and seed, orientations sign-continuous."""
    positions, orientations = tlgc.data.synthetic_poses(
        skill,  # type: ignore[arg-type]
        n_demos=n_demos,
        n_points=n_points,
        rng=seed,
    )
    q = np.stack([quat.continuous(o, axis=0) for o in orientations])
    return PoseSet(skill, seed, np.stack(positions), q)


def start_poses(demos: PoseSet, n_starts: int) -> tuple[FloatArray, FloatArray, int]:
    """The starts ``(k, 3)``, ``(k, 4)`` of a set and how many are the demos' own."""
    firsts_p, firsts_q = demos.positions[:, 0], demos.orientations[:, 0]
    n_own = min(n_starts, len(firsts_p))
    rng = np.random.default_rng(zlib.crc32(demos.name.encode()))
    weights = rng.dirichlet(np.ones(len(firsts_p)), size=n_starts - n_own)
    blends_q = [chordal_mean(firsts_q, w) for w in weights]
    positions = np.concatenate((firsts_p[:n_own], weights @ firsts_p))
    orientations = np.concatenate((firsts_q[:n_own], np.reshape(blends_q, (-1, 4))))
    return positions, orientations, n_own


def run_set(demos: PoseSet, methods: Sequence[PoseMethod], n_starts: int) -> SetRun:
    """Learn every method once, reproduce from every start, and measure."""
    starts_p, starts_q, n_own = start_poses(demos, n_starts)
    space = demo_space(demos.positions)
    judge = tlgc.encode(
        list(demos.positions), orientations=list(demos.orientations)
    )  # spline, the default
    rows = []
    for method in methods:
        t0 = time.perf_counter()
        fitted = method.learn(demos)
        learn_s = time.perf_counter() - t0
        paths, turns, times = [], [], []
        for p0, q0 in zip(starts_p, starts_q, strict=True):
            t0 = time.perf_counter()
            p, q = method.reproduce(fitted, p0, q0)
            times.append(time.perf_counter() - t0)
            paths.append(p)
            turns.append(q)
        measured = evaluate_poses(
            np.stack(paths),
            np.stack(turns),
            starts_p,
            starts_q,
            demos.positions,
            demos.orientations,
            space,
            judge,
            n_own,
        )
        notes = [
            f"{count} of {n_starts} starts clamped onto the first {what}"
            for count, what in (
                (getattr(fitted, "clamped_position", 0), "section (position)"),
                (getattr(fitted, "clamped_orientation", 0), "cone (orientation)"),
            )
            if count
        ]
        rows.append(
            MethodRow(method.name, measured, learn_s, float(np.median(times)), notes)
        )
    index = np.broadcast_to(
        np.arange(demos.positions.shape[1]), demos.positions.shape[:2]
    )
    inside = tlgc.contains(
        judge, demos.positions, orientations=demos.orientations, index=index
    )
    assert isinstance(inside, tlgc.PoseInside)
    ball = demo_ball(demos.orientations).inside(demos.orientations)
    return SetRun(demos, rows, float(inside.orientation.mean()), float(ball.mean()))


def warm_up(methods: Sequence[PoseMethod]) -> None:
    """Run every method once on a tiny set, so that imports and caches are not timed."""
    tiny = pose_set("pour", 0, 3, 40)
    for method in methods:
        fitted = method.learn(tiny)
        method.reproduce(fitted, tiny.positions[0, 0], tiny.orientations[0, 0])


def run(
    *,
    skills: Sequence[str] = SKILLS,
    seeds: Sequence[int] = SEEDS,
    n_demos: int = N_DEMOS,
    n_points: int = N_POINTS,
    n_starts: int = N_STARTS,
    dmp_weights: Sequence[int] = DMP_WEIGHTS,
    log: bool = False,
) -> list[SetRun]:
    """Every method on every skill and seed (module notes)."""
    methods = pose_methods(tuple(dmp_weights))
    warm_up(methods)
    runs = []
    for skill in skills:
        for seed in seeds:
            t0 = time.perf_counter()
            runs.append(
                run_set(pose_set(skill, seed, n_demos, n_points), methods, n_starts)
            )
            if log:
                print(
                    f"  {skill} seed {seed}: {time.perf_counter() - t0:.1f} s",
                    file=sys.stderr,
                    flush=True,
                )
    return runs


def mean_rows(runs: Sequence[SetRun]) -> list[dict[str, Any]]:
    """Per method, the mean over the runs of every metric and time."""
    out: dict[str, dict[str, list[float]]] = {}
    for one in runs:
        for row in one.rows:
            values = {
                **row.metrics,
                "learn_s": row.learn_s,
                "reproduce_s": row.reproduce_s,
            }
            slot = out.setdefault(row.method, {})
            for key, value in values.items():
                slot.setdefault(key, []).append(value)
    return [
        {"method": method, **{k: float(np.nanmean(v)) for k, v in values.items()}}
        for method, values in out.items()
    ]


def _pct(x: float) -> str:
    return "n/a" if np.isnan(x) else f"{100 * x:.1f}"


def _deg(x: float, digits: int = 2) -> str:
    return f"{np.rad2deg(x):.{digits}f}"


def table(rows: Sequence[dict[str, Any]]) -> str:
    """The markdown table of mean rows (``mean_rows``)."""
    return report.table(
        HEADER,
        [
            (
                r["method"],
                _deg(r["orient_nearest"]),
                _pct(r["in_cone"]),
                f"{_pct(r['in_cone_own'])} / {_pct(r['in_cone_between'])}",
                _pct(r["in_ball"]),
                _pct(r["inside"]),
                _pct(r["in_cylinder"]),
                f"{1e3 * r['start_error']:.1f} / {_deg(r['orient_start_error'])}",
                f"{1e3 * r['end_error']:.1f} / {_deg(r['orient_end_error'])}",
                f"{r['orient_end_spread']:.2f}",
                f"{1e3 * r['learn_s']:.0f}",
                f"{1e3 * r['reproduce_s']:.2f}",
            )
            for r in rows
        ],
    )


def render(
    runs: Sequence[SetRun], info: dict[str, Any], settings: dict[str, Any]
) -> str:
    """The report: machine, how, headline, per skill, notes."""
    skills = list(dict.fromkeys(r.pose_set.skill for r in runs))
    seeds = list(dict.fromkeys(r.pose_set.seed for r in runs))
    demos_cone = [r.demos_in_cone for r in runs]
    demos_ball = [r.demos_in_ball for r in runs]
    parts = [
        "# Orientation: TLGC vs CartesianDMP",
        report.machine_line(info),
        "## How",
        HOW.format(skills=skills, seeds=seeds, n_sets=len(runs), **settings),
        f"## Headline: mean over {len(runs)} sets "
        f"({len(skills)} skills x {len(seeds)} seeds)",
        "The demos themselves: "
        f"{_pct(min(demos_cone))}–{_pct(max(demos_cone))} % in cone, "
        f"{_pct(min(demos_ball))}–{_pct(max(demos_ball))} % in demo ball.",
        table(mean_rows(runs)),
        "## Per skill (mean over the seeds)",
    ]
    for skill in skills:
        picked = [r for r in runs if r.pose_set.skill == skill]
        parts += [f"### {skill}", table(mean_rows(picked))]
    notes = [
        f"- {r.pose_set.name}, {row.method}: {note}"
        for r in runs
        for row in r.rows
        for note in row.notes
    ]
    parts += ["## Notes", "\n".join(notes) if notes else "No start was clamped."]
    return "\n\n".join(parts) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.compare.orientation", description=__doc__
    )
    parser.add_argument(
        "--report",
        type=Path,
        default=None,
        help=f"write the report here (default: {RESULTS}, the committed one the "
        "README's table is tested against, and only with the default settings)",
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    parser.add_argument("--n-points", type=int, default=N_POINTS)
    parser.add_argument("--n-starts", type=int, default=N_STARTS)
    parser.add_argument("--dmp-weights", type=int, nargs="+", default=list(DMP_WEIGHTS))
    args = parser.parse_args(argv)
    try:
        import movement_primitives  # noqa: F401
        import pytransform3d  # noqa: F401  (movement_primitives imports it)
    except ImportError as exc:
        print(
            f"{exc.name} is missing (the baselines extra): {INSTALL}", file=sys.stderr
        )
        return 2
    info = report.machine()
    t0 = time.perf_counter()
    runs = run(
        seeds=args.seeds,
        n_points=args.n_points,
        n_starts=args.n_starts,
        dmp_weights=args.dmp_weights,
        log=True,
    )
    settings = {
        "n_demos": N_DEMOS,
        "n_points": args.n_points,
        "n_starts": args.n_starts,
    }
    text = render(runs, info, settings)
    text += f"\nTotal run time {time.perf_counter() - t0:.0f} s.\n"
    print(text)
    defaults = parser.parse_args([])
    same = all(getattr(args, k) == v for k, v in vars(defaults).items())
    out = args.report or (RESULTS if same else None)
    if out is None:
        print(f"(other settings than the defaults: {RESULTS} is left as it was)")
    else:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
