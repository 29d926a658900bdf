"""What the story sets up: its skill, its start, its perception scenario and process."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Final

import numpy as np
import numpy.typing as npt

import tlgc
from services.learner import store_file
from services.learner.records import StoreLocked
from sim_robot import workspace

FloatArray = npt.NDArray[np.float64]


BOX_SHIFT: Final = (-0.05, -0.04, 0.0)  # [m], where perception moves the box


START_RATIO: Final = 0.4  # the story's start, relative to the first section


OBSTACLE_RATIO: Final = 0.5  # obstacle radius, relative to the section it is in


class StoryFailed(Exception):
    """A step did not do what it should; the message says which and why."""


def fresh_store(path: Path) -> None:
    """Delete the learner's store that an earlier story left at ``path``.

    Each story learns its skills afresh (revision 1 on every run), as it writes
    its recording and figures afresh; a store in use (another story running on
    the same folder) is refused, and left as it is.

    Raises
    ------
    StoryFailed
        If a running process holds the store's lock; the message gives its pid.
    """
    try:
        lock = store_file.acquire_lock(path)
    except StoreLocked as exc:
        folder = path.parent
        raise StoryFailed(f"{exc}: is another story running in {folder}?") from None
    try:
        for suffix in ("", "-wal", "-shm"):
            path.with_name(path.name + suffix).unlink(missing_ok=True)
    finally:
        os.close(lock)


def skill_demos() -> tuple[list[FloatArray], tuple[int, int], str]:
    """Return the demonstrations placed into the common box, their trim, a label."""
    if tlgc.data.paper_data_dir() is not None:
        demos, trim = tlgc.data.load_paper_dataset("pick_place")
        label = "the paper's pick-and-place set"
    else:
        demos = np.stack(
            tlgc.data.synthetic_demos(
                "reach", n_demos=5, n_points=600, rng=np.random.default_rng(2018)
            )
        )
        trim = (0, 0)
        label = "synthetic reaches (the paper's sets are absent)"
    placed, _ = workspace.place_demos(demos, "common")
    return list(placed), trim, label


def story_start(model: tlgc.GeneralizedCylinder) -> FloatArray:
    """Return the story's start: inside the first section, :data:`START_RATIO` out."""
    rho = float(model.sections.radius_at(np.zeros(1, dtype=np.intp), np.zeros(1))[0])
    return np.asarray(
        model.directrix[0] + START_RATIO * rho * model.frames[0][:, 1], dtype=np.float64
    )


def scenario_file(
    path: Path, model: tlgc.GeneralizedCylinder, start: FloatArray
) -> tuple[dict[str, FloatArray], float]:
    """Write the story's perception scenario; return the landmarks and the radius.

    The object is where the skill starts, the box where it ends; at t = 0.3 s
    the box moves by :data:`BOX_SHIFT` (over 0.5 s) and at t = 0.6 s a sphere
    drops onto the generalized skill's way: centred on the reproduction from
    ``start``, half-way along it.
    """
    begin, end = model.directrix[0], model.directrix[-1]
    moved = end + np.array(BOX_SHIFT)
    generalized = tlgc.generalize(
        model, np.stack((begin, end)), np.stack((begin, moved))
    )
    mid = generalized.n_points // 2
    center = tlgc.reproduce(generalized, start)[mid]
    rho = float(
        np.min(
            generalized.sections.radius_at(
                np.full(16, mid, dtype=np.intp), np.linspace(0, 2 * np.pi, 16)
            )
        )
    )
    radius = OBSTACLE_RATIO * rho
    doc = {
        "name": "story_pick_place",
        "description": "The story's pick and place: the box moves, an obstacle drops",
        "rate_hz": 20,
        "frame_id": "world",
        "landmarks": [
            {"name": "object", "position": begin.tolist()},
            {"name": "box", "position": end.tolist()},
        ],
        "obstacles": [],
        "events": [
            {
                "at_s": 0.3,
                "action": "move_landmark",
                "name": "box",
                "to": moved.tolist(),
                "over_s": 0.5,
            },
            {
                "at_s": 0.6,
                "action": "add_obstacle",
                "obstacle": {
                    "id": "dropped",
                    "center": center.tolist(),
                    "radius": radius,
                    "as_cloud": True,
                    "n_points": 64,
                },
            },
        ],
    }
    path.write_text(json.dumps(doc, indent=2), encoding="utf-8")
    return {"object": begin, "box": end, "box_moved": moved}, radius


@contextmanager
def perception_process(endpoint: str, scenario: Path, log: IO[bytes]) -> Iterator[int]:
    """Run the perception stub on ``scenario``; stop it (by its PID) at the end."""
    argv = [
        sys.executable,
        "-m",
        "services.perception",
        "--connect",
        endpoint,
        "--scenario",
        str(scenario),
        "--log-level",
        "WARNING",
    ]
    proc = subprocess.Popen(argv, stdout=log, stderr=log)
    try:
        yield proc.pid
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
