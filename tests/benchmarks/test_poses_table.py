"""The README's table of what orientations cost is the one bench_poses last printed."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _rows(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("| ")]


def test_the_readme_poses_table_is_the_benchmarks_latest_output() -> None:
    results = (ROOT / "benchmarks" / "results" / "bench_poses.md").read_text()
    speed = (ROOT / "README.md").read_text().split("\n## Speed\n", 1)[1]
    speed = speed.split("\n## ", 1)[0]
    rows = _rows(results)
    assert any("encode with orientations" in r for r in rows)
    start = _rows(speed).index(rows[0])
    assert _rows(speed)[start : start + len(rows)] == rows
    machine = next(
        line for line in results.splitlines() if line.startswith("Machine: ")
    )
    assert machine.removeprefix("Machine: ").split(",")[0] in speed
