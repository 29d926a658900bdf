"""A recording's summary: channels, counts, skills, executions."""

from __future__ import annotations

import json
import re
import struct
from collections import Counter
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any, Final

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, ChunkIndex, Metadata, Schema
from mcap.records import Message as McapMessage
from mcap.stream_reader import breakup_chunk

from schemas.base import WireError, from_json
from schemas.robot import RobotState
from schemas.skills import ModelUpdate
from schemas.world import LandmarkSet, ObstacleSet
from services.recordings.channels import (
    END_METADATA,
    SESSION_METADATA,
    describe_counts,
    kind_counts,
)
from services.recordings.recover import Progress, Scan, complete_records
from services.recordings.sequences import SequenceCount, Sequences, describe_gaps


@dataclass
class ChannelSummary:
    """One channel of a recording."""

    topic: str
    message_encoding: str
    schema: str
    kind: str
    count: int


@dataclass
class RecordingSummary:
    """What ``tlgc inspect`` prints.

    Attributes
    ----------
    path : Path
    size : int
        [bytes]
    finished : bool
        The file has its summary (it was stopped cleanly).
    metadata : dict of str to dict
        Metadata records by name.
    channels : list of ChannelSummary
    messages : int
    chunks : int
    start_ns, end_ns : int
        First and last log time.
    skills : list of (str, int, str)
        (name, revision, event) of every skill change, in order.
    trajectories : Counter
        Trajectories each robot executed: how often its published state entered
        ``executing`` (for a new goal).
    goals : dict of str to list of str
        The goal ids of those executions, per robot (the reproduction service
        names a skill's trajectory after the skill, its approach ``approach``).
    sequences : dict of str to SequenceCount
        Numbered messages received and lost, per sender
        (:mod:`services.recordings.sequences`).
    """

    path: Path
    size: int
    finished: bool
    metadata: dict[str, dict[str, str]]
    channels: list[ChannelSummary]
    messages: int
    chunks: int
    start_ns: int
    end_ns: int
    skills: list[tuple[str, int, str]] = field(default_factory=list)
    trajectories: Counter[str] = field(default_factory=Counter)
    goals: dict[str, list[str]] = field(default_factory=dict)
    sequences: dict[str, SequenceCount] = field(default_factory=dict)

    def kind_counts(self) -> dict[str, int]:
        """Return the messages by what they are, as the recorder's stop line says."""
        return kind_counts((c.kind, c.count) for c in self.channels)

    @property
    def duration_s(self) -> float:
        """From the first message to the last, [s]."""
        return max(0, self.end_ns - self.start_ns) / 1e9

    def as_dict(self) -> dict[str, Any]:
        """Return the summary as JSON values."""
        return {
            "path": str(self.path),
            "size": self.size,
            "finished": self.finished,
            "metadata": self.metadata,
            "messages": self.messages,
            "chunks": self.chunks,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "duration_s": self.duration_s,
            "channels": [vars(c) for c in self.channels],
            "skills": [
                {"name": n, "revision": r, "event": e} for n, r, e in self.skills
            ],
            "by_kind": self.kind_counts(),
            "trajectories": dict(self.trajectories),
            "goals": self.goals,
            "sequences": {k: vars(v) for k, v in self.sequences.items()},
        }

    def text(self) -> str:
        """Return the human-readable summary."""
        session = self.metadata.get(SESSION_METADATA, {})
        end = self.metadata.get(END_METADATA, {})
        robots = sorted(
            {
                r
                for r in (
                    session.get("robots", "") + "," + end.get("robots", "")
                ).split(",")
                if r
            }
        )
        lines = [
            f"{self.path}: {self.size} bytes, "
            + ("finished" if self.finished else "UNFINISHED (tlgc inspect --recover)"),
            f"session {session.get('session', '?')}, recorded by tlgc "
            f"{session.get('version', '?')} on {session.get('host', '?')}; "
            f"robots: {', '.join(robots) or 'none'}",
            f"{self.messages} messages in {self.chunks} chunks over "
            f"{self.duration_s:.3f} s"
            + (f", from {_iso(self.start_ns)}" if self.messages else ""),
            f"  {describe_counts(self.kind_counts()) or 'none'}",
            f"{len(self.channels)} channels:",
        ]
        width = max((len(c.topic) for c in self.channels), default=10)
        for c in sorted(self.channels, key=lambda c: (c.kind == "viz", c.topic)):
            lines.append(
                f"  {c.topic:<{width}}  {c.count:>8}  {c.message_encoding:<9} "
                f"{c.schema or '-'}  ({c.kind})"
            )
        learnt = [s for s in self.skills if s[2] != "deleted"]
        lines.append(f"skills learnt: {len(learnt)}")
        lines += [f"  {n} revision {r} ({e})" for n, r, e in self.skills]
        total = sum(self.trajectories.values())
        lines.append(f"trajectories executed: {total}")
        for robot, n in sorted(self.trajectories.items()):
            goals = ", ".join(g or "-" for g in self.goals.get(robot, []))
            lines.append(f"  {robot}: {n}" + (f" (goals {goals})" if goals else ""))
        lines += describe_gaps(self.sequences)
        return "\n".join(lines)


