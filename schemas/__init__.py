"""Every message of the TLGC system: pydantic v2 models (pydantic, numpy, msgpack only).

``schemas.base`` holds the message base and the codecs, ``schemas.topics`` the
key expressions, ``schemas.registry`` which message travels where; the messages
themselves are in ``skills`` (learner), ``refinement`` (a skill's
corrections), ``world`` (perception), ``robot`` (drivers), ``reproduction`` and
``system`` (errors, status); ``orientation`` holds the quaternion they share
(scalar-last ``(x, y, z, w)``) and ``fields`` the field types (names, ids,
times). This package never imports ``tlgc`` or ``services``.

``import schemas`` loads nothing but this file: each public name below is
imported from its module on first use (PEP 562), so a command that needs two
messages pays for two modules, and ``schemas.topics`` stays free of pydantic.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any, Final

if TYPE_CHECKING:
    from schemas.base import (
        Array,
        Message,
        Model,
        WireError,
        from_json,
        from_wire,
        to_json,
        to_wire,
    )
    from schemas.orientation import Quaternion
    from schemas.refinement import (
        CorrectedDemo,
        CorrectionPair,
        Refinement,
        RefineTarget,
    )
    from schemas.reproduction import Generalization, ReproduceReply, ReproduceRequest
    from schemas.robot import (
        CancelReply,
        CancelRequest,
        Compliance,
        ExecuteRequest,
        ExecuteResult,
        ForceBump,
        JointTrajectory,
        RobotState,
        TeachRequest,
        TeachResult,
        Tracking,
    )
    from schemas.skills import (
        CylinderGeometry,
        DeleteReply,
        DeleteRequest,
        EncodeOptions,
        LearnReply,
        LearnRequest,
        ListSkillsRequest,
        ModelReply,
        ModelRequest,
        ModelUpdate,
        SkillInfo,
        SkillList,
    )
    from schemas.system import ErrorReply, ServiceStatus, StatusRequest
    from schemas.world import (
        Landmark,
        LandmarkSet,
        Obstacle,
        ObstacleSet,
        PointCloud,
        Sphere,
    )

_HOMES: Final[dict[str, tuple[str, ...]]] = {
    "schemas.base": (
        "Array",
        "Message",
        "Model",
        "WireError",
        "from_json",
        "from_wire",
        "to_json",
        "to_wire",
    ),
    "schemas.robot": (
        "CancelReply",
        "CancelRequest",
        "Compliance",
        "ExecuteRequest",
        "ExecuteResult",
        "ForceBump",
        "JointTrajectory",
        "RobotState",
        "TeachRequest",
        "TeachResult",
        "Tracking",
    ),
    "schemas.orientation": ("Quaternion",),
    "schemas.refinement": (
        "CorrectedDemo",
        "CorrectionPair",
        "RefineTarget",
        "Refinement",
    ),
    "schemas.reproduction": ("Generalization", "ReproduceReply", "ReproduceRequest"),
    "schemas.skills": (
        "CylinderGeometry",
        "DeleteReply",
        "DeleteRequest",
        "EncodeOptions",
        "LearnReply",
        "LearnRequest",
        "ListSkillsRequest",
        "ModelReply",
        "ModelRequest",
        "ModelUpdate",
        "SkillInfo",
        "SkillList",
    ),
    "schemas.system": ("ErrorReply", "ServiceStatus", "StatusRequest"),
    "schemas.world": (
        "Landmark",
        "LandmarkSet",
        "Obstacle",
        "ObstacleSet",
        "PointCloud",
        "Sphere",
    ),
}
_MODULE_OF: Final = {name: module for module, names in _HOMES.items() for name in names}

__all__ = [
    "Array",
    "CancelReply",
    "CancelRequest",
    "Compliance",
    "CorrectedDemo",
    "CorrectionPair",
    "CylinderGeometry",
    "DeleteReply",
    "DeleteRequest",
    "EncodeOptions",
    "ErrorReply",
    "ExecuteRequest",
    "ExecuteResult",
    "ForceBump",
    "Generalization",
    "JointTrajectory",
    "Landmark",
    "LandmarkSet",
    "LearnReply",
    "LearnRequest",
    "ListSkillsRequest",
    "Message",
    "Model",
    "ModelReply",
    "ModelRequest",
    "ModelUpdate",
    "Obstacle",
    "ObstacleSet",
    "PointCloud",
    "Quaternion",
    "RefineTarget",
    "Refinement",
    "ReproduceReply",
    "ReproduceRequest",
    "RobotState",
    "ServiceStatus",
    "SkillInfo",
    "SkillList",
    "Sphere",
    "StatusRequest",
    "TeachRequest",
    "TeachResult",
    "Tracking",
    "WireError",
    "from_json",
    "from_wire",
    "to_json",
    "to_wire",
]


def __getattr__(name: str) -> Any:
    """Import a public name from its module on first use, and keep it."""
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'schemas' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
