"""``tlgc reproduce``: a skill on a robot, planned and (with ``--execute``) run.

A skill with orientation is reproduced as poses: the tool's orientations are
unit quaternions scalar-last ``(x, y, z, w)``, printed beside the positions and
written with them by ``--output``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

    from schemas.reproduction import ReproduceReply

from schemas import topics
from services.cli.client import ask
from services.cli.output import print_json
from services.cli.table import EXIT_REFUSED, EXIT_USAGE


def _start(text: str | None) -> tuple[float, float, float] | None:
    """Return the point of ``--start X,Y,Z`` [m] (None if not given)."""
    if text is None:
        return None
    x, y, z = (float(c) for c in text.split(","))
    return (x, y, z)


def _numbers(text: str | None, count: int) -> tuple[float, ...] | None:
    """Return the ``count`` numbers of ``A,B,...`` (None if not given)."""
    if text is None:
        return None
    values = tuple(float(c) for c in text.split(","))
    if len(values) != count:
        raise ValueError(f"expected {count} numbers, got {len(values)}")
    return values


def reproduce(args: argparse.Namespace) -> int:
    """Ask the reproduction service for a motion; print it and how it ran."""
    from schemas.orientation import Quaternion
    from schemas.reproduction import Generalization, ReproduceReply, ReproduceRequest
    from schemas.robot import deadline_after
    from services.cli import connection

    try:
        start = _start(args.start)
    except ValueError:
        sys.stderr.write(f"tlgc reproduce: --start must be X,Y,Z, got {args.start!r}\n")
        return EXIT_USAGE
    try:
        xyzw = _numbers(args.start_orientation, 4)
        turn = Quaternion.from_xyzw(xyzw) if xyzw is not None else None
    except ValueError as exc:  # not four numbers, or not unit
        sys.stderr.write(
            "tlgc reproduce: --start-orientation must be QX,QY,QZ,QW, a unit "
            f"quaternion scalar last; got {args.start_orientation!r} ("
            f"{_reason(exc)})\n"
        )
        return EXIT_USAGE
    req = ReproduceRequest(
        skill=args.name,
        revision=args.revision,
        robot=args.robot,
        start=start,
        start_orientation=turn,
        correspondence=args.correspondence,
        strategy=args.strategy,
        avoid_obstacles=not args.no_obstacles,
        generalize=Generalization() if args.generalize else None,
        execute=args.execute,
        # A motion this command stops waiting for must never start (the driver
        # refuses a goal past its deadline).
        deadline_ns=(
            deadline_after(connection.from_args(args).learn_timeout_s)
            if args.execute
            else None
        ),
    )
    # An execution waits for the motion: it gets the learn timeout.
    reply = ask(args, topics.REPRODUCE, req, ReproduceReply, long=args.execute)
    if args.output is not None:
        write_reproduction(reply, args.output)
    if args.json:
        print_json(reply, exclude={"trajectory", "approach"})
        return 0
    ratio = reply.duration / max(reply.time_optimal_duration, 1e-9)
    sys.stdout.write(
        f"{reply.skill} revision {reply.revision} on {reply.robot} "
        f"({reply.correspondence} correspondence): "
        f"{reply.cartesian_path.shape[0]} points from "
        f"({reply.start[0]:.3f}, {reply.start[1]:.3f}, {reply.start[2]:.3f}) m, "
        f"{reply.duration:.2f} s ({ratio:.2f} x toppra's time-optimal "
        f"{reply.time_optimal_duration:.2f} s); reproduce {reply.reproduce_ms:.1f} ms, "
        f"IK {reply.ik_ms:.1f} ms, timing {reply.timing_ms:.1f} ms\n"
    )
    if reply.orientations is not None:
        sys.stdout.write(orientation_line(reply.orientations.to_numpy()) + "\n")
    if args.output is not None:
        sys.stdout.write(f"  wrote {args.output}\n")
    if reply.moved_landmarks:
        sys.stdout.write(f"  generalized: {', '.join(reply.moved_landmarks)} moved\n")
    if reply.obstacles:
        sys.stdout.write(
            f"  avoided {', '.join(reply.obstacles)}: clearance "
            f"{1e3 * (reply.min_clearance or 0.0):.1f} mm\n"
        )
    for what, result in (("approach", reply.approach_result), ("skill", reply.result)):
        if result is None:
            continue
        tracking = result.tracking
        errors = (
            f", tracking {1e3 * tracking.ee_rms_error:.2f} mm RMS / "
            f"{1e3 * tracking.ee_max_error:.2f} mm max"
            if tracking
            else ""
        )
        sys.stdout.write(
            f"  {what}: {result.code} in {result.duration:.2f} s{errors}"
            f"{': ' + result.message if result.message else ''}\n"
        )
    if reply.path_rms_error is not None and reply.path_max_error is not None:
        sys.stdout.write(
            f"  executed path within {1e3 * reply.path_rms_error:.2f} mm RMS, "
            f"{1e3 * reply.path_max_error:.2f} mm max of the reproduction\n"
        )
    failed = reply.result is not None and reply.result.code != "success"
    return EXIT_REFUSED if failed else 0


def _reason(exc: ValueError) -> str:
    """Return why a value was refused, in one line."""
    from pydantic import ValidationError

    if isinstance(exc, ValidationError):
        return "; ".join(e["msg"] for e in exc.errors(include_url=False))
    return str(exc)


def orientation_line(q: npt.NDArray[np.float64]) -> str:
    """Return one line on orientations ``q`` (K, 4) ``xyzw``: first, last, turn."""
    import numpy as np

    dot = min(abs(float(np.dot(q[0], q[-1]))), 1.0)
    turn = float(np.degrees(2.0 * np.arccos(dot)))

    def text(row: np.ndarray) -> str:
        return "(" + ", ".join(f"{c:.3f}" for c in row) + ")"

    return (
        f"  orientations (x, y, z, w): from {text(q[0])} to {text(q[-1])}, "
        f"{turn:.1f} deg apart"
    )


def write_reproduction(reply: ReproduceReply, path: Path) -> None:
    """Write a reproduction's times, positions and orientations to ``path``.

    ``.csv``: a header ``t,x,y,z`` (then ``qx,qy,qz,qw`` for a skill with
    orientation) and one row a point, as ``tlgc learn`` reads a folder of
    them; any other suffix: ``.npz`` with ``times`` (K,) [s], ``positions``
    (K, 3) [m] and ``orientations`` (K, 4).
    """
    import numpy as np

    times = reply.path_times.to_numpy()
    positions = reply.cartesian_path.to_numpy()
    turns = reply.orientations.to_numpy() if reply.orientations is not None else None
    if path.suffix == ".csv":
        header = "t,x,y,z" + (",qx,qy,qz,qw" if turns is not None else "")
        columns = [times[:, None], positions] + ([turns] if turns is not None else [])
        np.savetxt(path, np.hstack(columns), delimiter=",", header=header, comments="")
        return
    with path.open("wb") as f:
        if turns is None:
            np.savez(f, times=times, positions=positions)
        else:
            np.savez(f, times=times, positions=positions, orientations=turns)
