"""Field types that several messages share: names, ids, times and bounded numbers.

Each is an ``Annotated`` type whose constraints pydantic checks and whose
description the exported JSON Schema carries. Units: times [s], stamps [ns]
since the Unix epoch.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from schemas.base import Array, shaped

__all__ = [
    "DeadlineNs",
    "GoalId",
    "JointName",
    "Matrix",
    "NonNegative",
    "Positive",
    "RequestId",
    "Revision",
    "RobotName",
    "SkillName",
    "StampNs",
    "Times",
]

SkillName = Annotated[
    str,
    Field(
        pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$",
        description="letters, digits, '_', '.', '-'; starts with a letter or digit; "
        "at most 128 characters (it is a key-expression chunk)",
    ),
]
Revision = Annotated[int, Field(ge=1, description="revision number, from 1")]
StampNs = Annotated[int, Field(ge=0, description="time since the Unix epoch, [ns]")]
RequestId = Annotated[
    str,
    Field(
        pattern=r"^[A-Za-z0-9_-]{8,64}$",
        description="client-generated id of a request (e.g. uuid4 hex); a repeat "
        "gets the first outcome instead of another revision",
    ),
]

RobotName = Annotated[
    str,
    Field(
        pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,31}$",
        description="robot instance, e.g. 'sawyer' or 'jaco' (a key-expression chunk)",
    ),
]


GoalId = Annotated[
    str,
    Field(
        pattern=r"^[A-Za-z0-9_.:-]{0,64}$",
        description="client-chosen id of a goal, echoed in states and results",
    ),
]


JointName = Annotated[str, Field(min_length=1, max_length=128)]


Times = Annotated[
    Array, shaped((None,)), Field(description="float array, shape (n,), [s]")
]


Matrix = Annotated[
    Array, shaped((None, None)), Field(description="float array, shape (n, ndof)")
]


NonNegative = Annotated[float, Field(ge=0)]


Positive = Annotated[float, Field(gt=0)]


DeadlineNs = Annotated[int, Field(ge=0, description="wall clock, [ns], Unix epoch")]
