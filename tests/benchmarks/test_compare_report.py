"""The comparison's geometric test, its TLGC rows, and the README's tables.

The README's comparison tables are copied from the committed report
``benchmarks/results/compare.md`` (the printed output of ``./benchmarks/run``):
a stale README fails here.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import tlgc
from benchmarks.compare.datasets import DemoSet
from benchmarks.compare.geometric_space import geometric_space
from benchmarks.compare.methods import tlgc_method
from benchmarks.compare.quality import run_set
from benchmarks.compare.targets import hull_check, targets_table

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results" / "compare.md"
README = ROOT / "README.md"


@pytest.fixture(scope="module")
def model() -> tlgc.GeneralizedCylinder:
    demos = tlgc.data.synthetic_demos(
        "helix", n_demos=4, n_points=120, rng=np.random.default_rng(2)
    )
    return tlgc.encode(demos)


def test_points_on_the_planes_inside_the_crossings_hulls_are_inside(
    model: tlgc.GeneralizedCylinder,
) -> None:
    space = geometric_space(model)
    # The directrix lies inside every hull of crossings (their mean is near it);
    # points far off the skill are outside.
    inside = space.inside(model.directrix[None])
    assert inside.mean() >= 0.95
    far = (
        model.directrix
        + 10.0 * model.sections.max_radius()[:, None] * (model.frames[:, :, 1])
    )
    assert not space.inside(far[None]).any()


@pytest.mark.parametrize("correspondence", tlgc.CORRESPONDENCES)
def test_tlgc_rows_start_at_the_start(correspondence: str) -> None:
    demos = np.stack(
        tlgc.data.synthetic_demos(
            "helix", n_demos=4, n_points=80, rng=np.random.default_rng(5)
        )
    )
    demo_set = DemoSet("smoke", "synthetic", demos, (0, 0), (4,))
    method = tlgc_method("spline", "fixed", correspondence)
    fitted = method.learn(demo_set)
    start = demos[:, 0].mean(axis=0)
    path = method.reproduce(fitted, start)
    assert path.shape == demos.shape[1:]
    np.testing.assert_allclose(path[0], start, atol=1e-9)


def _tables(text: str) -> list[str]:
    """Every markdown table (consecutive lines starting with '|') in ``text``."""
    return [
        block.strip()
        for block in re.findall(r"(?:^\|.*\|[ \t]*\n?)+", text, flags=re.M)
    ]


def _comparison_section(text: str) -> str:
    start = text.index("## Against DMP, ProMP and GMM/GMR")
    end = text.index("\n## ", start + 1)
    return text[start:end]


def test_readme_comparison_tables_are_the_committed_reports() -> None:
    report = _tables(RESULTS.read_text(encoding="utf-8"))
    readme = _tables(_comparison_section(README.read_text(encoding="utf-8")))
    assert readme, "the README's comparison section has no table"
    for table in readme:
        assert table in report, f"README table not in {RESULTS.name}:\n{table}"


def test_the_committed_report_names_the_machine() -> None:
    text = RESULTS.read_text(encoding="utf-8")
    assert re.search(r"Machine: .+, \d+ cores, .*Python \d+\.\d+", text)


def test_targets_table_ends_with_the_mean_of_the_real_sets() -> None:
    results = []
    for seed, kind in ((3, "real"), (4, "real"), (5, "synthetic")):
        demos = np.stack(
            tlgc.data.synthetic_demos(
                "arc", n_demos=3, n_points=60, rng=np.random.default_rng(seed)
            )
        )
        demo_set = DemoSet(f"set{seed}", kind, demos, (0, 0), (4,))
        results.append(run_set(demo_set, baselines=False, log=False))
    checks = [hull_check(r) for r in results]
    lines = targets_table(results, checks).splitlines()
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]
    assert [r[:2] for r in rows[-3:]] == [
        ["mean of 2 real sets", s] for s in ("circle", "ellipse", "spline")
    ]
    for section, mean in zip(("circle", "ellipse", "spline"), rows[-3:], strict=True):
        real = [r for r in rows if r[1] == section and r[0] in ("set3", "set4")]
        # The spread is the mean of the real sets' (not the synthetic one's).
        spreads = [float(r[5]) for r in real]
        assert float(mean[5]) == pytest.approx(np.mean(spreads), abs=1e-3)
        assert mean[6] == "not run"
        # The start error is the worst of them.
        assert float(mean[9]) == max(float(r[9]) for r in real)


@pytest.mark.parametrize(
    ("flags", "full"),
    [
        ([], True),
        (["--sets", "reaching1"], False),
        (["--no-baselines"], False),
        (["--skip-speed"], False),
        (["--skip-services"], False),
    ],
)
def test_only_a_full_run_rewrites_the_committed_report(
    flags: list[str], full: bool
) -> None:
    # A partial run (a few sets, no baselines, no speed or services tables)
    # would leave the committed report with parts missing: it writes out/ only.
    from benchmarks.compare.__main__ import _full_run, parse_args

    args = parse_args(flags)
    assert args.report is None
    assert _full_run(args) is full
