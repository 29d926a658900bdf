"""Scripted perception scenarios: obstacles and landmarks over time."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Final, Literal, TypeAlias

import numpy as np
from pydantic import Field, ValidationError, model_validator

from schemas.base import Array, Model, Point3, format_validation_error
from schemas.orientation import Quaternion
from schemas.world import (
    Landmark,
    Obstacle,
    PointCloud,
    Sphere,
)

SCENARIO_DIR: Final = Path(__file__).resolve().parent / "scenarios"


class ObstacleSpec(Model):
    """An obstacle of a scenario: a sphere, reported as such or as a point cloud.

    Attributes
    ----------
    id : str
    center : (float, float, float)
        [m].
    radius : float
        [m].
    as_cloud : bool
        Report ``n_points`` points on the sphere instead of the sphere.
    n_points : int
    """

    id: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")]
    center: Point3
    radius: Annotated[float, Field(gt=0)]
    as_cloud: bool = False
    n_points: Annotated[int, Field(ge=1, le=100_000)] = 64


class LandmarkSpec(Model):
    """A landmark of a scenario; as :class:`schemas.world.Landmark`."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")]
    position: Point3
    orientation: Quaternion | None = None


class _Event(Model):
    at_s: Annotated[float, Field(ge=0)]


class AddObstacle(_Event):
    """At ``at_s``, ``obstacle`` appears."""

    action: Literal["add_obstacle"]
    obstacle: ObstacleSpec


class RemoveObstacle(_Event):
    """At ``at_s``, obstacle ``id`` goes."""

    action: Literal["remove_obstacle"]
    id: str


class MoveObstacle(_Event):
    """From ``at_s``, obstacle ``id`` moves straight to ``to`` in ``over_s``."""

    action: Literal["move_obstacle"]
    id: str
    to: Point3
    over_s: Annotated[float, Field(ge=0)] = 0.0


class MoveLandmark(_Event):
    """From ``at_s``, landmark ``name`` moves straight to ``to`` in ``over_s``."""

    action: Literal["move_landmark"]
    name: str
    to: Point3
    over_s: Annotated[float, Field(ge=0)] = 0.0


Event: TypeAlias = Annotated[
    AddObstacle | RemoveObstacle | MoveObstacle | MoveLandmark,
    Field(discriminator="action"),
]


class Scenario(Model):
    """A scripted scene.

    Attributes
    ----------
    name : str
    description : str
    rate_hz : float
        Publication rate, [Hz].
    frame_id : str
    duration_s : float, optional
        Length of the script, [s]; needed to ``loop``.
    landmarks, obstacles : list
        The scene at t = 0.
    events : list
        Timed changes, applied in order of ``at_s`` (ties: file order).
    """

    name: str
    description: str = ""
    rate_hz: Annotated[float, Field(gt=0, le=1000)] = 10.0
    frame_id: str = "world"
    duration_s: Annotated[float, Field(gt=0)] | None = None
    landmarks: list[LandmarkSpec] = Field(default_factory=list)
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    events: list[Event] = Field(default_factory=list)

    @model_validator(mode="after")
    def _check_references(self) -> Scenario:
        landmarks = {lm.name for lm in self.landmarks}
        obstacles = {o.id for o in self.obstacles}
        for i, ev in enumerate(sorted(self.events, key=lambda e: e.at_s)):
            if isinstance(ev, AddObstacle):
                obstacles.add(ev.obstacle.id)
            elif isinstance(ev, MoveLandmark) and ev.name not in landmarks:
                raise ValueError(f"event {i} moves unknown landmark {ev.name!r}")
            elif (
                isinstance(ev, RemoveObstacle | MoveObstacle) and ev.id not in obstacles
            ):
                raise ValueError(f"event {i} refers to unknown obstacle {ev.id!r}")
        return self


def builtin_scenarios() -> list[str]:
    """Return the names of the built-in scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.json"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a scenario from a JSON file, or by built-in name.

    Raises
    ------
    ValueError
        If there is no such file or built-in scenario, or the file is invalid.
    """
    path = Path(name_or_path)
    if not path.is_file():
        path = SCENARIO_DIR / f"{name_or_path}.json"
        if not path.is_file():
            raise ValueError(
                f"no scenario file or built-in scenario {str(name_or_path)!r}; "
                f"built-in: {builtin_scenarios()}"
            )
    try:
        return Scenario.model_validate_json(path.read_bytes())
    except ValidationError as exc:
        raise ValueError(format_validation_error(exc, f"scenario {path}")) from exc


def sphere_points(center: Point3, radius: float, n_points: int) -> np.ndarray:
    """Return ``n_points`` points spread evenly on a sphere (a Fibonacci lattice).

    Returns
    -------
    array, shape (n_points, 3)
        [m]; deterministic, so every message of a cloud holds the same points.
    """
    k = np.arange(n_points) + 0.5
    z = 1.0 - 2.0 * k / n_points
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    unit = np.stack((r * np.cos(phi), r * np.sin(phi), z), axis=1)
    return np.asarray(center) + radius * unit


def _lerp(a: Point3, b: Point3, frac: float) -> Point3:
    return (
        a[0] + frac * (b[0] - a[0]),
        a[1] + frac * (b[1] - a[1]),
        a[2] + frac * (b[2] - a[2]),
    )


def scene_at(scenario: Scenario, t: float) -> tuple[list[Obstacle], list[Landmark]]:
    """Return the obstacles and landmarks of ``scenario`` at time ``t`` [s].

    Events take effect at ``at_s``; a move interpolates linearly from where the
    entity is when the move starts to ``to`` over ``over_s``.
    """
    landmarks = {lm.name: lm for lm in scenario.landmarks}
    obstacles = {o.id: o for o in scenario.obstacles}
    for ev in sorted(scenario.events, key=lambda e: e.at_s):
        if ev.at_s > t:
            break
        if isinstance(ev, AddObstacle):
            obstacles[ev.obstacle.id] = ev.obstacle
        elif isinstance(ev, RemoveObstacle):
            obstacles.pop(ev.id, None)
        else:
            frac = 1.0 if ev.over_s == 0 else min(1.0, (t - ev.at_s) / ev.over_s)
            if isinstance(ev, MoveObstacle) and ev.id in obstacles:
                o = obstacles[ev.id]
                obstacles[ev.id] = o.model_copy(
                    update={"center": _lerp(o.center, ev.to, frac)}
                )
            elif isinstance(ev, MoveLandmark):
                lm = landmarks[ev.name]
                landmarks[ev.name] = lm.model_copy(
                    update={"position": _lerp(lm.position, ev.to, frac)}
                )
    return (
        [_obstacle(o) for o in obstacles.values()],
        [
            Landmark(name=lm.name, position=lm.position, orientation=lm.orientation)
            for lm in landmarks.values()
        ],
    )


def _obstacle(spec: ObstacleSpec) -> Obstacle:
    if spec.as_cloud:
        points = sphere_points(spec.center, spec.radius, spec.n_points)
        return Obstacle(
            id=spec.id, geometry=PointCloud(points=Array.from_numpy(points))
        )
    return Obstacle(id=spec.id, geometry=Sphere(center=spec.center, radius=spec.radius))
