"""Input validators: the only place where :mod:`tlgc` checks what callers pass in.

Each validator converts its argument and returns it (``float64``, C-contiguous, new
array), or raises :class:`~tlgc.exceptions.InvalidInput` with a message that names
the argument, what was expected and what came. Internal code trusts its inputs.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from tlgc.exceptions import InvalidInput

FloatArray = npt.NDArray[np.float64]

MIN_DEMOS = 2
MIN_DEMO_POINTS = 4
# Landmarks closer than this (relative to the coordinates' magnitude) coincide.
_DUPLICATE = 1e-9


def _as_float_array(x: Any, name: str) -> FloatArray:
    """Return ``x`` as a new float64 array; refuse text, booleans, complex numbers."""
    try:
        raw = np.asarray(x)
        kind: str = raw.dtype.kind
        if kind == "O":
            kind = _object_kind(raw)
        if kind in _NOT_REAL:
            raise InvalidInput(
                f"{name} must be an array of real numbers, got {_NOT_REAL[kind]} "
                f"({raw.dtype})"
            )
        arr = np.array(raw, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, InvalidInput):
            raise
        raise InvalidInput(
            f"{name} must be an array of numbers, got {x!r:.80}"
        ) from exc
    return arr


# Array kinds that convert to float64 without being numbers: refused by name.
_NOT_REAL = {
    "U": "text",
    "S": "bytes",
    "b": "booleans",
    "c": "complex numbers",
    "M": "dates",
    "m": "time deltas",
    "V": "raw records",
}


def _object_kind(raw: np.ndarray) -> str:
    """Return the kind of an object array's first non-real item, or ``"f"``."""
    for item in raw.flat:
        if isinstance(item, bool | np.bool_):
            return "b"
        if isinstance(item, str | np.str_):
            return "U"
        if isinstance(item, bytes):
            return "S"
        if isinstance(item, complex | np.complexfloating):
            return "c"
    return "f"


def check_finite(arr: FloatArray, name: str) -> None:
    """Raise if ``arr`` holds NaN or inf, naming the first bad index."""
    bad = ~np.isfinite(arr)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InvalidInput(f"{name} must be finite, got {arr[first]} at index {first}")


def as_points(x: npt.ArrayLike, name: str, *, allow_single: bool = False) -> FloatArray:
    """Return ``x`` as a float64 array of shape ``(n_points, 3)``.

    Parameters
    ----------
    x : array-like, shape (n_points, 3) or (3,)
        Points as rows, in [m].
    name : str
        Argument name used in error messages.
    allow_single : bool
        Accept one point of shape ``(3,)`` and return it with shape ``(3,)``.

    Raises
    ------
    InvalidInput
        On a wrong shape (a transposed ``(3, n)`` array is named as such) or a
        non-finite value.
    """
    arr = _as_float_array(x, name)
    if allow_single and arr.shape == (3,):
        check_finite(arr, name)
        return arr
    if arr.ndim != 2 or arr.shape[1] != 3:
        hint = ""
        if arr.ndim == 2 and arr.shape[0] == 3:
            hint = " (it looks transposed: points are rows, pass x.T)"
        expected = "(3,) or (n_points, 3)" if allow_single else "(n_points, 3)"
        raise InvalidInput(f"{name} must have shape {expected}, got {arr.shape}{hint}")
    check_finite(arr, name)
    return arr


def as_demos(demos: Any, name: str = "demos") -> list[FloatArray]:
    """Return demonstrations as a list of ``(n_i, 3)`` float64 arrays.

    Parameters
    ----------
    demos : sequence of array-like (n_i, 3), or array-like (n_demos, n_points, 3)
        Demonstrations, points as rows, in [m]. Lengths may differ.
    name : str
        Argument name used in error messages.

    Raises
    ------
    InvalidInput
        Fewer than two demos, a demo with fewer than four points, a wrong or
        transposed shape, a non-finite value, or a demo that does not move.
    """
    if isinstance(demos, np.ndarray):
        if demos.ndim != 3:
            raise InvalidInput(
                f"{name} as one array must have shape (n_demos, n_points, 3), "
                f"got {demos.shape}"
            )
        items: Sequence[Any] = list(demos)
    elif isinstance(demos, Sequence) and not isinstance(demos, str | bytes):
        items = demos
    else:
        raise InvalidInput(
            f"{name} must be a sequence of (n_i, 3) arrays or an (n_demos, n_points, 3)"
            f" array, got {type(demos).__name__}"
        )
    if len(items) < MIN_DEMOS:
        raise InvalidInput(
            f"{name} must hold at least {MIN_DEMOS} demonstrations, got {len(items)}"
        )
    out = []
    for i, demo in enumerate(items):
        arr = as_points(demo, f"{name}[{i}]")
        if arr.shape[0] < MIN_DEMO_POINTS:
            raise InvalidInput(
                f"{name}[{i}] must have at least {MIN_DEMO_POINTS} points, "
                f"got {arr.shape[0]}"
            )
        if not (arr != arr[0]).any():
            raise InvalidInput(
                f"{name}[{i}] does not move: all its {arr.shape[0]} points are equal"
            )
        out.append(arr)
    return out


