"""The numbers the README's benchmark sections quote come from the benchmarks.

Tables are checked cell for cell elsewhere (``test_compare_report.py``,
``test_speed_table.py``, ``test_poses_table.py``); here every decimal number of
the prose around them must be printed in that section's committed results. A
target (a number after ``≤`` or ``≥``) is the issue's, not a measurement.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"
SECTIONS = {
    "## Against DMP, ProMP and GMM/GMR": ("compare.md",),
    "## Orientation: TLGC vs CartesianDMP": ("compare_orientation.md",),
    "## Speed": ("bench_core.md", "bench_poses.md"),
}
# A decimal number, not part of a word, a version or a longer number.
NUMBER = re.compile(r"(?<![\w.≤≥])(?<![≤≥] )\d+\.\d+(?:e-?\d+)?(?!\d|\.\d)")


def section(title: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index(title)
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def prose(text: str) -> str:
    return "\n".join(line for line in text.splitlines() if not line.startswith("|"))


def printed(number: str, report: str) -> bool:
    return re.search(rf"(?<![\d.]){re.escape(number)}(?!\d)", report) is not None


@pytest.mark.parametrize("title", SECTIONS)
def test_every_number_in_the_prose_is_in_the_results(title: str) -> None:
    report = "".join(
        (RESULTS / name).read_text(encoding="utf-8") for name in SECTIONS[title]
    )
    text = prose(section(title))
    numbers = set(NUMBER.findall(text))
    assert numbers, f"no number found in {title!r}"
    missing = sorted(n for n in numbers if not printed(n, report))
    assert not missing, f"{title!r} quotes numbers its results do not print: {missing}"


def test_a_number_the_results_do_not_print_is_caught() -> None:
    assert printed("0.582", "| 0.582 |")
    assert not printed("0.58", "| 0.582 |")
    assert not printed("2.1e-16", "2.0e-16")
    assert NUMBER.findall("target ≤ 1.5× and ≥ 0.99, got 1.26.") == ["1.26"]
    assert NUMBER.findall("Python 3.11.7, numpy 2.4.6") == []
