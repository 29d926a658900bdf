"""The reproduction service's own error, and every error's reply.

:class:`ReproductionError` carries its :class:`~schemas.system.ErrorReply` code;
:func:`reproduction_errors` maps it and the core's, the robots' and the numbers'
failures to replies (the transport's are mapped where the service is served).
"""

from __future__ import annotations

import numpy as np

import sim_robot
import tlgc
from schemas.system import ErrorReply
from sim_robot.exceptions import InvalidTimingInput, TimingError


class ReproductionError(Exception):
    """A request that cannot be served; ``code`` is its :class:`ErrorReply` code."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


def reproduction_errors(exc: BaseException) -> ErrorReply | None:
    """Map the planner's and the core's exceptions to error replies.

    Returns None for any other exception (the transport's are mapped where the
    service is served).
    """
    message = str(exc)
    if isinstance(exc, ReproductionError):
        return ErrorReply(code=exc.code, message=message)  # type: ignore[arg-type]
    if isinstance(exc, tlgc.InvalidInput | InvalidTimingInput):
        return ErrorReply(code="invalid_input", message=message)
    if isinstance(exc, tlgc.TLGCError | sim_robot.SimRobotError | TimingError):
        return ErrorReply(code="infeasible", message=message)
    if isinstance(exc, np.linalg.LinAlgError | FloatingPointError | OverflowError):
        # The numbers of the request (or the skill) are beyond what the maths
        # handles: the request can be changed, the service is fine.
        return ErrorReply(
            code="infeasible",
            message=f"the skill's maths failed on this request's numbers "
            f"({type(exc).__name__}: {message:.200})",
        )
    return None
