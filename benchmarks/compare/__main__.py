"""``python -m benchmarks.compare``: run the comparison, print tables, write files."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from benchmarks.compare import datasets, figures, quality, report, speed, targets
from benchmarks.compare.methods import require_baselines

ROOT = Path(__file__).resolve().parents[2]
SERVICES_SCRIPT = ROOT / "benchmarks" / "bench_services.py"
RESULTS = ROOT / "benchmarks" / "results" / "compare.md"

FORMULATIONS = """\
- **Same data, same starts.** Every method learns from the trimmed demonstrations
  and is judged on them; time is the sample index scaled to [0, 1] (the data has
  no time stamps). 10 starts per set: each demo's own first point, then seeded
  Dirichlet(1,…,1) convex combinations of the demos' first points.
- **TLGC**: `tlgc.encode(raw, cross_section, trim)`, `tlgc.reproduce(model,
  start, strategy="fixed"|"convergent", correspondence="demos"|"polar")`.
  `"polar"` is the paper's (the start's polar coordinates in the first section);
  `"demos"` blends the demos index by index with the start's barycentric weights
  among their 3-D first points (`tlgc.barycentric`: a Delaunay triangulation of
  them, the start's depth moved into the depths they span), drawn towards the
  directrix where the cylinder needs it (`tlgc.blend_factors`; the start hull
  and the blend factors are computed in *learn*). Both start exactly at the
  start and join the skill through the cylinder's lead-in; a start outside the
  first section (and, for `"demos"`, outside the demos' start hull) is moved
  onto its boundary (`outside="clamp"`, counted in the notes).
- **DMP**: `movement_primitives.dmp.DMP` (Ijspeert 2013 transformation system,
  library defaults α_y = 25, β_y = 6.25, no smooth scaling, τ = 1), fitted to
  *all* demos at once: the forcing-term targets of every demo (the library's
  `determine_forces`, each demo with its own start and goal) regressed jointly by
  least squares, which on the common time grid is the mean of the per-demo
  weights. Goal = the demos' mean end point, start = the given start. This is a
  multi-demonstration DMP in the spirit of the paper's Calinon et al. (2010)
  variant, not that formulation (whose "attractors" are spring-damper attractor
  positions; here the setting is the number of basis functions per dimension).
- **ProMP**: `movement_primitives.promp.ProMP(3, k).imitate(...)` (its EM over
  all demos), then `condition_position(start, t=0)` with zero observation noise;
  the reproduction is the conditioned mean.
- **GMM/GMR**: GMM over (t, x, y, z) fitted by scikit-learn's `GaussianMixture`
  (full covariances, k-means init, seed 0; gmr's own EM took 7–21 s per fit on
  these sizes), regression by `gmr.GMM.predict` on t. Unmodified GMR gives *one*
  path whatever the start; **modification**: the start offset p0 − μ(0) is added
  with the weight 1 − (10t³ − 15t⁴ + 6t⁵), so the path starts at p0 and ends on
  μ(1). **GMR OAS**: unmodified, `gmr.GMM.from_samples(...,
  oracle_approximating_shrinkage=True)` (gmr's own EM), one path for every start.
- **ProMP** also runs with 10 and 20 basis functions on every set.
- **Settings** are the paper's §5.3 ones: 2, 4, 8 (Fig. 11) on the synthetic sets,
  5, 10 (Fig. 12) on the paper's real sets; TLGC has none beyond the section type.
- **Metrics.** *inside*: fraction of all reproduced points inside the
  demonstration space, defined without TLGC: at each index, the convex hull of the
  demos' points projected on the plane normal to the mean demo's tangent, inflated
  by 5 % about its centroid (slack 1e-6 of the bounding-box diagonal, round-off
  only). *geom. inside*: the same without time: the 2-D hull of the demos'
  crossings of each section plane of the set's TLGC spline cylinder, inflated
  by 5 %; a point is inside when its coordinates in one of the two planes around
  it lie in that plane's hull (a reference, not a target: the demos themselves
  are not all inside). *in cylinder*: fraction of points inside `tlgc.contains`
  of the method's own cylinder (TLGC) or of the set's spline cylinder (the
  others). *paths all in*: reproductions inside at every index. *excursion*: mean
  distance outside that hull (0 inside) over the hulls' mean size (centroid to
  farthest vertex). *spread*: mean pairwise distance of the 10 reproductions
  (index by index) over the demos' own; *end spread*: the same for the last
  points. *nearest demo*: mean index-by-index distance of a reproduction to its
  nearest demo; *own dev.*: of the reproduction from a demo's own first point to
  that demo. *end err.*: distance of the last point to the demos' mean goal;
  *start err.*: of the first point to the requested start. Means over the 10
  starts. *learn*: one fit; *reproduce*: median over the 10 starts of one
  trajectory each.
"""


TARGETS = f"""\
Each row: TLGC with `correspondence="demos"` on one set and cross-section.
*inside, fixed*: the index test from the ten starts; *hull starts in
cylinder*: `tlgc.contains` of its own cylinder from {targets.N_HULL} more
starts in the demos' start hull (the convex hull of their first points:
Dirichlet(1) and Dirichlet(0.3) blends of them, and blends at depths drawn
from those the hull spans there); *section starts in cylinder*: the same from
{targets.N_SECTION} starts uniform over the first cross-section
(`tlgc.sample_starts`, mostly outside the start hull); *spread, fixed*
against ProMP 20's in the same run and against the demos blended with each
of the ten starts' own (generating) weights; *own dev.*: the mean distance of
the reproduction from a demo's first point to that demo; *start err., max*:
over the ten starts, fixed and convergent; *end err., convergent*: the mean
over the ten starts. The last rows: per section, the mean over the real sets
(the largest start error; the spreads to four digits). Targets: inside >= 99 %,
hull starts 100 %, spread >= ProMP 20's (on the mean over the real sets: on
three of them ProMP 20's spread exceeds that of the demos blended at the
starts' own weights, which no blend of the demos at those weights can pass),
own dev. <= 5 %, start err. <= 1e-9 m, end err. <= 1 %."""


def run_services(n: int) -> dict[str, Any]:
    """Run benchmarks/bench_services.py (another engineer's) and capture its table."""
    if not SERVICES_SCRIPT.is_file():
        return {"status": "absent", "output": f"{SERVICES_SCRIPT} does not exist"}
    command = [sys.executable, str(SERVICES_SCRIPT), "--n", str(n)]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(
            command, cwd=ROOT, capture_output=True, text=True, timeout=600, check=False
        )
    except subprocess.TimeoutExpired:
        return {"status": "timeout", "command": command, "output": ""}
    status = "ok" if proc.returncode == 0 else f"exit {proc.returncode}"
    output = proc.stdout if proc.returncode == 0 else proc.stdout + proc.stderr[-3000:]
    return {
        "status": status,
        "command": command,
        "seconds": time.perf_counter() - t0,
        "output": output,
    }


def _full_run(args: argparse.Namespace) -> bool:
    """Whether the run makes the whole committed report (no part left out)."""
    return not (args.sets or args.no_baselines or args.skip_speed or args.skip_services)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line's options."""
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.compare", description=__doc__
    )
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "benchmarks")
    parser.add_argument(
        "--report",
        type=Path,
        default=None,
        help=f"also write the printed report here (default: {RESULTS}, the "
        "committed one the README's tables are tested against, and only for a "
        "full run: every set, the baselines, the speed and the services)",
    )
    parser.add_argument("--sets", nargs="*", help="only these sets (default: all)")
    parser.add_argument("--skip-speed", action="store_true", help="skip the scaling")
    parser.add_argument(
        "--skip-services", action="store_true", help="skip bench_services.py"
    )
    parser.add_argument(
        "--services-n", type=int, default=200, help="requests per services row"
    )
    parser.add_argument(
        "--no-baselines", action="store_true", help="TLGC only (no extra needed)"
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    t_start = time.perf_counter()
    baselines = not args.no_baselines
    if baselines:
        require_baselines()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    info = report.machine()
    log = sys.stderr

    sets, skipped = datasets.load_sets()
    if args.sets:
        sets = [s for s in sets if s.name in args.sets]
    for message in skipped:
        print(f"NOTE: {message}", file=log)
    print(f"Quality: {len(sets)} sets", file=log, flush=True)
    quality.warm_up(baselines)
    results, checks = [], []
    for demo_set in sets:
        t0 = time.perf_counter()
        results.append(quality.run_set(demo_set, baselines=baselines, log=False))
        checks.append(targets.hull_check(results[-1]))
        print(
            f"  {demo_set.name}: {time.perf_counter() - t0:.1f} s", file=log, flush=True
        )

    written = []
    by_name = {r.demo_set.name: r for r in results}
    if baselines and "fig11_lines" in by_name:
        figures.figure_11(by_name["fig11_lines"], out / "fig11_lines.png")
        written.append("fig11_lines.png")
    if baselines and "alpha" in by_name:
        figures.figure_12(by_name["alpha"], out / "fig12_alpha.png")
        written.append("fig12_alpha.png")
    if results:
        figures.summary_figure(results, out / "summary.png")
        written.append("summary.png")

    speed_results = None
    if not args.skip_speed:
        print("Speed: core steps", file=log, flush=True)
        speed_results = speed.run_speed()
        figures.scaling_figure(speed_results, out / "scaling.png")
        written.append("scaling.png")

    services = None
    if not args.skip_services:
        print("Services: bench_services.py", file=log, flush=True)
        services = run_services(args.services_n)

    real = [r for r in results if r.demo_set.kind == "real"]
    headline_sets = real or results
    headline = report.headline_rows(headline_sets)
    scope = (
        "the paper's five real sets"
        if real
        else "the synthetic sets (real data absent)"
    )
    parts = [
        "# TLGC vs DMP, ProMP and GMM/GMR",
        report.machine_line(info),
        *[f"NOTE: {m}" for m in skipped],
        "## How",
        FORMULATIONS,
        f"## Headline: mean over {scope}",
        "Distances in % of each set's demo spread; times in ms on the machine above.",
        report.headline_table(headline),
        '## Targets of `correspondence="demos"` (issue 11), per set',
        TARGETS,
        targets.targets_table(results, checks) if results else "(no sets)",
        "## Sensitivity to the setting: min–max of inside [%] / spread over settings",
        "TLGC: over the three cross-sections; baselines: over their components / "
        "basis functions.",
        report.tuning_table(results) if results else "(no sets)",
        "## Per set",
        *[report.set_table(r) for r in results],
    ]
    if speed_results is not None:
        parts += ["## Speed of the core steps", report.machine_line(info)]
        parts.append(report.speed_tables(speed_results))
    if services is not None:
        parts += [
            "## Services round trips (benchmarks/bench_services.py)",
            report.machine_line(info),
            f"Status: {services['status']}",
            "```\n" + services["output"].rstrip() + "\n```",
        ]
    elapsed = time.perf_counter() - t_start
    parts.append(
        f"Total run time {elapsed:.0f} s. Files in {out}: " + ", ".join(written)
    )
    text = "\n\n".join(parts) + "\n"
    print(text)
    (out / "report.md").write_text(text, encoding="utf-8")
    report_path = args.report or (RESULTS if _full_run(args) else None)
    if report_path is None:
        print(f"NOTE: a partial run; {RESULTS} is left as it was", file=log)
    else:
        report_path.parent.mkdir(parents=True, exist_ok=True)
        report_path.write_text(text, encoding="utf-8")
    payload = {
        "machine": info,
        "skipped": skipped,
        "headline_scope": scope,
        "headline": headline,
        "sets": [r.as_json() for r in results],
        "hull_checks": checks,
        "speed": speed_results,
        "services": services,
        "elapsed_s": elapsed,
        "figures": written,
    }
    with open(out / "results.json", "w", encoding="utf-8") as f:
        json.dump(report.jsonable(payload), f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
