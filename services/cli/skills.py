"""``tlgc learn``, ``skills``, ``model``, ``delete``: the learner's skills.

Each imports the two messages it exchanges; ``learn`` also the demonstration
file reader (numpy).
"""

from __future__ import annotations

import argparse
import sys
import time
import uuid
from pathlib import Path
from typing import TYPE_CHECKING

from schemas import topics
from services.cli.client import ask
from services.cli.connection import Unreachable
from services.cli.output import iso, print_json

if TYPE_CHECKING:
    from schemas.skills import SkillInfo

LEARN_RETRY_AFTER_S = 1.0  # [s] before the one retry of a learn that got no reply


def info_line(info: SkillInfo) -> str:
    """Return one line that describes a revision of a skill."""
    o = info.options
    return (
        f"{info.name} revision {info.revision} ({info.kind} {iso(info.created_ns)}): "
        f"{info.n_points} points{' with orientations' if info.has_orientation else ''}"
        f", {info.n_demos} demos, {o.cross_section} sections, "
        f"{info.n_corrections} corrections, {info.model_size} bytes, "
        f"sha256 {info.model_sha256[:12]}"
    )


def learn(args: argparse.Namespace) -> int:
    """Learn a skill from the demonstrations of a file; print its revision."""
    from schemas.skills import EncodeOptions, LearnReply, LearnRequest
    from services.cli.demo_files import load_demos

    demos, times, orientations = load_demos(args.demos)
    given = {
        "cross_section": args.cross_section,
        "profile": args.profile,
        "n_points": args.n_points,
        "trim": tuple(args.trim) if args.trim else None,
        "alignment": args.alignment,
        "margin": args.margin,
        "min_thickness": args.min_thickness,
    }
    options = EncodeOptions(**{k: v for k, v in given.items() if v is not None})
    # A fresh id per learn: a retry of this request is answered once (issue 14).
    req = LearnRequest.from_arrays(
        args.name,
        demos,
        times=times,
        orientations=orientations,
        options=options,
        request_id=uuid.uuid4().hex,
    )
    try:
        reply = ask(args, topics.LEARN, req, LearnReply, long=True)
    except Unreachable:
        # The learn may have been stored before its reply was lost (a router
        # restart): the same request id gets the first outcome, never a second
        # revision.
        time.sleep(LEARN_RETRY_AFTER_S)
        reply = ask(args, topics.LEARN, req, LearnReply, long=True)
    if args.json:
        print_json(reply)
    else:
        sys.stdout.write(
            f"learned {info_line(reply.info)}; encoded in {reply.encode_s:.3f} s\n"
        )
    return 0


def list_skills(args: argparse.Namespace) -> int:
    """Print every skill (name, latest revision, when it changed)."""
    from schemas.skills import ListSkillsRequest, SkillList

    listing = ask(args, topics.SKILLS, ListSkillsRequest(prefix=args.prefix), SkillList)
    if args.json:
        print_json(listing)
        return 0
    rows = zip(listing.names, listing.revisions, listing.updated_ns, strict=True)
    for name, revision, updated in rows:
        sys.stdout.write(f"{name}\trevision {revision}\t{iso(updated)}\n")
    return 0


def model(args: argparse.Namespace) -> int:
    """Print one revision of a skill; with ``-o``, write its model file."""
    from schemas.skills import ModelReply, ModelRequest

    req = ModelRequest(name=args.name, revision=args.revision)
    reply = ask(args, topics.MODEL, req, ModelReply)
    if args.output is not None:
        Path(args.output).write_bytes(reply.model)
    if args.json:
        print_json(reply, exclude={"model"})
    else:
        sys.stdout.write(info_line(reply.info) + "\n")
        if args.output is not None:
            sys.stdout.write(f"wrote {args.output} (load it with tlgc.load)\n")
    return 0


def delete(args: argparse.Namespace) -> int:
    """Delete a skill and all its revisions."""
    from schemas.skills import DeleteReply, DeleteRequest

    reply = ask(args, topics.DELETE, DeleteRequest(name=args.name), DeleteReply)
    if args.json:
        print_json(reply)
    else:
        sys.stdout.write(
            f"deleted {reply.name} ({reply.deleted_revisions} revisions)\n"
        )
    return 0
