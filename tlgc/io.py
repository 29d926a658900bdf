"""The model file format: a versioned ``.npz`` archive, no pickle.

A file holds these arrays (numpy's ``.npz``: a zip of ``.npy`` files, readable by
any language with a zip and an ``.npy`` reader):

=====================  ==========================  ==============================
key                    dtype, shape                meaning
=====================  ==========================  ==============================
``header``             uint8, (n,)                 UTF-8 JSON: ``format``
                                                   (``"tlgc-model"``), ``version``
                                                   (int), ``profile``,
                                                   ``cross_section``, ``trim``,
                                                   ``options``
``directrix``          float64, (K, 3)             [m]
``frames``             float64, (K, 3, 3)          columns t, n, b
``arc_length``         float64, (K,)               [m]
``demos``              float64, (n_demos, N, 3)    aligned demos, untrimmed
``section/<name>``     as stored                   the section arrays
                                                   (:meth:`to_arrays`)
``orientation/mean``   float64, (K, 4)             section-frame mean, x y z w
``orientation/spread`` float64, (K,)               cone half-angles [rad]
``orientation/demos``  float64, (n_demos, N, 4)    aligned demos, world, x y z w
=====================  ==========================  ==============================

The ``orientation/`` members are present only for a skill learnt with
orientations (:mod:`tlgc.orientation`). Version 2 (written now) added them;
version 1 files (positions only) still load. :func:`load` refuses other versions
and other formats with a clear error. The round trip is bit-exact.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
import zlib
from typing import IO, Any

import numpy as np
from numpy.lib import format as npformat

from tlgc import _model_checks
from tlgc.cross_sections import SECTION_TYPES
from tlgc.cylinder import PROFILES, GeneralizedCylinder
from tlgc.exceptions import InvalidInput

FORMAT = "tlgc-model"
VERSION = 2
#: The versions :func:`load` reads.
READABLE_VERSIONS = (1, 2)
_SECTION = "section/"
_ORIENTATION = "orientation/"
#: Largest total of the array members a model file may declare, [bytes]
#: (a skill of 10,000 points with 20 demos and spline sections needs ~40 MB).
MAX_MEMBER_BYTES = 256 * 2**20
_MAX_HEADER_BYTES = 2**20
# The dtype of each kind of member (any byte order is accepted).
_DTYPES: dict[str, np.dtype[Any]] = {
    "f": np.dtype(np.float64),
    "i": np.dtype(np.intp),
    "u": np.dtype(np.uint8),
}


def _arrays(model: GeneralizedCylinder) -> dict[str, np.ndarray]:
    header = {
        "format": FORMAT,
        "version": VERSION,
        "profile": model.profile,
        "cross_section": model.cross_section,
        "trim": list(model.trim),
        "options": model.options,
    }
    arrays: dict[str, np.ndarray] = {
        "header": np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
        "directrix": model.directrix,
        "frames": model.frames,
        "arc_length": model.arc_length,
        "demos": model.demos,
    }
    for key, value in model.sections.to_arrays().items():
        arrays[_SECTION + key] = value
    if model.orientations is not None:
        tube = model.orientations
        arrays[_ORIENTATION + "mean"] = tube.mean
        arrays[_ORIENTATION + "spread"] = tube.spread
        arrays[_ORIENTATION + "demos"] = tube.demos
    return arrays


def save(model: GeneralizedCylinder, path: str | os.PathLike[str] | IO[bytes]) -> None:
    """Write ``model`` to ``path`` (a file name or a binary file object).

    Parameters
    ----------
    model : GeneralizedCylinder
    path : str, path-like or binary file
    """
    np.savez(path, allow_pickle=False, **_arrays(model))


def model_to_bytes(model: GeneralizedCylinder) -> bytes:
    """Return the file format of ``model`` as bytes."""
    buffer = io.BytesIO()
    save(model, buffer)
    return buffer.getvalue()


def load(path: str | os.PathLike[str] | IO[bytes]) -> GeneralizedCylinder:
    """Read a model written by :func:`save`, checked as strictly as :func:`encode`.

    Only the members the format names are read, and each one's declared size is
    checked before it is decompressed (at most :data:`MAX_MEMBER_BYTES`).

    Raises
    ------
    InvalidInput
        If the file is not a tlgc model of a supported version, or a member has
        a wrong dtype, shape or value; the message names the member.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            return _from_archive(archive)
    except (
        OSError,
        EOFError,
        RuntimeError,
        NotImplementedError,
        zipfile.BadZipFile,
        zlib.error,
    ) as exc:
        raise InvalidInput(
            f"path must be a tlgc model file (.npz), got an error: {exc}"
        ) from exc


