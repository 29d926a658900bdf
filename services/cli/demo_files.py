"""Read demonstrations from files: ``.npz``, ``.json``, or a folder of ``.csv``.

Each format may carry the tool's orientation at every point, as unit
quaternions scalar-last ``(x, y, z, w)`` (ROS's, Foxglove's and scipy's order):

* ``.npz``: an array ``demos`` of shape (n_demos, n, 3), [m]; optionally
  ``times`` of shape (n_demos, n), [s], and ``orientations`` of shape
  (n_demos, n, 4). No pickled objects. A model file (:func:`tlgc.save`, which
  keeps the aligned demos too) is refused.
* ``.json``: ``{"demos": [[[x, y, z], ...], ...], "times": [[t, ...], ...],
  "orientations": [[[qx, qy, qz, qw], ...], ...]}`` (``times`` and
  ``orientations`` optional; lengths may differ between demos), or just the
  list of demos.
* a folder: one ``.csv`` file per demonstration, in name order. A header line
  naming the columns (``t``, ``x``, ``y``, ``z``, ``qx``, ``qy``, ``qz``,
  ``qw``, in any order) is read by name; without one the columns are
  ``x,y,z`` or ``t,x,y,z``, then ``qx,qy,qz,qw`` for 7 or 8 columns. A header
  with other names is skipped for 3 or 4 columns, and refused for more, whose
  quaternion order it would leave to a guess.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Final, NamedTuple

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

POSITION_COLUMNS: Final = ("x", "y", "z")
QUATERNION_COLUMNS: Final = ("qx", "qy", "qz", "qw")
TIME_COLUMN: Final = "t"
KNOWN_COLUMNS: Final = frozenset((TIME_COLUMN, *POSITION_COLUMNS, *QUATERNION_COLUMNS))
# Columns without a header, by how many there are.
UNNAMED_COLUMNS: Final = {
    3: POSITION_COLUMNS,
    4: (TIME_COLUMN, *POSITION_COLUMNS),
    7: (*POSITION_COLUMNS, *QUATERNION_COLUMNS),
    8: (TIME_COLUMN, *POSITION_COLUMNS, *QUATERNION_COLUMNS),
}


class DemoFileError(ValueError):
    """A demonstration file is missing or malformed; the message says which and how."""


class Demos(NamedTuple):
    """Demonstrations read from a file.

    Attributes
    ----------
    demos : list of array, each (n_i, 3), [m]
    times : list of array, each (n_i,), [s], or None
    orientations : list of array, each (n_i, 4), or None
        Unit quaternions, scalar-last ``(x, y, z, w)`` (their norms are the
        learn request's to check).
    """

    demos: list[FloatArray]
    times: list[FloatArray] | None
    orientations: list[FloatArray] | None


def load_demos(path: str | Path) -> Demos:
    """Read demonstrations, their optional time stamps and orientations.

    Parameters
    ----------
    path : str or Path
        An ``.npz`` or ``.json`` file, or a folder of ``.csv`` files.

    Returns
    -------
    Demos

    Raises
    ------
    DemoFileError
    """
    path = Path(path)
    if path.is_dir():
        return _load_csv_folder(path)
    if not path.is_file():
        raise DemoFileError(f"{path}: no such file or folder")
    if path.suffix == ".npz":
        return _load_npz(path)
    if path.suffix == ".json":
        return _load_json(path)
    raise DemoFileError(
        f"{path}: expected a .npz or .json file, or a folder of .csv files"
    )


def _load_npz(path: Path) -> Demos:
    try:
        with np.load(path, allow_pickle=False) as data:
            if "header" in data and "directrix" in data:
                raise DemoFileError(
                    f"{path}: this is a tlgc model file (tlgc.save: header, "
                    "directrix, sections), not demonstrations; learn from the "
                    "demonstrations themselves, or load the model with tlgc.load"
                )
            if "demos" not in data:
                raise DemoFileError(
                    f"{path}: no array 'demos' (has {sorted(data.files)})"
                )
            arrays = {
                k: np.asarray(data[k], dtype=np.float64)
                for k in ("demos", "times", "orientations")
                if k in data
            }
    except (OSError, ValueError) as exc:
        if isinstance(exc, DemoFileError):
            raise
        raise DemoFileError(f"{path}: cannot read it as .npz ({exc})") from exc
    demos = arrays["demos"]
    if demos.ndim != 3 or demos.shape[2] != 3:
        raise DemoFileError(
            f"{path}: 'demos' must have shape (n_demos, n, 3), got {demos.shape}"
        )
    times, turns = arrays.get("times"), arrays.get("orientations")
    if times is not None and times.shape != demos.shape[:2]:
        raise DemoFileError(
            f"{path}: 'times' must have shape {demos.shape[:2]}, got {times.shape}"
        )
    if turns is not None and turns.shape != (*demos.shape[:2], 4):
        raise DemoFileError(
            f"{path}: 'orientations' must have shape {(*demos.shape[:2], 4)} "
            f"(quaternions x, y, z, w), got {turns.shape}"
        )
    return Demos(
        list(demos),
        list(times) if times is not None else None,
        list(turns) if turns is not None else None,
    )


def _load_json(path: Path) -> Demos:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except RecursionError:
        raise DemoFileError(
            f"{path}: cannot read it as JSON (nested too deeply; demos are lists "
            "of [x, y, z])"
        ) from None
    except (OSError, ValueError) as exc:
        raise DemoFileError(f"{path}: cannot read it as JSON ({exc})") from exc
    fields = doc if isinstance(doc, dict) else {"demos": doc}
    raw_demos = fields.get("demos")
    if not isinstance(raw_demos, list) or not raw_demos:
        raise DemoFileError(f"{path}: expected a non-empty list 'demos'")
    demos = _json_arrays(path, "demos", raw_demos, 3, "[x, y, z]")
    times = None
    if fields.get("times") is not None:
        times = _json_arrays(path, "times", fields["times"], None, "numbers")
    turns = None
    if fields.get("orientations") is not None:
        raw = fields["orientations"]
        turns = _json_arrays(path, "orientations", raw, 4, "[qx, qy, qz, qw]")
        _check_counts(path, demos, turns)
    return Demos(demos, times, turns)


def _json_arrays(
    path: Path, name: str, value: object, width: int | None, row: str
) -> list[FloatArray]:
    """Return a JSON list of per-demo lists as float arrays of rows of ``width``."""
    if not isinstance(value, list):
        raise DemoFileError(f"{path}: '{name}' must be a list of lists of {row}")
    out = []
    for i, item in enumerate(value):
        expected = "a list of numbers" if width is None else f"a list of {row}"
        arr = _numbers(path, f"{name}[{i}]", item, expected)
        if width is not None and (arr.ndim != 2 or arr.shape[1] != width):
            raise DemoFileError(
                f"{path}: {name}[{i}] must be a list of {row}, got {arr.shape}"
            )
        out.append(arr)
    return out


def _check_counts(path: Path, demos: list[FloatArray], turns: list[FloatArray]) -> None:
    """Refuse orientations that are not one a point of each demonstration."""
    if len(turns) != len(demos):
        raise DemoFileError(
            f"{path}: 'orientations' has {len(turns)} entries, 'demos' {len(demos)}"
        )
    for i, (q, d) in enumerate(zip(turns, demos, strict=True)):
        if len(q) != len(d):
            raise DemoFileError(
                f"{path}: orientations[{i}] has {len(q)} quaternions, demos[{i}] "
                f"{len(d)} points"
            )


def _numbers(path: Path, name: str, value: object, expected: str) -> FloatArray:
    """Return ``value`` (from JSON) as a float64 array if it holds only numbers."""
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError, RecursionError):
        arr = np.asarray(None)
    if arr.dtype.kind not in "iuf":
        raise DemoFileError(f"{path}: {name} must be {expected} (numbers only)")
    return arr.astype(np.float64)


def _load_csv_folder(folder: Path) -> Demos:
    files = sorted(folder.glob("*.csv"))
    if not files:
        raise DemoFileError(f"{folder}: no .csv files")
    read = [_read_csv(f) for f in files]
    demos = [np.ascontiguousarray(c[POSITION_COLUMNS]) for c in read]
    per_file = {
        "a time column": [c.get(TIME_COLUMN) for c in read],
        "quaternion columns": [c.get(QUATERNION_COLUMNS) for c in read],
    }
    found: dict[str, list[FloatArray] | None] = {}
    for what, values in per_file.items():
        if all(v is None for v in values):
            found[what] = None
        elif any(v is None for v in values):
            raise DemoFileError(f"{folder}: some files have {what} and others do not")
        else:
            found[what] = [np.ascontiguousarray(v) for v in values if v is not None]
    return Demos(demos, found["a time column"], found["quaternion columns"])


def _read_csv(path: Path) -> dict[str | tuple[str, ...], FloatArray]:
    """Return the columns of one demonstration: positions, time, quaternions."""
    try:
        with path.open(encoding="utf-8") as fh:
            first = fh.readline()
        header = not _is_numeric_row(first)
        table = np.loadtxt(path, delimiter=",", skiprows=1 if header else 0, ndmin=2)
    except (OSError, ValueError) as exc:
        raise DemoFileError(
            f"{path}: cannot read it as CSV of numbers ({exc})"
        ) from exc
    names = _column_names(path, first if header else None, table.shape[1])
    index = {name: names.index(name) for name in names}
    out: dict[str | tuple[str, ...], FloatArray] = {
        POSITION_COLUMNS: table[:, [index[c] for c in POSITION_COLUMNS]]
    }
    if TIME_COLUMN in index:
        out[TIME_COLUMN] = table[:, index[TIME_COLUMN]]
    if QUATERNION_COLUMNS[0] in index:
        out[QUATERNION_COLUMNS] = table[:, [index[c] for c in QUATERNION_COLUMNS]]
    return out


def _column_names(path: Path, header: str | None, n_columns: int) -> tuple[str, ...]:
    """Return the name of each column, from the header or from their count."""
    named = tuple(c.strip().lower() for c in header.split(",")) if header else ()
    if named and set(named) <= KNOWN_COLUMNS:
        missing = [c for c in POSITION_COLUMNS if c not in named]
        some_q = [c for c in QUATERNION_COLUMNS if c in named]
        if some_q and len(some_q) != len(QUATERNION_COLUMNS):
            missing += [c for c in QUATERNION_COLUMNS if c not in named]
        if missing or len(set(named)) != len(named) or len(named) != n_columns:
            raise DemoFileError(
                f"{path}: header {','.join(named)} needs x,y,z once each (and "
                f"qx,qy,qz,qw together) for its {n_columns} columns"
                + (f"; missing {','.join(missing)}" if missing else "")
            )
        return named
    if n_columns not in UNNAMED_COLUMNS or (named and n_columns > 4):
        raise DemoFileError(
            f"{path}: expected columns x,y,z or t,x,y,z, optionally followed by "
            f"qx,qy,qz,qw (a header naming them may reorder them), got {n_columns}"
            + (f" under the header {header.strip()!r}" if named and header else "")
        )
    return UNNAMED_COLUMNS[n_columns]


def _is_numeric_row(line: str) -> bool:
    try:
        [float(x) for x in line.split(",")]
    except ValueError:
        return False
    return True
