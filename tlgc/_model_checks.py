"""Checks of a model read from a file or the wire, as strict as :func:`tlgc.encode`.

A model from outside is trusted by everything downstream (reproduction,
generalization, refinement), so each array is checked here for its dtype, its
shape against the others, finiteness and its meaning: frames are rotations
(orthonormal, determinant +1), arc length grows from zero, radii and section
sizes are positive. Every failure is :class:`~tlgc.exceptions.InvalidInput`
naming the member (``directrix``, ``section/radii``, ...) and what was expected.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tlgc.cross_sections import KNOTS_PER_PIECE, CrossSections, sections_from_arrays
from tlgc.exceptions import InvalidInput
from tlgc.orientation import OrientationTube
from tlgc.quaternions import UNIT_TOLERANCE
from tlgc.spline_sections import _knot_table

# Largest deviation of a stored frame from a rotation (R^T R = I, det R = 1).
ROTATION_TOLERANCE = 1e-6

# Largest deviation of a stored spline knot or start angle from its pieces, [rad].
ANGLE_TOLERANCE = 1e-6

#: The section arrays of each kind, with the dtype kind they hold.
SECTION_MEMBERS: dict[str, dict[str, str]] = {
    "circle": {"radii": "f"},
    "ellipse": {"semi_axes": "f", "angle": "f"},
    "spline": {
        "breaks": "f",
        "coefs": "f",
        "n_pieces": "i",
        "knot_angles": "f",
        "start_angle": "f",
    },
}


def _shape(arr: np.ndarray, name: str, expected: tuple[int | None, ...]) -> None:
    """Raise unless ``arr.shape`` matches ``expected`` (``None``: any length)."""
    ok = arr.ndim == len(expected) and all(
        e is None or e == s for e, s in zip(expected, arr.shape, strict=True)
    )
    if not ok:
        want = ", ".join("n" if e is None else str(e) for e in expected)
        raise InvalidInput(
            f"model member {name!r} must have shape ({want}), got {arr.shape}"
        )


def _finite(arr: np.ndarray, name: str) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InvalidInput(
            f"model member {name!r} must be finite, got {arr[first]} at index {first}"
        )


def _positive(arr: np.ndarray, name: str) -> None:
    bad = ~(arr > 0.0)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InvalidInput(
            f"model member {name!r} must be positive, got {arr[first]} at index {first}"
        )


def check_frames(frames: np.ndarray) -> None:
    """Raise unless every frame is a rotation to :data:`ROTATION_TOLERANCE`."""
    gram = np.einsum("kji,kjl->kil", frames, frames) - np.eye(3)
    off = np.abs(gram).max(axis=(1, 2))
    det = np.linalg.det(frames)
    bad = (off > ROTATION_TOLERANCE) | (np.abs(det - 1.0) > ROTATION_TOLERANCE)
    if bad.any():
        k = int(np.argmax(bad))
        raise InvalidInput(
            f"model member 'frames' must hold rotations (orthonormal, det +1, to "
            f"{ROTATION_TOLERANCE}), got frame {k} with |R^T R - I| = {off[k]:.3g} "
            f"and det = {det[k]:.6g}"
        )


def check_header(header: Any) -> tuple[tuple[int, int], dict[str, Any]]:
    """Return ``(trim, options)`` of a decoded header, checked."""
    trim = header.get("trim")
    if (
        not isinstance(trim, list)
        or len(trim) != 2
        or not all(isinstance(t, int) and not isinstance(t, bool) for t in trim)
        or min(trim) < 0
    ):
        raise InvalidInput(
            f"model header 'trim' must be two integers >= 0, got {trim!r:.80}"
        )
    options = header.get("options")
    if not isinstance(options, dict):
        raise InvalidInput(
            f"model header 'options' must be an object, got {type(options).__name__}"
        )
    for key in ("margin", "min_thickness", "threshold", "spline_scale"):
        value = options.get(key)
        if value is not None and (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not np.isfinite(value)
            or value < 0
        ):
            raise InvalidInput(
                f"model header option {key!r} must be a finite number >= 0, "
                f"got {value!r:.80}"
            )
    return (trim[0], trim[1]), options


def check_arrays(
    arrays: dict[str, np.ndarray], trim: tuple[int, int]
) -> tuple[int, int]:
    """Check the curve and demo arrays; return ``(n_points, n_sections_min)``."""
    directrix = arrays["directrix"]
    _shape(directrix, "directrix", (None, 3))
    k = directrix.shape[0]
    if k < 2:
        raise InvalidInput(f"model member 'directrix' must have >= 2 points, got {k}")
    _shape(arrays["frames"], "frames", (k, 3, 3))
    _shape(arrays["arc_length"], "arc_length", (k,))
    demos = arrays["demos"]
    _shape(demos, "demos", (None, None, 3))
    for name in ("directrix", "frames", "arc_length", "demos"):
        _finite(arrays[name], name)
    check_frames(arrays["frames"])
    arc = arrays["arc_length"]
    if arc[0] != 0.0 or np.any(np.diff(arc) < 0.0):
        raise InvalidInput(
            "model member 'arc_length' must start at 0 and never decrease, got "
            f"{arc[:3].tolist()}..."
        )
    head, tail = trim
    if demos.shape[0] < 1 or demos.shape[1] - head - tail != k:
        raise InvalidInput(
            f"model member 'demos' must have shape (n_demos >= 1, {k} + trim "
            f"{head} + {tail}, 3), got {demos.shape}"
        )
    return k, k - 1


def _check_knot_table(arrays: dict[str, np.ndarray]) -> None:
    """Raise unless the knot table and start angles are those of the pieces."""
    table, start = _knot_table(arrays["breaks"], arrays["coefs"], arrays["n_pieces"])
    turn = np.abs(np.angle(np.exp(1j * (start - arrays["start_angle"]))))
    for key, gap in (
        ("knot_angles", np.abs(table - arrays["knot_angles"]).max(axis=1)),
        ("start_angle", turn),
    ):
        if np.any(gap > ANGLE_TOLERANCE):
            i = int(np.argmax(gap))
            raise InvalidInput(
                f"model member 'section/{key}' must be the angles of the spline "
                f"pieces (to {ANGLE_TOLERANCE} rad), got {gap[i]:.3g} rad off at "
                f"section {i}"
            )


def check_sections(kind: str, arrays: dict[str, np.ndarray], k: int) -> CrossSections:
    """Check the section arrays of ``kind`` for ``k`` directrix points; build them."""
    name = {key: f"section/{key}" for key in SECTION_MEMBERS[kind]}
    first = next(iter(SECTION_MEMBERS[kind]))
    n = arrays[first].shape[0] if arrays[first].ndim else -1
    if n not in (k, k - 1):
        raise InvalidInput(
            f"model member {name[first]!r} must have {k} (or {k - 1}) rows, got "
            f"shape {arrays[first].shape}"
        )
    if kind == "circle":
        _shape(arrays["radii"], name["radii"], (n,))
    elif kind == "ellipse":
        _shape(arrays["semi_axes"], name["semi_axes"], (n, 2))
        _shape(arrays["angle"], name["angle"], (n,))
    else:
        m = arrays["coefs"].shape[1] if arrays["coefs"].ndim == 4 else 0
        _shape(arrays["breaks"], name["breaks"], (n, m + 1))
        _shape(arrays["coefs"], name["coefs"], (n, m, 4, 2))
        _shape(arrays["n_pieces"], name["n_pieces"], (n,))
        _shape(arrays["knot_angles"], name["knot_angles"], (n, m * KNOTS_PER_PIECE + 1))
        _shape(arrays["start_angle"], name["start_angle"], (n,))
        pieces = arrays["n_pieces"]
        if np.any((pieces < 3) | (pieces > m)):
            raise InvalidInput(
                f"model member {name['n_pieces']!r} must lie in [3, {m}], got "
                f"{pieces.min()}..{pieces.max()}"
            )
        if np.any(np.diff(arrays["breaks"], axis=1) < 0.0):
            raise InvalidInput(f"model member {name['breaks']!r} must never decrease")
    for key, dtype_kind in SECTION_MEMBERS[kind].items():
        if dtype_kind == "f":
            _finite(arrays[key], name[key])
    if kind == "circle":
        _positive(arrays["radii"], name["radii"])
    elif kind == "ellipse":
        _positive(arrays["semi_axes"], name["semi_axes"])
    sections = sections_from_arrays(kind, arrays)
    size = sections.max_radius()
    if not np.all(np.isfinite(size) & (size > 0.0)):
        i = int(np.argmax(~(np.isfinite(size) & (size > 0.0))))
        raise InvalidInput(
            f"model sections must have a positive finite size, got {size[i]} at "
            f"section {i}"
        )
    if kind == "spline":
        _check_knot_table(arrays)
    return sections


def check_orientations(
    arrays: dict[str, np.ndarray], k: int, demos_shape: tuple[int, ...]
) -> OrientationTube:
    """Return the orientation members (``mean``, ``spread``, ``demos``) as a tube."""
    n_demos, n_samples = demos_shape[0], demos_shape[1]
    _shape(arrays["mean"], "orientation/mean", (k, 4))
    _shape(arrays["spread"], "orientation/spread", (k,))
    _shape(arrays["demos"], "orientation/demos", (n_demos, n_samples, 4))
    for key in ("mean", "demos"):
        name = "orientation/" + key
        _finite(arrays[key], name)
        norm = np.linalg.norm(arrays[key], axis=-1)
        if (np.abs(norm - 1.0) > UNIT_TOLERANCE).any():
            raise InvalidInput(f"model member {name!r} must hold unit quaternions")
    spread = arrays["spread"]
    _finite(spread, "orientation/spread")
    if not ((spread > 0.0) & (spread <= np.pi)).all():
        raise InvalidInput("model member 'orientation/spread' must lie in (0, pi]")
    return OrientationTube(arrays["mean"], spread, arrays["demos"])