def model_from_bytes(data: bytes) -> GeneralizedCylinder:
    """Read a model from the bytes of :func:`model_to_bytes` (see :func:`load`)."""
    return load(io.BytesIO(data))


def _read_member(
    archive: zipfile.ZipFile, key: str, dtype_kind: str, limit: int
) -> np.ndarray:
    """Read ``key``.npy as a C-ordered native array of ``_DTYPES[dtype_kind]``."""
    try:
        info = archive.getinfo(key + ".npy")
    except KeyError:
        raise InvalidInput(f"model file must hold a {key!r} member") from None
    if info.file_size > limit:
        raise InvalidInput(
            f"model member {key!r} must be at most {limit} bytes, declares "
            f"{info.file_size}"
        )
    with archive.open(info) as member:
        try:
            version = npformat.read_magic(member)
            if version == (1, 0):
                shape, fortran, dtype = npformat.read_array_header_1_0(member)
            elif version == (2, 0):
                shape, fortran, dtype = npformat.read_array_header_2_0(member)
            else:
                raise ValueError(f"unsupported .npy version {version}")
        except ValueError as exc:
            raise InvalidInput(
                f"model member {key!r} must be an .npy array: {exc}"
            ) from exc
        want = _DTYPES[dtype_kind]
        if dtype.kind != want.kind or dtype.itemsize != want.itemsize:
            raise InvalidInput(
                f"model member {key!r} must have dtype {want}, got {dtype}"
            )
        nbytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
        if nbytes > info.file_size:
            raise InvalidInput(
                f"model member {key!r} declares shape {shape} ({nbytes} bytes) in a "
                f"member of {info.file_size} bytes"
            )
        raw = member.read(nbytes)
    if len(raw) != nbytes:
        raise InvalidInput(
            f"model member {key!r} is truncated: {len(raw)} of {nbytes} bytes"
        )
    arr = np.frombuffer(raw, dtype=dtype).reshape(shape, order="F" if fortran else "C")
    return np.ascontiguousarray(arr, dtype=want)


def _from_archive(archive: zipfile.ZipFile) -> GeneralizedCylinder:
    if "header.npy" not in archive.namelist():
        raise InvalidInput(
            "model file must hold a 'header' entry; this is not a tlgc model"
        )
    raw = _read_member(archive, "header", "u", _MAX_HEADER_BYTES)
    try:
        header: Any = json.loads(raw.tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise InvalidInput(f"model header must be UTF-8 JSON: {exc!s:.200}") from None
    if not isinstance(header, dict):
        raise InvalidInput(
            f"model header must be a JSON object, got {type(header).__name__}"
        )
    if header.get("format") != FORMAT:
        raise InvalidInput(
            f"model format must be {FORMAT!r}, got {header.get('format')!r:.80}"
        )
    if header.get("version") not in READABLE_VERSIONS:
        raise InvalidInput(
            f"model format version must be one of {READABLE_VERSIONS}, got "
            f"{header.get('version')!r:.80}"
        )
    kind = header.get("cross_section")
    profile = header.get("profile")
    if kind not in SECTION_TYPES or profile not in PROFILES:
        raise InvalidInput(
            f"model header names an unknown cross_section {kind!r:.40} or profile "
            f"{profile!r:.40}"
        )
    trim, options = _model_checks.check_header(header)
    budget = MAX_MEMBER_BYTES
    arrays: dict[str, np.ndarray] = {}
    for key in ("directrix", "frames", "arc_length", "demos"):
        arrays[key] = _read_member(archive, key, "f", budget)
        budget -= arrays[key].nbytes
    k, _ = _model_checks.check_arrays(arrays, trim)
    section_arrays: dict[str, np.ndarray] = {}
    for key, dtype_kind in _model_checks.SECTION_MEMBERS[kind].items():
        section_arrays[key] = _read_member(archive, _SECTION + key, dtype_kind, budget)
        budget -= section_arrays[key].nbytes
    sections = _model_checks.check_sections(kind, section_arrays, k)
    tube = None
    if _ORIENTATION + "mean.npy" in archive.namelist():
        members = {}
        for key in ("mean", "spread", "demos"):
            members[key] = _read_member(archive, _ORIENTATION + key, "f", budget)
            budget -= members[key].nbytes
        tube = _model_checks.check_orientations(members, k, arrays["demos"].shape)
    return GeneralizedCylinder(
        directrix=arrays["directrix"],
        frames=arrays["frames"],
        arc_length=arrays["arc_length"],
        sections=sections,
        demos=arrays["demos"],
        trim=trim,
        profile=profile,
        options=options,
        orientations=tube,
    )