def _iso(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, UTC).isoformat(timespec="milliseconds")


_SKILL_SCHEMA: Final = ModelUpdate.schema_name()


# Recordings made before version 2 (orientations as (w, x, y, z) lists) count the
# same: the fields read here (robot, mode, goal_id, seq) did not change.
_STATE_SCHEMAS: Final = (RobotState.schema_name(), "tlgc.RobotState/v1")


_WORLD_SCHEMAS: Final = (
    ObstacleSet.schema_name(),
    LandmarkSet.schema_name(),
    "tlgc.LandmarkSet/v1",
)


_ROBOT: Final = re.compile(rb'"robot"\s*:\s*"([A-Za-z0-9_.-]+)"')


def _wanted(channel: Channel, schema: Schema | None) -> bool:
    """Tell whether ``summarize`` reads this channel's messages."""
    return (
        schema is not None
        and schema.name in (_SKILL_SCHEMA, *_STATE_SCHEMAS, *_WORLD_SCHEMAS)
        and channel.message_encoding == "json"
    )


@dataclass
class _Executions:
    """Counts executions from robot states: each entry into ``executing``, per goal."""

    counts: Counter[str] = field(default_factory=Counter)
    goal: dict[str, str | None] = field(default_factory=dict)
    goals: dict[str, list[str]] = field(default_factory=dict)

    def feed(self, data: bytes) -> None:
        if b"executing" not in data:  # most states: only who stopped executing
            found = _ROBOT.search(data)
            if found is not None and self.goal.get(found.group(1).decode()) is None:
                return
        try:
            state = json.loads(data)
            robot, mode = str(state["robot"]), state.get("mode")
            goal = str(state.get("goal_id", ""))
        except (ValueError, KeyError, TypeError):
            return
        if mode != "executing":
            self.goal[robot] = None
            return
        if self.goal.get(robot) != goal:
            self.counts[robot] += 1
            self.goal[robot] = goal
            self.goals.setdefault(robot, []).append(goal)


def summarize(path: Path, progress: Progress | None = None) -> RecordingSummary:
    """Summarize a recording: channels, counts, duration, skills, trajectories.

    A finished file is read through its summary and only the chunks holding
    skill changes or robot states are decompressed, in file order (the order
    the recorder wrote them). A file without its summary (after a ``kill -9``)
    is scanned up to its last complete chunk.

    Parameters
    ----------
    path : Path
    progress : callable, optional
        ``progress(done, total)`` in [bytes] of the file, after each chunk read
        (``tlgc inspect`` shows it).

    Raises
    ------
    McapError
        If ``path`` is not an MCAP file.
    """
    size = path.stat().st_size
    with path.open("rb") as f:
        try:
            summary = make_reader(f).get_summary()
        except (McapError, struct.error, EOFError, ValueError):
            summary = None
        if summary is None or summary.statistics is None:
            return _summarize_unfinished(path, size, progress)
        stats = summary.statistics
        metadata = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
        result = RecordingSummary(
            path,
            size,
            True,
            metadata,
            _channel_summaries(
                summary.channels, summary.schemas, stats.channel_message_counts
            ),
            stats.message_count,
            stats.chunk_count,
            stats.message_start_time,
            stats.message_end_time,
        )
        wanted = _wanted_channels(summary.channels, summary.schemas)
        messages = _chunk_messages(f, summary.chunk_indexes, wanted, size, progress)
        topics = {cid: c.topic for cid, c in summary.channels.items()}
        _read_events(result, messages, wanted, topics)
    if progress is not None:
        progress(size, size)
    return result


