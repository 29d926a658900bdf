"""``tlgc inspect`` and ``plot``: a recording summarized, a skill drawn.

``record``, ``replay`` and ``viz`` run the recorder, the replay and the live
viewer with their own flags (rows of kind ``"own"`` in the command table).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from schemas import topics
from services.cli.client import ask
from services.cli.output import Progress
from services.cli.table import EXIT_USAGE


def inspect(args: argparse.Namespace) -> int:
    """Print the summary of a recording; with ``--recover``, of its recovered copy.

    The reading shows its progress on stderr (:class:`Progress`); a file that
    does not start with the MCAP magic is refused (status 2).
    """
    from mcap.exceptions import McapError
    from mcap.writer import MCAP0_MAGIC

    from services.recordings.recover import recover
    from services.recordings.summary import summarize

    path = Path(args.recording)
    if not path.is_file():
        sys.stderr.write(f"tlgc inspect: no such file: {path}\n")
        return EXIT_USAGE
    with path.open("rb") as f:
        if f.read(len(MCAP0_MAGIC)) != MCAP0_MAGIC:
            sys.stderr.write(
                f"tlgc inspect: {path}: not an MCAP file (no MCAP magic at its start)\n"
            )
            return EXIT_USAGE
    try:
        if args.recover is not None:
            progress = Progress(f"tlgc inspect: recovering {path.name}")
            report = recover(path, Path(args.recover), progress=progress)
            sys.stdout.write(report.text() + "\n")
            path = Path(args.recover)
        summary = summarize(
            path, progress=Progress(f"tlgc inspect: reading {path.name}")
        )
    except (McapError, ValueError) as exc:
        sys.stderr.write(f"tlgc inspect: {path}: {exc}\n")
        return EXIT_USAGE
    if args.json:
        sys.stdout.write(json.dumps(summary.as_dict(), indent=2) + "\n")
    else:
        sys.stdout.write(summary.text() + "\n")
    return 0


def plot(args: argparse.Namespace) -> int:
    """Draw a skill and reproductions from random starts to a PNG file.

    A skill with orientation is drawn with the tool's axes along its directrix
    and its reproductions.
    """
    import numpy as np

    import tlgc
    from schemas.skills import ModelReply, ModelRequest
    from services.scene.figures import plot_skill

    req = ModelRequest(name=args.name, revision=args.revision)
    reply = ask(args, topics.MODEL, req, ModelReply)
    model = tlgc.model_from_bytes(reply.model)
    reproductions, orientations = [], []
    if args.reproductions > 0:
        starts = tlgc.sample_starts(
            model, args.reproductions, np.random.default_rng(args.seed)
        )
        reproduced = tlgc.reproduce(model, starts)
        if isinstance(reproduced, tlgc.Poses):  # a skill with orientation
            reproductions = list(reproduced.positions)
            orientations = list(reproduced.orientations)
        else:
            reproductions = list(reproduced)
    info = reply.info
    title = args.title or (
        f"{info.name} revision {info.revision}: {info.options.cross_section} "
        f"cylinder, {info.n_demos} demonstrations, {len(reproductions)} reproductions"
    )
    out = plot_skill(
        model,
        args.output,
        reproductions=reproductions,
        orientations=orientations,
        title=title,
    )
    sys.stdout.write(f"wrote {out}\n")
    return 0
