"""The README's speed table is the one bench_core last printed."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def table_rows(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("| ")]


def test_the_readme_speed_table_is_the_benchmarks_latest_output() -> None:
    results = (ROOT / "benchmarks" / "results" / "bench_core.md").read_text()
    readme = (ROOT / "README.md").read_text()
    speed = readme.split("\n## Speed\n", 1)[1].split("\n## ", 1)[0]
    rows = [r for r in table_rows(results) if "correspondence" not in r]
    assert rows, "bench_core.md holds no table"
    shown = [r for r in table_rows(speed) if "correspondence" not in r]
    # The section also holds other benchmarks' tables (bench_poses): this one is
    # bench_core's rows, in order, from its first.
    start = shown.index(rows[0])
    assert shown[start : start + len(rows)] == rows
    machine = results.splitlines()[0].removeprefix("Machine: ").split(",")[0]
    assert machine in speed
