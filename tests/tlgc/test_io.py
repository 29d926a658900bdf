"""The model file format: versioned, no pickle, bit-exact round trip."""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import tlgc
from tlgc import io as tio


def _assert_same(a: tlgc.GeneralizedCylinder, b: tlgc.GeneralizedCylinder) -> None:
    for name in ("directrix", "frames", "arc_length", "demos"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.sections.kind == b.sections.kind
    for key, value in a.sections.to_arrays().items():
        other = b.sections.to_arrays()[key]
        assert other.dtype == value.dtype
        np.testing.assert_array_equal(other, value)
    assert (a.trim, a.profile, a.options) == (b.trim, b.profile, b.options)


def test_save_load_is_bit_exact(
    reach_model: tlgc.GeneralizedCylinder, tmp_path: Path
) -> None:
    path = tmp_path / "skill.npz"
    tlgc.save(reach_model, path)
    loaded = tlgc.load(path)
    _assert_same(reach_model, loaded)
    start = tlgc.sample_starts(reach_model, 3, np.random.default_rng(1))
    np.testing.assert_array_equal(
        tlgc.reproduce(loaded, start), tlgc.reproduce(reach_model, start)
    )


def test_bytes_round_trip(reach_model: tlgc.GeneralizedCylinder) -> None:
    _assert_same(reach_model, tlgc.model_from_bytes(tlgc.model_to_bytes(reach_model)))


def test_the_file_is_a_plain_npz_without_pickle(
    reach_model: tlgc.GeneralizedCylinder,
) -> None:
    data = tlgc.model_to_bytes(reach_model)
    names = zipfile.ZipFile(io.BytesIO(data)).namelist()
    assert {
        "header.npy",
        "directrix.npy",
        "frames.npy",
        "arc_length.npy",
        "demos.npy",
    } <= set(names)
    with np.load(io.BytesIO(data), allow_pickle=False) as arrays:
        header = json.loads(arrays["header"].tobytes())
    assert header["format"] == "tlgc-model"
    assert header["version"] == tio.VERSION
    assert header["cross_section"] == reach_model.cross_section


def test_other_versions_are_refused(
    reach_model: tlgc.GeneralizedCylinder, tmp_path: Path
) -> None:
    arrays = tio._arrays(reach_model)
    header = json.loads(arrays["header"].tobytes())
    header["version"] = 99
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    path = tmp_path / "future.npz"
    np.savez(path, **arrays)
    with pytest.raises(
        tlgc.InvalidInput, match=r"version must be one of \(1, 2\), got 99"
    ):
        tlgc.load(path)


# A malformed file: each mutates the arrays `save` writes, and the error names the
# member and what it must be.
def _nan_directrix(a: dict[str, np.ndarray]) -> None:
    a["directrix"] = a["directrix"].copy()
    a["directrix"][3, 1] = np.nan


def _set(key: str, value: object) -> Callable[[dict[str, np.ndarray]], None]:
    def mutate(a: dict[str, np.ndarray]) -> None:
        a[key] = value(a[key]) if callable(value) else np.asarray(value)

    return mutate


def _header(**changes: object) -> Callable[[dict[str, np.ndarray]], None]:
    def mutate(a: dict[str, np.ndarray]) -> None:
        header = json.loads(a["header"].tobytes())
        header.update(changes)
        a["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)

    return mutate


def _drop(key: str) -> Callable[[dict[str, np.ndarray]], None]:
    def mutate(a: dict[str, np.ndarray]) -> None:
        del a[key]

    return mutate


def _scale_radius(a: dict[str, np.ndarray], factor: float) -> None:
    for key in ("section/radii", "section/semi_axes", "section/coefs"):
        if key in a:
            with np.errstate(invalid="ignore"):
                a[key] = a[key] * factor


def _flip_frames(a: dict[str, np.ndarray]) -> None:
    frames = a["frames"].copy()
    frames[:, :, 2] *= -1.0  # a reflection: orthonormal, det -1
    a["frames"] = frames


MALFORMED = {
    "nan directrix": (_nan_directrix, "'directrix' must be finite"),
    "zeroed frames": (_set("frames", np.zeros_like), "'frames' must hold rotations"),
    "reflected frames": (_flip_frames, "'frames' must hold rotations"),
    "negative radii": (
        lambda a: _scale_radius(a, -1.0),
        "positive|the angles of the spline pieces",
    ),
    "infinite radii": (lambda a: _scale_radius(a, np.inf), "finite"),
    "zero radii": (lambda a: _scale_radius(a, 0.0), "positive"),
    "complex directrix": (
        _set("directrix", lambda x: x.astype(np.complex128)),
        "'directrix' must have dtype float64, got complex128",
    ),
    "string directrix": (
        _set("directrix", lambda x: x.astype(str)),
        "'directrix' must have dtype float64, got <U",
    ),
    "float32 demos": (
        _set("demos", lambda x: x.astype(np.float32)),
        "'demos' must have dtype float64",
    ),
    "missing demos": (_drop("demos"), "must hold a 'demos' member"),
    "missing section": (
        lambda a: [a.pop(k) for k in list(a) if k.startswith("section/")],
        "must hold a 'section/",
    ),
    "transposed directrix": (
        _set("directrix", lambda x: x.T.copy()),
        r"'directrix' must have shape \(n, 3\)",
    ),
    "short frames": (_set("frames", lambda x: x[1:]), "'frames' must have shape"),
    "scalar arc length": (_set("arc_length", 0.0), "'arc_length' must have shape"),
    "decreasing arc length": (
        _set("arc_length", lambda x: x[::-1].copy()),
        "'arc_length' must start at 0",
    ),
    "demos of another length": (
        _set("demos", lambda x: x[:, 1:]),
        r"'demos' must have shape \(n_demos >= 1",
    ),
    "header not an object": (
        _set("header", np.frombuffer(b"[1, 2]", dtype=np.uint8)),
        "header must be a JSON object",
    ),
    "header not utf-8": (
        _set("header", np.frombuffer(b"\xff\xfe", dtype=np.uint8)),
        "header must be UTF-8 JSON",
    ),
    "header deeply nested": (
        _set("header", np.frombuffer(b"[" * 100_000, dtype=np.uint8)),
        "header must be UTF-8 JSON",
    ),
    "header as floats": (
        _set("header", lambda x: x.astype(np.float64)),
        "'header' must have dtype uint8",
    ),
    "trim not a pair": (_header(trim=3), "'trim' must be two integers"),
    "negative trim": (_header(trim=[-1, 0]), "'trim' must be two integers"),
    "options not an object": (_header(options=[1]), "'options' must be an object"),
    "infinite margin": (_header(options={"margin": 1e400}), "'margin' must be"),
    "unknown kind": (_header(cross_section="square"), "unknown cross_section"),
    "kind of other arrays": (
        lambda a: _header(
            cross_section="ellipse" if "section/radii" in a else "circle"
        )(a),
        "must hold a 'section/",
    ),
}


@pytest.mark.parametrize("case", MALFORMED)
def test_malformed_files_are_refused_naming_the_member(
    case: str, reach_model: tlgc.GeneralizedCylinder, tmp_path: Path
) -> None:
    mutate, match = MALFORMED[case]
    arrays = tio._arrays(reach_model)
    mutate(arrays)
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(tlgc.InvalidInput, match=match):
        tlgc.load(path)
    with pytest.raises(tlgc.InvalidInput, match=match):
        tlgc.model_from_bytes(path.read_bytes())


def test_spline_piece_counts_are_checked(tmp_path: Path) -> None:
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=3, n_points=40, rng=np.random.default_rng(2)
    )
    arrays = tio._arrays(tlgc.encode(demos, cross_section="spline"))
    arrays["section/n_pieces"] = arrays["section/n_pieces"] * 0 + 10**6
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(tlgc.InvalidInput, match="'section/n_pieces' must lie in"):
        tlgc.load(path)


@pytest.mark.parametrize(
    "data", [b"", b"not a zip at all", b"PK\x03\x04" + b"\0" * 40], ids=repr
)
def test_files_that_are_not_archives_are_refused(data: bytes) -> None:
    with pytest.raises(tlgc.InvalidInput, match="must be a tlgc model file"):
        tlgc.model_from_bytes(data)


def test_a_truncated_file_is_refused(reach_model: tlgc.GeneralizedCylinder) -> None:
    data = tlgc.model_to_bytes(reach_model)
    with pytest.raises(tlgc.InvalidInput):
        tlgc.model_from_bytes(data[: len(data) // 2])


def _with_declared_size(data: bytes, name: str, payload: bytes, size: int) -> bytes:
    """``data`` with a compressed member ``name`` whose directory declares ``size``.

    The member holds ``payload`` only: reading it past that fails, so a load that
    succeeds never decompressed it.
    """
    buffer = io.BytesIO(data)
    with zipfile.ZipFile(buffer, "a", compression=zipfile.ZIP_DEFLATED) as archive:
        if name in archive.namelist():
            raise ValueError("replace members by writing a new archive")
        archive.writestr(name, payload)
        archive.getinfo(name).file_size = size
    return buffer.getvalue()


def test_unused_members_are_not_decompressed(
    reach_model: tlgc.GeneralizedCylinder,
) -> None:
    data = _with_declared_size(
        tlgc.model_to_bytes(reach_model), "junk.npy", b"\0" * 4096, 2 * 2**30
    )
    assert len(data) < 2**20
    _assert_same(reach_model, tlgc.model_from_bytes(data))


def test_a_member_declaring_gigabytes_is_refused_before_decompressing(
    reach_model: tlgc.GeneralizedCylinder,
) -> None:
    arrays = tio._arrays(reach_model)
    demos = arrays.pop("demos")
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    npy = io.BytesIO()
    np.save(npy, demos)
    data = _with_declared_size(buffer.getvalue(), "demos.npy", npy.getvalue(), 2**31)
    assert len(data) < 2**20
    with pytest.raises(
        tlgc.InvalidInput,
        match=r"'demos' must be at most \d+ bytes, declares 2147483648",
    ):
        tlgc.model_from_bytes(data)


def test_an_npy_header_larger_than_its_member_is_refused(
    reach_model: tlgc.GeneralizedCylinder, tmp_path: Path
) -> None:
    arrays = tio._arrays(reach_model)
    npy = io.BytesIO()
    np.save(npy, arrays.pop("directrix"))
    k = reach_model.n_points
    forged = npy.getvalue().replace(
        f"({k}, 3)".encode(), b"(10**9, 3)".ljust(len(f"({k}, 3)")), 1
    )
    path = tmp_path / "forged.npz"
    np.savez(path, **arrays)
    with zipfile.ZipFile(path, "a") as archive:
        archive.writestr("directrix.npy", forged)
    with pytest.raises(tlgc.InvalidInput, match="'directrix'"):
        tlgc.load(path)
