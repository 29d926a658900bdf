"""A running goal of the robot driver: its progress, stop, recording and outcome.

The spec of a goal (:class:`~services.robot_driver.goals.GoalSpec`) is frozen;
what changes while it runs is here. Joint rows are ``(n, nq)`` [rad], end-effector
rows ``(n, 3)`` [m] and its rotations ``(n, 3, 3)`` (``world_R_ee``), one per
simulation step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from schemas.robot import Compliance
from services.robot_driver.goals import GoalSpec, Reference

FloatArray = npt.NDArray[np.float64]
Phase = Literal["track", "stop", "settle", "done"]


@dataclass
class Progress:
    """How far a goal is, and how it is doing.

    Attributes
    ----------
    phase : {"track", "stop", "settle", "done"}
        Tracking the reference, following the stop, holding the end, or over.
    step : int
        Reference rows tracked.
    stop_step : int
        Stop rows followed.
    settle_steps : int
        Steps held at the end.
    code, message : str
        The result so far ("success" until something goes wrong).
    max_error : float
        Largest joint tracking error while tracking [rad].
    """

    phase: Phase = "track"
    step: int = 0
    stop_step: int = 0
    settle_steps: int = 0
    code: str = "success"
    message: str = ""
    max_error: float = 0.0


@dataclass
class Recording:
    """What the arm did, in chunks of rows joined when the goal ends.

    Attributes
    ----------
    q : list of ndarray, each (m, nq)
        Joint positions after each step [rad].
    ref : list of ndarray, each (m, nq)
        The reference of each step [rad].
    ee : list of ndarray, each (m, 3)
        End-effector positions after each step [m] (teach goals only).
    ee_rotations : list of ndarray, each (m, 3, 3)
        End-effector rotations ``world_R_ee`` after each step (teach goals only).
    """

    q: list[FloatArray] = field(default_factory=list)
    ref: list[FloatArray] = field(default_factory=list)
    ee: list[FloatArray] = field(default_factory=list)
    ee_rotations: list[FloatArray] = field(default_factory=list)

    def add(self, q: FloatArray, ref: FloatArray) -> None:
        """Append rows of positions and their reference, both (m, nq)."""
        self.q.append(q)
        self.ref.append(ref)


@dataclass
class Run:
    """A goal while the arm executes it.

    Attributes
    ----------
    spec : GoalSpec
        What to do.
    q_start : ndarray, shape (nq,)
        Joint positions when the goal started [rad].
    progress : Progress
    recording : Recording
    stop : Reference, optional
        The jerk-limited stop, once one is planned.
    """

    spec: GoalSpec
    q_start: FloatArray
    progress: Progress = field(default_factory=Progress)
    recording: Recording = field(default_factory=Recording)
    stop: Reference | None = None

    @property
    def fraction_done(self) -> float:
        """Fraction of the reference tracked, in [0, 1]."""
        return min(1.0, self.progress.step / max(1, self.spec.n_steps))


@dataclass(frozen=True, eq=False)
class Outcome:
    """What an :class:`~services.robot_driver.arm.Arm` reports when a goal is over.

    Attributes
    ----------
    code : str
    message : str
    duration : float
        Simulated time of the goal [s].
    dt : float
        The simulation step [s], between two recorded steps.
    times : ndarray, shape (n,)
        Time of each recorded step from the start of the goal [s].
    q : ndarray, shape (n, nq)
        Joint positions at each recorded step [rad].
    q_ref : ndarray, shape (n, nq)
        The reference at each recorded step [rad].
    ee : ndarray, shape (n, 3), optional
        End effector at each step [m] (recorded by teach goals).
    ee_rotations : ndarray, shape (n, 3, 3), optional
        ``world_R_ee`` at each step (recorded by teach goals, with ``ee``).
    final_q : ndarray, shape (nq,)
        [rad].
    max_error : float
        Largest joint tracking error while tracking [rad].
    q_start : ndarray, shape (nq,)
        Joint positions when the goal started [rad].
    compliance : Compliance, optional
        The compliance of the goal.
    """

    code: str
    message: str
    duration: float
    dt: float
    times: FloatArray
    q: FloatArray
    q_ref: FloatArray
    ee: FloatArray | None
    final_q: FloatArray
    max_error: float
    q_start: FloatArray
    compliance: Compliance | None = None
    ee_rotations: FloatArray | None = None


def outcome_of(run: Run, final_q: FloatArray, dt: float) -> Outcome:
    """Return the outcome of a finished run (its recording joined).

    Parameters
    ----------
    run : Run
    final_q : ndarray, shape (nq,)
        Where the arm ended [rad].
    dt : float
        The simulation step [s].
    """
    nq = final_q.shape[0]
    recording = run.recording
    q = _rows(recording.q, nq)
    n = q.shape[0]
    return Outcome(
        code=run.progress.code,
        message=run.progress.message,
        duration=n * dt,
        dt=dt,
        times=np.arange(1, n + 1, dtype=np.float64) * dt,
        q=q,
        q_ref=_rows(recording.ref, nq),
        ee=_rows(recording.ee, 3) if recording.ee else None,
        final_q=np.array(final_q),
        max_error=run.progress.max_error,
        q_start=run.q_start,
        compliance=run.spec.compliance,
        ee_rotations=(
            np.concatenate(recording.ee_rotations) if recording.ee_rotations else None
        ),
    )


def _rows(chunks: list[FloatArray], width: int) -> FloatArray:
    """Join recorded chunks of rows into one (n, width) array (a copy)."""
    if not chunks:
        return np.zeros((0, width))
    return np.concatenate(chunks, axis=0)
