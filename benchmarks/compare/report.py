"""The machine, the markdown tables, and the JSON of the raw numbers."""

from __future__ import annotations

import math
import os
import platform
from collections.abc import Sequence
from importlib import metadata
from typing import Any

import numpy as np

from benchmarks.compare.quality import SetResult

MM = 1e3  # data units -> milli-units ([m] -> [mm])


def machine() -> dict[str, Any]:
    """CPU model, cores, OS, Python and the versions of the packages measured."""
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        cpu = platform.processor() or "unknown"
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count() or 0
    versions = {}
    for package in (
        "numpy",
        "scipy",
        "tlgc",
        "movement_primitives",
        "pytransform3d",
        "gmr",
        "scikit-learn",
        "matplotlib",
    ):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": versions,
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


def machine_line(info: dict[str, Any]) -> str:
    v = info["versions"]
    load = info.get("load_average")
    load_text = f", load avg {load[0]:.1f} at start" if load else ""
    return (
        f"Machine: {info['cpu']}, {info['usable_cores']} cores, {info['platform']}, "
        f"Python {info['python']}, numpy {v['numpy']}, scipy {v['scipy']}, "
        f"movement_primitives {v['movement_primitives']}, gmr {v['gmr']}, "
        f"scikit-learn {v['scikit-learn']}{load_text}"
    )


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |"]
    lines.append(
        "|" + "|".join("---" if i == 0 else "---:" for i in range(len(header))) + "|"
    )
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _f(value: float | None, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    return f"{value:.{digits}f}"


def _pct(value: float) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    return f"{100 * value:.1f}"


QUALITY_HEADER = (
    "method",
    "inside [%]",
    "own / between [%]",
    "geom. inside [%]",
    "geom. own / between [%]",
    "in cylinder [%]",
    "paths all in [%]",
    "excursion",
    "spread",
    "end spread",
    "nearest demo",
    "own dev.",
    "end err.",
    "start err.",
    "learn [ms]",
    "reproduce [ms]",
)


def set_table(result: SetResult) -> str:
    s = result.demo_set
    demos = s.demos
    unit = "mm" if s.units == "m" else "10⁻³ set units"
    info = result.as_json()
    lines = [
        f"### {s.name} ({s.kind}): {demos.shape[0]} demos x {demos.shape[1]} "
        f"samples, trim {s.trim}; distances in {unit}",
        "",
        f"Demos' spread {info['demo_spread'] * MM:.1f}, end spread "
        f"{info['demo_end_spread'] * MM:.1f}; the 10 starts carry "
        f"{result.start_spread_ratio:.2f} of the demos' initial spread, and the "
        "demos blended with each start's own weights have a spread of "
        f"{result.blend_spread:.2f}. The demos themselves: "
        f"{100 * info['demos_inside_own_space']:.1f} % inside (index), "
        f"{100 * result.demos_geometric:.1f} % (geometric).",
        "",
    ]
    rows = []
    notes = []
    for r in result.results:
        m = r.metrics
        rows.append(
            (
                r.method,
                _pct(m["inside"]),  # type: ignore[arg-type]
                f"{_pct(m['inside_own'])} / {_pct(m['inside_between'])}",  # type: ignore[arg-type]
                _pct(m["geo_inside"]),  # type: ignore[arg-type]
                f"{_pct(m['geo_inside_own'])} / {_pct(m['geo_inside_between'])}",  # type: ignore[arg-type]
                _pct(m["in_cylinder"]),  # type: ignore[arg-type]
                _pct(m["all_inside"]),  # type: ignore[arg-type]
                _f(m["excursion"], 3),  # type: ignore[arg-type]
                _f(m["spread_ratio"]),  # type: ignore[arg-type]
                _f(m["end_spread_ratio"]),  # type: ignore[arg-type]
                _f(m["nearest_demo"] * MM, 1),  # type: ignore[operator]
                _f(m["own_deviation"] * MM, 1),  # type: ignore[operator]
                _f(m["end_error"] * MM, 1),  # type: ignore[operator]
                _f(m["start_error"] * MM, 1),  # type: ignore[operator]
                _f(r.learn_s * 1e3, 1),
                _f(float(np.median(r.reproduce_s)) * 1e3, 2),
            )
        )
        notes += [f"{r.method}: {note}" for note in r.notes]
    lines.append(table(QUALITY_HEADER, rows))
    if notes:
        lines += ["", *[f"- {note}" for note in notes]]
    return "\n".join(lines)


HEADLINE_HEADER = (
    "method",
    "inside [%]",
    "own / between [%]",
    "geom. inside [%]",
    "geom. own / between [%]",
    "in cylinder [%]",
    "paths all in [%]",
    "excursion",
    "spread",
    "end spread",
    "nearest demo [% spread]",
    "own dev. [% spread]",
    "end err. [% spread]",
    "start err. [% spread]",
    "learn [ms]",
    "reproduce [ms]",
)


def headline_rows(results: Sequence[SetResult]) -> list[dict[str, Any]]:
    """Per method, the mean over the sets of the scale-free metrics and times."""
    by_method: dict[str, list[dict[str, float]]] = {}
    for res in results:
        spread = res.as_json()["demo_spread"]
        for r in res.results:
            m = r.metrics
            by_method.setdefault(r.method, []).append(
                {
                    "inside": m["inside"],  # type: ignore[dict-item]
                    "geo_inside": m["geo_inside"],  # type: ignore[dict-item]
                    "geo_inside_own": m["geo_inside_own"],  # type: ignore[dict-item]
                    "geo_inside_between": m["geo_inside_between"],  # type: ignore[dict-item]
                    "in_cylinder": m["in_cylinder"],  # type: ignore[dict-item]
                    "inside_own": m["inside_own"],  # type: ignore[dict-item]
                    "inside_between": m["inside_between"],  # type: ignore[dict-item]
                    "all_inside": m["all_inside"],  # type: ignore[dict-item]
                    "excursion": m["excursion"],  # type: ignore[dict-item]
                    "spread_ratio": m["spread_ratio"],  # type: ignore[dict-item]
                    "end_spread_ratio": m["end_spread_ratio"],  # type: ignore[dict-item]
                    "nearest_demo": m["nearest_demo"] / spread,  # type: ignore[operator]
                    "own_deviation": m["own_deviation"] / spread,  # type: ignore[operator]
                    "end_error": m["end_error"] / spread,  # type: ignore[operator]
                    "start_error": m["start_error"] / spread,  # type: ignore[operator]
                    "learn_s": r.learn_s,
                    "reproduce_s": float(np.median(r.reproduce_s)),
                }
            )
    rows = []
    for method, items in by_method.items():
        row: dict[str, Any] = {"method": method, "n_sets": len(items)}
        for key in items[0]:
            values = np.array([it[key] for it in items], dtype=float)
            finite = values[np.isfinite(values)]
            row[key] = float(finite.mean()) if finite.size else float("nan")
        rows.append(row)
    return rows


def headline_table(rows: Sequence[dict[str, Any]]) -> str:
    return table(
        HEADLINE_HEADER,
        [
            (
                r["method"],
                _pct(r["inside"]),
                f"{_pct(r['inside_own'])} / {_pct(r['inside_between'])}",
                _pct(r["geo_inside"]),
                f"{_pct(r['geo_inside_own'])} / {_pct(r['geo_inside_between'])}",
                _pct(r["in_cylinder"]),
                _pct(r["all_inside"]),
                _f(r["excursion"], 3),
                _f(r["spread_ratio"]),
                _f(r["end_spread_ratio"]),
                _f(100 * r["nearest_demo"], 0),
                _f(100 * r["own_deviation"], 1),
                _f(100 * r["end_error"], 0),
                _f(100 * r["start_error"], 0),
                _f(r["learn_s"] * 1e3, 0),
                _f(r["reproduce_s"] * 1e3, 2),
            )
            for r in rows
        ],
    )


def tuning_table(results: Sequence[SetResult]) -> str:
    """Per family and set: the range of 'inside' and of 'spread' over its settings."""
    families = ("TLGC fixed", "TLGC convergent", "DMP", "ProMP", "GMR")
    rows = []
    for family in families:
        row = [family]
        for res in results:
            picked = [
                r
                for r in res.results
                if (
                    r.family == family
                    or (r.family == "TLGC" and family == f"TLGC {r.setting.split()[1]}")
                )
            ]
            inside = [100 * r.metrics["inside"] for r in picked]  # type: ignore[operator]
            spread = [r.metrics["spread_ratio"] for r in picked]
            if not picked:
                row.append("not run")
                continue
            row.append(
                f"{min(inside):.0f}–{max(inside):.0f} / "
                f"{min(spread):.2f}–{max(spread):.2f}"  # type: ignore[type-var]
            )
        rows.append(row)
    header = ["family (settings)", *[r.demo_set.name for r in results]]
    return table(header, rows)


def speed_tables(speed: dict[str, Any]) -> str:
    out = []
    have = speed["available"]
    for axis, label in (("N", "samples N"), ("n", "demos n")):
        part = speed[axis]
        fixed = (
            f"n = {part['n_demos']} demos"
            if axis == "N"
            else f"N = {part['n_points']} samples"
        )
        values = part["values"]
        header = [
            "step",
            *[f"{label.split()[1]}={v} [ms]" for v in values],
            "growth b",
            "b, 2 largest",
        ]
        rows, errors = [], []
        for name, row in part["rows"].items():
            times = dict(zip(row["x"], row["t"], strict=True))
            cells = [_f(times[v] * 1e3, 2) if v in times else "fail" for v in values]
            rows.append(
                [name, *cells, _f(row["exponent"], 2), _f(row["exponent_tail"], 2)]
            )
            errors += [f"{name}: {e}" for e in row["errors"]]
        out.append(
            f"#### Growing {label} ({fixed}; best of up to 5 runs; "
            f"t ~ {axis}^b fitted by least squares on log-log)\n\n"
            + table(header, rows)
        )
        if errors:
            out.append("Failures:\n\n" + "\n".join(f"- {e}" for e in errors))
    missing = [k for k, ok in have.items() if not ok]
    if missing:
        out.append(
            "Not timed, absent from this tlgc: "
            + ", ".join(
                {
                    "generalize": "generalization (no tlgc.generalize)",
                    "obstacles": "obstacle avoidance (no tlgc.Sphere / "
                    "reproduce(obstacles=...))",
                }[k]
                for k in missing
            )
        )
    return "\n\n".join(out)


def jsonable(value: Any) -> Any:
    """Plain JSON types; NaN and infinities become None."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value
