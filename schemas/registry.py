"""Which message travels where: schema names and key expressions to models.

A sample's zenoh encoding carries its schema name
(``application/msgpack;tlgc.ModelUpdate/v1``): :func:`message_for_encoding`
finds the model from it. :data:`ROUTES` documents the key space, and
:func:`routes_for_key` finds what a key carries, for a recorder that sees a
key without an encoding. Every query can also answer :class:`ErrorReply`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal

from schemas import topics
from schemas.base import Message
from schemas.refinement import Refinement
from schemas.reproduction import ReproduceReply, ReproduceRequest
from schemas.robot import (
    CancelReply,
    CancelRequest,
    ExecuteRequest,
    ExecuteResult,
    RobotState,
    TeachRequest,
    TeachResult,
)
from schemas.skills import (
    DeleteReply,
    DeleteRequest,
    LearnReply,
    LearnRequest,
    ListSkillsRequest,
    ModelReply,
    ModelRequest,
    ModelUpdate,
    SkillList,
)
from schemas.system import ErrorReply, ServiceStatus, StatusRequest
from schemas.world import LandmarkSet, ObstacleSet

__all__ = [
    "MESSAGES",
    "ROUTES",
    "Route",
    "key_matches",
    "message_for_encoding",
    "message_for_schema",
    "routes_for_key",
    "schema_from_encoding",
]


@dataclass(frozen=True)
class Route:
    """One entry of the key space.

    Attributes
    ----------
    key : str
        Key expression; may end in ``/*`` or ``/**``.
    kind : {"query", "publish", "liveliness"}
    message : type of Message or None
        The request of a query, or the payload of a publication.
    reply : type of Message or None
        The reply of a query (an :class:`ErrorReply` on failure).
    doc : str
    """

    key: str
    kind: Literal["query", "publish", "liveliness"]
    message: type[Message] | None
    reply: type[Message] | None
    doc: str


ROUTES: Final[tuple[Route, ...]] = (
    Route(topics.LEARN, "query", LearnRequest, LearnReply, "learn a skill"),
    Route(topics.SKILLS, "query", ListSkillsRequest, SkillList, "list skills"),
    Route(topics.MODEL, "query", ModelRequest, ModelReply, "get a revision"),
    Route(topics.DELETE, "query", DeleteRequest, DeleteReply, "delete a skill"),
    Route(topics.REFINE, "query", Refinement, LearnReply, "refine, with a reply"),
    Route(topics.REFINE, "publish", Refinement, None, "refine, fire and forget"),
    Route(topics.UPDATES_ALL, "publish", ModelUpdate, None, "a skill changed"),
    Route(topics.OBSTACLES, "publish", ObstacleSet, None, "perceived obstacles"),
    Route(topics.LANDMARKS, "publish", LandmarkSet, None, "perceived landmarks"),
    Route(f"{topics.STATUS}/*/*", "query", StatusRequest, ServiceStatus, "status"),
    Route(f"{topics.ALIVE}/*/*", "liveliness", None, None, "a process is alive"),
    # robot drivers and reproduction
    Route(
        topics.REPRODUCE, "query", ReproduceRequest, ReproduceReply, "reproduce a skill"
    ),
    Route(topics.ROBOT_STATE_ALL, "publish", RobotState, None, "joint state, 100 Hz"),
    Route(
        f"{topics.ROBOTS}/*/execute",
        "query",
        ExecuteRequest,
        ExecuteResult,
        "execute a trajectory",
    ),
    Route(
        f"{topics.ROBOTS}/*/cancel", "query", CancelRequest, CancelReply, "cancel it"
    ),
    Route(
        f"{topics.ROBOTS}/*/teach",
        "query",
        TeachRequest,
        TeachResult,
        "record a kinesthetic demonstration",
    ),
)

_ALL_MESSAGES: tuple[type[Message], ...] = (
    DeleteReply,
    DeleteRequest,
    ErrorReply,
    LandmarkSet,
    LearnReply,
    LearnRequest,
    ListSkillsRequest,
    ModelReply,
    ModelRequest,
    ModelUpdate,
    ObstacleSet,
    Refinement,
    ServiceStatus,
    SkillList,
    StatusRequest,
    # robot drivers and reproduction
    CancelReply,
    CancelRequest,
    ExecuteRequest,
    ExecuteResult,
    ReproduceReply,
    ReproduceRequest,
    RobotState,
    TeachRequest,
    TeachResult,
)
MESSAGES: Final[dict[str, type[Message]]] = {m.schema_name(): m for m in _ALL_MESSAGES}
"""Schema name (``tlgc.LearnRequest/v1``) to model class."""


def message_for_schema(name: str) -> type[Message]:
    """Return the model class of a schema name.

    Parameters
    ----------
    name : str
        E.g. ``"tlgc.LearnRequest/v1"``.

    Returns
    -------
    type of Message

    Raises
    ------
    KeyError
        If no model has that name; the message lists the known ones.
    """
    try:
        return MESSAGES[name]
    except KeyError:
        raise KeyError(
            f"unknown schema {name!r}; expected one of {sorted(MESSAGES)}"
        ) from None


def schema_from_encoding(encoding: str) -> str | None:
    """Return the schema part of a zenoh encoding string, or None.

    ``"application/msgpack;tlgc.LearnRequest/v1"`` gives ``"tlgc.LearnRequest/v1"``.
    """
    _, _, schema = encoding.partition(";")
    return schema or None


def message_for_encoding(encoding: str) -> type[Message] | None:
    """Return the model named by a zenoh encoding string, or None if it names none."""
    schema = schema_from_encoding(encoding)
    return MESSAGES.get(schema) if schema else None


def key_matches(pattern: str, key: str) -> bool:
    """Tell whether a concrete ``key`` matches ``pattern`` (``*`` and ``**`` chunks).

    Parameters
    ----------
    pattern : str
        Key expression whose chunks may be ``*`` (one chunk) or ``**`` (any
        number of chunks, none included).
    key : str
        Concrete key expression.

    Returns
    -------
    bool
    """
    return _match(pattern.split("/"), key.split("/"))


def _match(pat: list[str], key: list[str]) -> bool:
    if not pat:
        return not key
    head, rest = pat[0], pat[1:]
    if head == "**":
        return any(_match(rest, key[i:]) for i in range(len(key) + 1))
    if not key:
        return False
    return (head in ("*", key[0])) and _match(rest, key[1:])


def routes_for_key(key: str) -> list[Route]:
    """Return the routes whose key expression matches the concrete ``key``."""
    return [r for r in ROUTES if key_matches(r.key, key)]
