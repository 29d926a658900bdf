"""The orientation comparison (TLGC vs CartesianDMP): a tiny run, the README table.

The run needs movement_primitives (the optional ``baselines`` extra) and is
skipped without it; the metric's and the README's tests need only numpy and tlgc.
The README's table is copied from the committed report
``benchmarks/results/compare_orientation.md``: a stale README fails here.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from benchmarks.compare import orientation, report
from benchmarks.compare.pose_methods import chordal_mean, to_wxyz, to_xyzw
from benchmarks.compare.pose_metrics import demo_ball
from tlgc import quaternions as quat

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results" / "compare_orientation.md"
README = ROOT / "README.md"
SETTINGS = {"n_demos": 3, "n_points": 50, "n_starts": 4}


@pytest.fixture(scope="module")
def runs() -> list[orientation.SetRun]:
    pytest.importorskip("movement_primitives")
    pytest.importorskip("pytransform3d")
    return orientation.run(seeds=(0,), dmp_weights=(10,), **SETTINGS)


def _rows(run: orientation.SetRun) -> dict[str, dict[str, float]]:
    return {row.method: row.metrics for row in run.rows}


def test_scalar_first_and_scalar_last_round_trip() -> None:
    q = np.array([0.1, 0.2, 0.3, 0.9])
    np.testing.assert_array_equal(to_wxyz(q), [0.9, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(to_xyzw(to_wxyz(q)), q)


def test_the_demos_lie_in_their_ball_and_a_turned_tool_does_not() -> None:
    demos = orientation.pose_set("pick", 1, 4, 60)
    ball = demo_ball(demos.orientations)
    assert ball.inside(demos.orientations).all()
    # Half a turn about x at every index: far outside any ball of a few degrees.
    flip = np.array([1.0, 0.0, 0.0, 0.0])
    turned = quat.multiply(demos.orientations, flip)
    assert not ball.inside(turned).any()


def test_blended_start_orientations_lie_between_the_demos_starts() -> None:
    demos = orientation.pose_set("pour", 2, 4, 60)
    _, starts, n_own = orientation.start_poses(demos, 8)
    firsts = demos.orientations[:, 0]
    np.testing.assert_allclose(starts[:n_own], firsts)
    radius = quat.angle_between(chordal_mean(firsts), firsts).max()
    assert (quat.angle_between(chordal_mean(firsts), starts) <= radius + 1e-9).all()


def test_every_method_of_every_skill_is_measured(
    runs: list[orientation.SetRun],
) -> None:
    assert [r.pose_set.skill for r in runs] == list(orientation.SKILLS)
    names = [
        f"TLGC {kind} {strategy}"
        for kind in ("circle", "ellipse", "spline")
        for strategy in ("fixed", "convergent")
    ] + ["CartesianDMP 10 bf"]
    for run in runs:
        assert list(_rows(run)) == names
        assert run.demos_in_cone == 1.0
        assert run.demos_in_ball == 1.0


def test_tlgc_fixed_from_the_demos_own_starts_stays_inside(
    runs: list[orientation.SetRun],
) -> None:
    for run in runs:
        for kind in ("circle", "ellipse", "spline"):
            fixed = _rows(run)[f"TLGC {kind} fixed"]
            assert fixed["in_cone_own"] == 1.0
            assert fixed["orient_start_error"] < 1e-9


def test_every_method_starts_at_its_start_and_the_convergent_ones_end_together(
    runs: list[orientation.SetRun],
) -> None:
    for run in runs:
        rows = _rows(run)
        for metrics in rows.values():
            assert metrics["orient_start_error"] < 1e-6
            assert metrics["start_error"] < 1e-9
            assert metrics["orient_nearest"] < np.deg2rad(20.0)
        for name in ("TLGC spline convergent", "CartesianDMP 10 bf"):
            assert rows[name]["orient_end_spread"] < 0.1
        assert rows["TLGC spline fixed"]["orient_end_spread"] > 0.3


def test_the_report_has_the_headline_and_names_the_machine(
    runs: list[orientation.SetRun],
) -> None:
    text = orientation.render(runs, report.machine(), SETTINGS)
    assert re.search(r"Machine: .+, \d+ cores, .*Python \d+\.\d+", text)
    headline = _tables(_section(text, "## Headline"))
    assert len(headline) == 1
    assert len(headline[0].splitlines()) == 2 + 7  # header, rule, 7 methods


def _tables(text: str) -> list[str]:
    """Every markdown table (consecutive lines starting with '|') in ``text``."""
    return [
        block.strip()
        for block in re.findall(r"(?:^\|.*\|[ \t]*\n?)+", text, flags=re.M)
    ]


def _section(text: str, title: str) -> str:
    start = text.index(title)
    end = text.find("\n## ", start + 1)
    return text[start:] if end < 0 else text[start:end]


def test_readme_orientation_table_is_the_committed_headline() -> None:
    committed = _tables(_section(RESULTS.read_text(encoding="utf-8"), "## Headline"))
    readme = _tables(
        _section(
            README.read_text(encoding="utf-8"), "## Orientation: TLGC vs CartesianDMP"
        )
    )
    assert len(committed) == 1
    assert readme == committed