def as_times(
    times: Any, lengths: Sequence[int], name: str = "times"
) -> list[FloatArray]:
    """Return per-demo time stamps, strictly increasing, ``lengths[i]`` each.

    Parameters
    ----------
    times : sequence of array-like (n_i,)
        Time stamps in [s], one array per demonstration.
    lengths : sequence of int
        The number of points of each demonstration.
    name : str
        Argument name used in error messages.
    """
    if not isinstance(times, Sequence | np.ndarray) or len(times) != len(lengths):
        got = len(times) if isinstance(times, Sequence | np.ndarray) else type(times)
        raise InvalidInput(
            f"{name} must hold one array per demonstration ({len(lengths)}), got {got}"
        )
    out = []
    for i, (t, n) in enumerate(zip(times, lengths, strict=True)):
        arr = _as_float_array(t, f"{name}[{i}]")
        if arr.shape != (n,):
            raise InvalidInput(f"{name}[{i}] must have shape ({n},), got {arr.shape}")
        check_finite(arr, f"{name}[{i}]")
        if np.any(np.diff(arr) <= 0):
            k = int(np.argmax(np.diff(arr) <= 0))
            raise InvalidInput(
                f"{name}[{i}] must be strictly increasing, got {arr[k]} then "
                f"{arr[k + 1]} at index {k}"
            )
        out.append(arr)
    return out


def check_option(value: Any, name: str, options: Collection[str]) -> str:
    """Return ``value`` if it is one of ``options``, else raise naming the options."""
    if not isinstance(value, str) or value not in options:
        raise InvalidInput(
            f"unknown {name} {value!r}; expected one of {tuple(sorted(options))}"
        )
    return value


def check_positive_int(value: Any, name: str, minimum: int = 1) -> int:
    """Return ``value`` as an int ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InvalidInput(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise InvalidInput(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def check_scalar(
    value: Any,
    name: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
) -> float:
    """Return ``value`` as a finite float inside ``[low, high]`` (``(low, high]``)."""
    if isinstance(value, bool | np.bool_ | str | bytes):
        raise InvalidInput(f"{name} must be a number, got {value!r:.80}")
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{name} must be a number, got {value!r}") from exc
    if not np.isfinite(out):
        raise InvalidInput(f"{name} must be finite, got {out}")
    if low is not None and (out < low or (low_open and out == low)):
        bound = f"> {low}" if low_open else f">= {low}"
        raise InvalidInput(f"{name} must be {bound}, got {out}")
    if high is not None and out > high:
        raise InvalidInput(f"{name} must be <= {high}, got {out}")
    return out


def check_trim(trim: Any, n_points: int) -> tuple[int, int]:
    """Return ``(head, tail)`` as ints that keep at least two of ``n_points``."""
    try:
        head, tail = trim
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"trim must be a pair (head, tail), got {trim!r}") from exc
    head = check_positive_int(head, "trim[0]", minimum=0)
    tail = check_positive_int(tail, "trim[1]", minimum=0)
    if n_points - head - tail < 2:
        raise InvalidInput(
            f"trim={trim!r} must leave at least 2 of the {n_points} samples, "
            f"got {n_points - head - tail}"
        )
    return head, tail


def as_landmarks(
    source: npt.ArrayLike, target: npt.ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Return landmark pairs ``(source, target)``, both (L, 3), ``L >= 1``, distinct."""
    src = as_points(source, "source")
    tgt = as_points(target, "target")
    if len(src) == 0:
        raise InvalidInput("source must hold at least one landmark, got 0")
    if tgt.shape != src.shape:
        raise InvalidInput(
            f"target must have the shape of source {src.shape}, got {tgt.shape}"
        )
    tol = _DUPLICATE * max(float(np.abs(np.concatenate((src, tgt))).max()), 1e-300)
    for name, pts in (("source", src), ("target", tgt)):
        gap = np.linalg.norm(pts[:, None] - pts[None], axis=2)
        i, j = np.nonzero(np.triu(gap <= tol, k=1))
        if len(i):
            also = " (their sources differ)" if name == "target" else ""
            raise InvalidInput(
                f"{name}[{j[0]}] duplicates {name}[{i[0]}]{also}: landmarks must be "
                f"distinct, got {pts[j[0]].tolist()} twice"
            )
    return src, tgt
