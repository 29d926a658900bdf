"""Base classes of every message on the wire, numeric arrays, and the wire codecs.

A message is a frozen pydantic model that rejects unknown fields and non-finite
floats and carries a ``schema_version``. Its schema name, ``tlgc.<Class>/v<N>``,
travels in the zenoh encoding (``application/msgpack;tlgc.LearnRequest/v1``) so
that a recorder or a client in another language knows what it holds.

Numeric arrays travel as :class:`Array`: dtype, shape and the raw little-endian
bytes in C order. On the wire a message is msgpack (bytes as msgpack ``bin``);
JSON, with the bytes in base64, is the fallback for debugging and for clients
without msgpack. The JSON Schema of every message (``schemas/json/``) describes
the JSON form; the msgpack form is the same tree with ``bin`` instead of base64.

Importing a message costs only what it uses: numpy is imported by the
:class:`Array` methods (a message without arrays never loads it), and each
class builds its validator on first use (``defer_build``), not at import.
"""

from __future__ import annotations

import json
import math
from typing import (
    TYPE_CHECKING,
    Annotated,
    Any,
    ClassVar,
    Final,
    Literal,
    TypeAlias,
    TypeVar,
)

import msgpack
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    model_validator,
)

if TYPE_CHECKING:
    import numpy.typing as npt

__all__ = [
    "DTYPES",
    "JSON",
    "MSGPACK",
    "Array",
    "DType",
    "Message",
    "Model",
    "Point3",
    "Points",
    "WireError",
    "WireFormat",
    "format_validation_error",
    "from_json",
    "from_wire",
    "shaped",
    "to_json",
    "to_wire",
]

MSGPACK: Final = "application/msgpack"
JSON: Final = "application/json"
WireFormat: TypeAlias = Literal["msgpack", "json"]

M = TypeVar("M", bound="Message")


class WireError(ValueError):
    """A payload could not be decoded into the expected message.

    Attributes
    ----------
    code : str
        ``"invalid_request"`` for malformed bytes or fields,
        ``"unsupported_version"`` for a schema version this side does not speak.
    """

    def __init__(
        self,
        message: str,
        code: Literal["invalid_request", "unsupported_version"] = "invalid_request",
    ) -> None:
        super().__init__(message)
        self.code = code


class Model(BaseModel):
    """Base of every structure on the wire: frozen, closed, finite."""

    model_config = ConfigDict(
        frozen=True,
        extra="forbid",
        allow_inf_nan=False,
        ser_json_bytes="base64",
        val_json_bytes="base64",
        defer_build=True,
    )


class Message(Model):
    """Base of every top-level message: a :class:`Model` with a schema version.

    Subclasses declare ``schema_version: Literal[N] = N``; the schema name is
    ``tlgc.<ClassName>/v<N>``. A payload of another version is refused
    (``unsupported_version``); a class at version 2 or later says in
    ``_earlier_versions`` what changed, and the refusal quotes it.
    """

    schema_version: Literal[1] = 1

    _schema_prefix: ClassVar[str] = "tlgc"
    # What changed since an earlier version, told to a peer that still speaks it.
    _earlier_versions: ClassVar[dict[int, str]] = {}

    @classmethod
    def wire_version(cls) -> int:
        """Return the schema version this class speaks."""
        default = cls.model_fields["schema_version"].default
        return int(default)

    @classmethod
    def schema_name(cls) -> str:
        """Return the schema name, e.g. ``"tlgc.LearnRequest/v1"``."""
        return f"{cls._schema_prefix}.{cls.__name__}/v{cls.wire_version()}"


# --- numeric arrays ---------------------------------------------------------

DType: TypeAlias = Literal["float64", "float32", "int64", "int32", "uint8", "bool"]
DTYPES: Final[dict[str, str]] = {
    "float64": "<f8",
    "float32": "<f4",
    "int64": "<i8",
    "int32": "<i4",
    "uint8": "|u1",
    "bool": "|b1",
}
"""Each allowed dtype name and its numpy dtype string: byte order, kind, itemsize."""
MAX_NDIM: Final = 8


def _kind(dtype: str) -> str:
    """Return the numpy kind of a dtype name: ``"f"``, ``"i"``, ``"u"`` or ``"b"``."""
    return DTYPES[dtype][1]


def _itemsize(dtype: str) -> int:
    """Return the bytes per element of a dtype name."""
    return int(DTYPES[dtype][2:])