def _summarize_unfinished(
    path: Path, size: int, progress: Progress | None
) -> RecordingSummary:
    scan = Scan()
    channels: dict[int, Channel] = {}
    schemas: dict[int, Schema] = {}
    metadata: dict[str, dict[str, str]] = {}
    counts: Counter[int] = Counter()
    start, end = None, 0
    wanted: dict[int, str] = {}
    events: list[McapMessage] = []
    for record in complete_records(path, scan, progress):
        if isinstance(record, McapMessage):
            counts[record.channel_id] += 1
            start = record.log_time if start is None else min(start, record.log_time)
            end = max(end, record.log_time)
            if record.channel_id in wanted:
                events.append(record)
        elif isinstance(record, Channel):
            channels[record.id] = record
            wanted = _wanted_channels(channels, schemas)
        elif isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Metadata):
            metadata[record.name] = dict(record.metadata)
    result = RecordingSummary(
        path,
        size,
        False,
        metadata,
        _channel_summaries(channels, schemas, counts),
        sum(counts.values()),
        scan.chunks,
        start or 0,
        end,
    )
    topics = {cid: c.topic for cid, c in channels.items()}
    _read_events(result, iter(events), wanted, topics)
    return result


def _channel_summaries(
    channels: dict[int, Channel],
    schemas: dict[int, Schema],
    counts: Mapping[int, int],
) -> list[ChannelSummary]:
    out = []
    for cid, channel in sorted(channels.items()):
        schema = schemas.get(channel.schema_id)
        out.append(
            ChannelSummary(
                channel.topic,
                channel.message_encoding,
                schema.name if schema is not None else "",
                channel.metadata.get("kind", ""),
                counts.get(cid, 0),
            )
        )
    return out


def _wanted_channels(
    channels: dict[int, Channel], schemas: dict[int, Schema]
) -> dict[int, str]:
    """Return the schema name of each channel ``summarize`` reads, by channel id."""
    out = {}
    for cid, channel in channels.items():
        schema = schemas.get(channel.schema_id)
        if _wanted(channel, schema):
            assert schema is not None
            out[cid] = schema.name
    return out


def _chunk_messages(
    f: IO[bytes],
    chunk_indexes: list[ChunkIndex],
    wanted: dict[int, str],
    size: int,
    progress: Progress | None,
) -> Iterator[McapMessage]:
    """Yield the messages of ``wanted`` channels, chunk by chunk in file order.

    A chunk whose index lists none of those channels is not read.
    """
    for index in sorted(chunk_indexes, key=lambda c: c.chunk_start_offset):
        if wanted.keys() & index.message_index_offsets.keys():
            f.seek(index.chunk_start_offset + 1 + 8)  # opcode and record length
            chunk = Chunk.read(ReadDataStream(f))
            for record in breakup_chunk(chunk):
                if isinstance(record, McapMessage) and record.channel_id in wanted:
                    yield record
        if progress is not None:
            progress(index.chunk_start_offset + index.chunk_length, size)


def _read_events(
    result: RecordingSummary,
    messages: Iterator[McapMessage],
    wanted: dict[int, str],
    topics: dict[int, str],
) -> None:
    """Fill the skills, executions and sequence gaps of ``result``."""
    executions = _Executions()
    sequences = Sequences()
    for message in messages:
        schema = wanted[message.channel_id]
        if schema == _SKILL_SCHEMA:  # the learner counts over every skill
            sequences.feed_json(schema, message.data)
        else:
            sequences.feed_json(topics[message.channel_id], message.data)
        if schema in _STATE_SCHEMAS:
            executions.feed(message.data)
            continue
        if schema != _SKILL_SCHEMA:
            continue
        try:
            update = from_json(ModelUpdate, message.data)
        except WireError:
            continue
        result.skills.append((update.name, update.revision, update.event))
    result.trajectories = executions.counts
    result.goals = executions.goals
    result.sequences = sequences.counts()
