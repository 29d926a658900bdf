"""Messages of perception: obstacles and landmarks, as a sensor would report them.

Obstacles are spheres, or point clouds that the consumer bounds itself (paper §7
uses a bounding sphere). Landmarks are named points, optionally with an
orientation, used to generalise a skill to a new scene (paper §4.3). Positions
in [m] in the frame ``frame_id``; orientations are named unit quaternions,
scalar-last ``(x, y, z, w)`` (:class:`schemas.orientation.Quaternion`), as ROS,
Foxglove and scipy.
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal, TypeAlias

from pydantic import Field, model_validator

from schemas.base import Message, Model, Point3, Points
from schemas.orientation import Quaternion

__all__ = [
    "MAX_CLOUD_POINTS",
    "MAX_LANDMARKS",
    "MAX_OBSTACLES",
    "Landmark",
    "LandmarkSet",
    "Obstacle",
    "ObstacleSet",
    "PointCloud",
    "Sphere",
]

# Lengths of the lists (and of a point cloud) in perception's messages, bounded
# like arrays so that a long list is refused before its items are validated.
# What a scene needs: tens of landmarks and obstacles (a workspace's fixtures),
# a point cloud downsampled for collision checks (the consumer bounds it by a
# sphere, linear in its points).
MAX_LANDMARKS = 1000
MAX_OBSTACLES = 1000
MAX_CLOUD_POINTS = 100_000

EntityName = Annotated[
    str,
    Field(
        pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$",
        description="letters, digits, '_', '.', '-'; at most 64 characters",
    ),
]


class Sphere(Model):
    """A sphere: centre [m] and radius [m]."""

    kind: Literal["sphere"] = "sphere"
    center: Point3
    radius: Annotated[float, Field(gt=0)]


class PointCloud(Model):
    """Points sampled on an obstacle, (n, 3) with 1 <= n <= MAX_CLOUD_POINTS, [m]."""

    kind: Literal["cloud"] = "cloud"
    points: Points

    @model_validator(mode="after")
    def _check_not_empty(self) -> PointCloud:
        if self.points.shape[0] == 0:
            raise ValueError("a point cloud needs at least one point")
        if self.points.shape[0] > MAX_CLOUD_POINTS:
            raise ValueError(
                f"a point cloud holds at most {MAX_CLOUD_POINTS} points, got "
                f"{self.points.shape[0]}"
            )
        return self


Geometry: TypeAlias = Annotated[Sphere | PointCloud, Field(discriminator="kind")]


class Obstacle(Model):
    """One obstacle, identified across messages by ``id``."""

    id: EntityName
    geometry: Geometry


class ObstacleSet(Message):
    """Every obstacle perceived at one instant (an empty list: none).

    Attributes
    ----------
    stamp_ns : int
        Time of the observation, [ns] since the Unix epoch.
    seq : int
        Counts the messages of one publisher from 0.
    frame_id : str
    source : str
        Who perceived it (the scenario name for the perception stub).
    obstacles : list of Obstacle
        Ids are unique.
    """

    schema_version: Literal[1] = 1
    stamp_ns: Annotated[int, Field(ge=0)]
    seq: Annotated[int, Field(ge=0)]
    frame_id: str = "world"
    source: str = ""
    obstacles: list[Obstacle] = Field(default_factory=list, max_length=MAX_OBSTACLES)

    @model_validator(mode="after")
    def _check_ids(self) -> ObstacleSet:
        ids = [o.id for o in self.obstacles]
        if len(set(ids)) != len(ids):
            raise ValueError(f"obstacle ids must be unique, got {ids}")
        return self


class Landmark(Model):
    """A named point of the scene, optionally with an orientation.

    Attributes
    ----------
    name : str
    position : (float, float, float)
        [m], in the set's ``frame_id``.
    orientation : Quaternion, optional
        ``frame_R_landmark``, scalar-last ``(x, y, z, w)``; generalization uses
        the positions only.
    """

    name: EntityName
    position: Point3
    orientation: Quaternion | None = None


class LandmarkSet(Message):
    """Every landmark perceived at one instant; fields as :class:`ObstacleSet`.

    Version 2 carries each ``orientation`` as a named quaternion
    ``{"x", "y", "z", "w"}``, scalar-last as ROS, Foxglove and scipy; version 1
    carried an unnamed ``(w, x, y, z)`` list and is refused
    (``unsupported_version``).
    """

    schema_version: Literal[2] = 2  # type: ignore[assignment]
    stamp_ns: Annotated[int, Field(ge=0)]
    seq: Annotated[int, Field(ge=0)]
    frame_id: str = "world"
    source: str = ""
    landmarks: list[Landmark] = Field(default_factory=list, max_length=MAX_LANDMARKS)

    _earlier_versions: ClassVar[dict[int, str]] = {
        1: "version 1 carried a landmark's orientation as an unnamed (w, x, y, z) "
        "list; version 2 carries a named {x, y, z, w}, scalar-last as ROS, "
        "Foxglove and scipy"
    }

    @model_validator(mode="after")
    def _check_names(self) -> LandmarkSet:
        names = [lm.name for lm in self.landmarks]
        if len(set(names)) != len(names):
            raise ValueError(f"landmark names must be unique, got {names}")
        return self