class Array(Model):
    """An n-dimensional numeric array: dtype, shape and raw bytes.

    The bytes are the array in C order, little-endian. Float arrays must be
    finite.

    Attributes
    ----------
    dtype : {"float64", "float32", "int64", "int32", "uint8", "bool"}
    shape : tuple of int
        At most 8 dimensions, each >= 0.
    data : bytes
        ``prod(shape) * itemsize`` bytes.
    """

    dtype: DType
    shape: tuple[Annotated[int, Field(ge=0)], ...] = Field(max_length=MAX_NDIM)
    data: bytes

    @model_validator(mode="after")
    def _check_data(self) -> Array:
        expected = math.prod(self.shape) * _itemsize(self.dtype)
        if len(self.data) != expected:
            raise ValueError(
                f"array data has {len(self.data)} bytes but shape {self.shape} "
                f"of {self.dtype} needs {expected}"
            )
        if _kind(self.dtype) == "f" and expected:
            import numpy as np

            if not np.isfinite(self._view()).all():
                raise ValueError("array holds NaN or infinite values")
        return self

    def _view(self) -> npt.NDArray[Any]:
        import numpy as np

        return np.frombuffer(self.data, dtype=DTYPES[self.dtype]).reshape(self.shape)

    @classmethod
    def from_numpy(cls, array: npt.ArrayLike) -> Array:
        """Return the message form of ``array``.

        Parameters
        ----------
        array : array-like
            Of a dtype in :data:`DTYPES` (any byte order).

        Returns
        -------
        Array

        Raises
        ------
        ValueError
            If the dtype is not allowed or a float is not finite (a
            :class:`pydantic.ValidationError` for the latter).
        """
        import numpy as np

        arr = np.asarray(array)
        name = arr.dtype.name
        if name not in DTYPES:
            raise ValueError(f"array dtype {name!r} is not one of {sorted(DTYPES)}")
        arr = arr.astype(DTYPES[name], order="C", copy=False)  # keeps 0-d arrays 0-d
        return cls(dtype=name, shape=arr.shape, data=arr.tobytes())  # type: ignore[arg-type]

    def to_numpy(self) -> npt.NDArray[Any]:
        """Return the array, read-only, in native byte order.

        Returns
        -------
        numpy.ndarray
            Shape :attr:`shape`; a view of :attr:`data` (no copy).
        """
        arr = self._view()
        if not arr.dtype.isnative:
            arr = arr.astype(arr.dtype.newbyteorder("="))
            arr.setflags(write=False)
        return arr


def shaped(shape: tuple[int | None, ...], kinds: str = "f") -> AfterValidator:
    """Return a validator that constrains an :class:`Array` to a shape and dtype kinds.

    Use it in a field type: ``Annotated[Array, shaped((None, 3)), Field(...)]``.

    Parameters
    ----------
    shape : tuple of int or None
        Expected shape; None matches any length in that dimension.
    kinds : str
        Allowed numpy dtype kinds: ``"f"`` float, ``"i"`` signed int, ``"u"``
        unsigned int, ``"b"`` bool.

    Returns
    -------
    pydantic.AfterValidator
    """
    pattern = "(" + ", ".join("n" if d is None else str(d) for d in shape) + ")"

    def check(value: Array) -> Array:
        ok = len(value.shape) == len(shape) and all(
            want is None or want == got
            for want, got in zip(shape, value.shape, strict=True)
        )
        if not ok:
            raise ValueError(f"array must have shape {pattern}, got {value.shape}")
        if _kind(value.dtype) not in kinds:
            raise ValueError(
                f"array of {value.dtype} where a dtype of kind {kinds!r} is needed"
            )
        return value

    return AfterValidator(check)


Points = Annotated[
    Array,
    shaped((None, 3)),
    Field(description="float array, shape (n_points, 3), [m]"),
]
"""A float :class:`Array` of shape ``(n_points, 3)``: points as rows, [m]."""

Point3: TypeAlias = tuple[float, float, float]
"""A 3-D point or vector, [m]; a fixed length validates the 3 for free."""


# --- codecs -----------------------------------------------------------------


def format_validation_error(exc: ValidationError, title: str | None = None) -> str:
    """Return a one-line summary of a pydantic error: ``title: field: problem; ...``.

    Parameters
    ----------
    exc : pydantic.ValidationError
    title : str, optional
        What failed; default the model name pydantic reports.

    Returns
    -------
    str
    """
    errors = exc.errors(include_url=False, include_input=False)
    parts = []
    for err in errors[:MAX_REPORTED_ERRORS]:
        loc = ".".join(str(p) for p in err["loc"]) or "message"
        parts.append(_clip(f"{loc}: {err['msg']}"))
    if len(errors) > MAX_REPORTED_ERRORS:
        parts.append(f"and {len(errors) - MAX_REPORTED_ERRORS} more errors")
    return f"{title or exc.title}: " + "; ".join(parts)


