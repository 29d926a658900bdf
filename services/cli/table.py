"""Every subcommand of ``tlgc``, one row each: name, help, what runs it, its flags.

The parser (:func:`services.cli.main.build_parser`) is built from
:data:`COMMANDS` alone, and a command imports only the module its row names,
when it runs. This module imports the standard library and the vocabularies only.

A row's ``kind`` says how it runs:

- ``"local"``: ``function(args) -> int`` on this machine;
- ``"client"``: the same, against a running system: it takes the
  :data:`CONNECTION` flags, and its failures map to the exit status
  (1 refused, 2 bad input, 3 unreachable);
- ``"own"``: ``function(argv) -> int`` parses its own flags (a service, the
  recorder, the replay, the live viewer; ``tlgc NAME --help`` lists them).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Final, Literal, NamedTuple

from schemas.vocabulary import (
    ALIGNMENTS,
    CORRESPONDENCES,
    PROFILES,
    ROBOT_MODELS,
    SECTION_KINDS,
    STRATEGIES,
)

EXIT_REFUSED: Final = 1
"""Exit status: the service refused the request (or the motion failed)."""
EXIT_USAGE: Final = 2
"""Exit status: bad usage or input file."""
EXIT_UNAVAILABLE: Final = 3
"""Exit status: the system, or the service, is not reachable."""

LOG_LEVELS: Final = ("DEBUG", "INFO", "WARNING", "ERROR")


class Flag(NamedTuple):
    """One argument of a subcommand: ``parser.add_argument(*names, **options)``."""

    names: tuple[str, ...]
    options: Mapping[str, Any]


def flag(*names: str, **options: Any) -> Flag:
    """Return the :class:`Flag` of ``add_argument(*names, **options)``."""
    return Flag(names, options)


class Command(NamedTuple):
    """One subcommand.

    Attributes
    ----------
    name : str
    help : str
        One line for ``tlgc --help``.
    target : str
        ``"module:function"`` that runs it.
    kind : {"local", "client", "own"}
    flags : tuple of Flag
        Its own flags (a client also takes :data:`CONNECTION`).
    """

    name: str
    help: str
    target: str
    kind: Literal["local", "client", "own"] = "local"
    flags: tuple[Flag, ...] = ()


CONNECTION: Final = (
    flag(
        "--connect",
        dest="router",
        metavar="tcp/HOST:PORT",
        help="router endpoint; HOST:PORT means TCP (env TLGC_ROUTER; default "
        "tcp/127.0.0.1:7447)",
    ),
    flag("--config", type=Path, help="TOML settings file (env TLGC_CONFIG)"),
    flag(
        "--timeout",
        dest="timeout_s",
        type=float,
        help="request timeout [s] (env TLGC_TIMEOUT_S; default 10)",
    ),
    flag("--log-level", choices=LOG_LEVELS, help="(env TLGC_LOG_LEVEL)"),
    flag("--json", action="store_true", help="print the reply as JSON"),
    flag(
        "--connect-timeout",
        dest="connect_timeout_s",
        type=float,
        help="how long to wait for the router [s] (env TLGC_CONNECT_TIMEOUT_S; "
        "default 2, at most --timeout)",
    ),
)
"""The flags of every client: the settings of :mod:`services.cli.connection`."""

_ENDPOINT = "tcp/HOST:PORT"


def _router_endpoint(help_text: str, **options: Any) -> tuple[Flag, Flag]:
    """Return ``--connect`` of a command that starts the router, and ``--listen``.

    ``--listen``, the former name, still works and is left out of the help.
    """
    return (
        flag("--connect", dest="listen", metavar=_ENDPOINT, help=help_text, **options),
        flag("--listen", dest="listen", help=argparse.SUPPRESS, **options),
    )


_REVISION = flag("--revision", type=int, help="default the latest")

COMMANDS: Final[tuple[Command, ...]] = (
    Command(
        "demo",
        "run the main job end to end",
        "services.cli.showcases:demo",
        flags=(flag("--out", default="out", help="folder for the plot and recording"),),
    ),
    Command(
        "up",
        "start the router and every service on this machine",
        "services.cli.system:up",
        flags=(
            *_router_endpoint(
                "where the router listens and clients connect (HOST:PORT means "
                "TCP; env TLGC_LISTEN or TLGC_ROUTER; default tcp/127.0.0.1:7447)"
            ),
            flag("--store", help="the learner's SQLite file (env TLGC_STORE)"),
            flag("--scenario", help="the perception scenario (env TLGC_SCENARIO)"),
            flag(
                "--no-perception", action="store_true", help="do not start perception"
            ),
            flag(
                "--record",
                type=Path,
                metavar="FILE",
                help="also record the session to this MCAP file (tlgc inspect FILE)",
            ),
            flag(
                "--robots",
                default="sawyer,jaco",
                help="simulated robots, one driver each (default sawyer,jaco; none: "
                "no drivers and no reproduction service)",
            ),
            flag(
                "--time-scale",
                type=float,
                help="the drivers simulate this many times faster than real time "
                "while they execute (default 1)",
            ),
            flag("--config", type=Path, help="TOML settings file (env TLGC_CONFIG)"),
            flag("--log-level", choices=LOG_LEVELS),
        ),
    ),
    Command(
        "reproduce",
        "reproduce a skill on a robot (and execute it there)",
        "services.cli.robots:reproduce",
        "client",
        (
            flag("name", help="skill name"),
            flag("--robot", required=True, choices=ROBOT_MODELS),
            flag(
                "--start",
                metavar="X,Y,Z",
                help="start point [m] (default the robot's end-effector position)",
            ),
            flag(
                "--start-orientation",
                metavar="QX,QY,QZ,QW",
                help="the tool's orientation at the start, a unit quaternion "
                "scalar-last (skills with orientation; default their mean)",
            ),
            _REVISION,
            flag(
                "--correspondence",
                choices=CORRESPONDENCES,
                default=None,
                help="demos: the start's weights among the demonstrations; polar: "
                "the paper's start coordinates (default: the skill's, demos or, "
                "for the reference profile, polar)",
            ),
            flag("--strategy", choices=STRATEGIES, default="fixed"),
            flag(
                "--no-obstacles",
                action="store_true",
                help="ignore the perceived obstacles",
            ),
            flag(
                "--generalize",
                action="store_true",
                help="generalize to the perceived landmarks when one has moved",
            ),
            flag("--execute", action="store_true", help="run it on the robot"),
            flag(
                "-o",
                "--output",
                type=Path,
                help="write the reproduction: .csv (t,x,y,z[,qx,qy,qz,qw], readable "
                "by tlgc learn) or .npz (times, positions[, orientations])",
            ),
        ),
    ),
    Command(
        "learn",
        "learn a skill from demonstrations",
        "services.cli.skills:learn",
        "client",
        (
            flag("name", help="skill name (letters, digits, _ . -)"),
            flag(
                "demos",
                type=Path,
                help=".npz with a 'demos' array, .json, or a folder of .csv files; "
                "each may carry orientations (quaternions qx,qy,qz,qw)",
            ),
            flag("--cross-section", choices=SECTION_KINDS, help="default spline"),
            flag("--profile", choices=PROFILES, help="default paper"),
            flag("--n-points", type=int, help="common length after alignment"),
            flag(
                "--trim",
                type=int,
                nargs=2,
                metavar=("HEAD", "TAIL"),
                help="samples dropped at the start and the end (default 0 0)",
            ),
            flag("--alignment", choices=ALIGNMENTS, help="default resample"),
            flag("--margin", type=float, help="relative enlargement of the sections"),
            flag("--min-thickness", type=float, help="smallest section half-width [m]"),
        ),
    ),
    Command(
        "skills",
        "list the skills",
        "services.cli.skills:list_skills",
        "client",
        (flag("--prefix", default="", help="only names starting with this"),),
    ),
    Command(
        "model",
        "get one revision of a skill",
        "services.cli.skills:model",
        "client",
        (
            flag("name"),
            _REVISION,
            flag("-o", "--output", type=Path, help="write the model (tlgc .npz) here"),
        ),
    ),
    Command(
        "delete",
        "delete a skill and all its revisions",
        "services.cli.skills:delete",
        "client",
        (flag("name"),),
    ),
    Command(
        "status",
        "list the processes that are alive",
        "services.cli.system:status",
        "client",
    ),
    Command(
        "demo-system",
        "start the system, learn, query, stop",
        "services.cli.showcases:demo_system",
        flags=(
            flag("--out", default="out", help="folder for the store and the model"),
            *_router_endpoint(
                "router endpoint (default a free port on 127.0.0.1)", default=None
            ),
        ),
    ),
    Command(
        "inspect",
        "summarize a recording (or recover it)",
        "services.cli.recordings:inspect",
        flags=(
            flag("recording", help="an MCAP file of tlgc record"),
            flag(
                "--recover",
                metavar="OUT",
                help="rewrite the complete chunks of a file cut short (kill -9) to "
                "OUT, a valid recording, and summarize that",
            ),
            flag("--json", action="store_true", help="print the summary as JSON"),
        ),
    ),
    Command(
        "plot",
        "draw a skill in 3-D (PNG)",
        "services.cli.recordings:plot",
        "client",
        (
            flag("name"),
            flag("-o", "--output", type=Path, required=True, help="the PNG file"),
            _REVISION,
            flag(
                "--reproductions",
                type=int,
                default=6,
                help="from random starts (default 6)",
            ),
            flag("--seed", type=int, default=0, help="of the starts (default 0)"),
            flag("--title", default="", help="default names the skill"),
        ),
    ),
    Command(
        "alive",
        "exit 0 if SERVICE is alive (healthchecks)",
        "services.cli.system:alive",
        "client",
        (
            flag("service"),
            flag(
                "--this-host",
                action="store_true",
                help="only a process on this host (its status names the host)",
            ),
        ),
    ),
    Command(
        "record",
        "record the running system to an MCAP file",
        "services.recorder.main:main",
        "own",
    ),
    Command(
        "replay",
        "republish a recording into a running system",
        "services.replay.main:main",
        "own",
    ),
    Command(
        "viz",
        "serve the session live to Foxglove",
        "services.visualizer.main:main",
        "own",
    ),
    *(
        Command(
            name.replace("_", "-"),
            f"run the {name.replace('_', ' ')}",
            f"services.{name}.main:main",
            "own",
        )
        for name in ("router", "learner", "perception", "robot_driver", "reproduction")
    ),
)
"""The subcommands, in the order ``tlgc --help`` lists them."""

BY_NAME: Final = {c.name: c for c in COMMANDS}

ALIASES: Final[Mapping[str, str]] = {"robot_driver": "robot-driver"}
"""Former names of subcommands, still accepted and left out of the help."""