# An error message quotes at most a few hundred bytes of what arrived, whatever
# its size (a list of a million bad items is one line, not 20 MB).
MAX_REPORTED_ERRORS: Final = 5
MAX_REPORTED_CHARS: Final = 200
# Items of a JSON payload (counted by its commas, an upper bound): a message's
# numbers are Array bytes, so a real message has few; a list of millions of
# numbers costs seconds and hundreds of MB to parse, twice.
MAX_JSON_ITEMS: Final = 1_000_000


def _clip(text: str) -> str:
    if len(text) <= MAX_REPORTED_CHARS:
        return text
    return text[: MAX_REPORTED_CHARS - 3] + "..."


def _reason(exc: BaseException) -> str:
    """Return why a payload did not parse, in at most a few hundred characters."""
    if isinstance(exc, RecursionError | msgpack.StackError):
        return "nested too deeply"
    return _clip(str(exc) or type(exc).__name__)


def to_wire(msg: Model) -> bytes:
    """Encode a message as msgpack.

    Parameters
    ----------
    msg : Model

    Returns
    -------
    bytes
    """
    return msgpack.packb(msg.model_dump(mode="python"), use_bin_type=True)  # type: ignore[no-any-return]


def to_json(msg: Model) -> bytes:
    """Encode a message as JSON, bytes in URL-safe base64.

    Parameters
    ----------
    msg : Model

    Returns
    -------
    bytes
    """
    return msg.model_dump_json().encode()


def _check_version(cls: type[M], obj: object) -> None:
    if not isinstance(obj, dict):
        raise WireError(
            f"{cls.schema_name()}: payload must be a map, got {type(obj).__name__}"
        )
    version = obj.get("schema_version", cls.wire_version())
    if version != cls.wire_version():
        change = cls._earlier_versions.get(version) if type(version) is int else None
        raise WireError(
            f"{cls.schema_name()}: unsupported schema_version {version!r}; "
            f"this side speaks {cls.wire_version()}"
            + (f" ({change})" if change else ""),
            code="unsupported_version",
        )


def _validate(cls: type[M], obj: object) -> M:
    _check_version(cls, obj)
    try:
        return cls.model_validate(obj)
    except ValidationError as exc:
        raise WireError(format_validation_error(exc, cls.schema_name())) from exc


def from_wire(cls: type[M], data: bytes) -> M:
    """Decode msgpack bytes into a message of type ``cls``.

    Parameters
    ----------
    cls : type of Message
    data : bytes

    Returns
    -------
    Message
        An instance of ``cls``.

    Raises
    ------
    WireError
        If the bytes are not msgpack, the schema version differs, or a field
        is invalid; the message names the problem.
    """
    try:
        obj = msgpack.unpackb(data, raw=False, strict_map_key=True)
    except (ValueError, TypeError, msgpack.UnpackException) as exc:
        raise WireError(
            f"{cls.schema_name()}: payload is not valid msgpack ({_reason(exc)})"
        ) from exc
    return _validate(cls, obj)


def from_json(cls: type[M], data: bytes | str) -> M:
    """Decode JSON into a message of type ``cls`` (bytes fields in base64).

    Parameters
    ----------
    cls : type of Message
    data : bytes or str

    Returns
    -------
    Message

    Raises
    ------
    WireError
        As :func:`from_wire`.
    """
    raw = data.encode() if isinstance(data, str) else data
    if raw.count(b",") > MAX_JSON_ITEMS:  # before building millions of objects
        raise WireError(
            f"{cls.schema_name()}: payload has more than {MAX_JSON_ITEMS} JSON items; "
            "numbers travel as Array (bytes), not as lists"
        )
    try:
        obj = json.loads(data)
    except (ValueError, TypeError, RecursionError) as exc:
        raise WireError(
            f"{cls.schema_name()}: payload is not valid JSON ({_reason(exc)})"
        ) from exc
    _check_version(cls, obj)
    try:
        return cls.model_validate_json(data)
    except ValidationError as exc:
        raise WireError(format_validation_error(exc, cls.schema_name())) from exc
