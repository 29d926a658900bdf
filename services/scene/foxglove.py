"""The system's messages as Foxglove's well-known schemas (pure converters).

Orientations are unit quaternions, scalar-last ``(x, y, z, w)``, as Foxglove's
``Quaternion``; tool poses are drawn as arrows along the tool's x, y and z axes
(red, green, blue).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt
from foxglove import messages as fg

import tlgc
from schemas import topics
from schemas.robot import RobotState
from schemas.world import LandmarkSet, ObstacleSet, PointCloud, Sphere
from services.scene.geometry import (
    AXIS_COLORS,
    _thin,
    axis_orientations,
    cylinder_rings,
    mean_orientations,
    pose_samples,
    tube_mesh,
)

SKILLS_TOPIC: Final = "/viz/skills"


OBSTACLES_TOPIC: Final = "/viz/obstacles"


LANDMARKS_TOPIC: Final = "/viz/landmarks"


TF_TOPIC: Final = "/tf"


ROBOTS_TOPIC: Final = "/viz/robots"
"""Robot ROBOT: ``/viz/robots/ROBOT/joint_states`` and ``.../executed`` (paths)."""


TOPICS: Final = (SKILLS_TOPIC, OBSTACLES_TOPIC, LANDMARKS_TOPIC, TF_TOPIC)


FloatArray = npt.NDArray[np.float64]


FoxgloveMessage = fg.SceneUpdate | fg.FrameTransforms | fg.PosesInFrame | fg.JointStates


@dataclass(frozen=True)
class VizMessage:
    """One Foxglove message, encoded, with where and when it goes.

    Attributes
    ----------
    topic : str
    schema_name : str
        E.g. ``"foxglove.SceneUpdate"``.
    schema : bytes
        The protobuf ``FileDescriptorSet`` of the schema.
    data : bytes
        The protobuf-encoded message.
    log_time : int
        [ns] since the Unix epoch.
    """

    topic: str
    schema_name: str
    schema: bytes
    data: bytes
    log_time: int

    @classmethod
    def of(cls, topic: str, msg: FoxgloveMessage, log_time: int) -> VizMessage:
        """Encode a foxglove-sdk message for ``topic``."""
        schema = msg.get_schema()
        return cls(topic, schema.name, bytes(schema.data), msg.encode(), log_time)


DEMO_COLOR: Final = (0.45, 0.45, 0.45, 1.0)


DIRECTRIX_COLOR: Final = (0.0, 0.0, 0.0, 1.0)


REPRODUCTION_COLOR: Final = (0.84, 0.15, 0.16, 1.0)


TUBE_COLOR: Final = (0.12, 0.47, 0.71, 0.25)


OBSTACLE_COLOR: Final = (1.0, 0.5, 0.05, 0.6)


AXIS_LENGTH: Final = 0.03  # [m] of a drawn tool axis, head included


MEAN_AXES_ALPHA: Final = 0.35  # a skill's mean tool axes, fainter than the paths'


EXECUTED_AXES_ALPHA: Final = 0.6  # executed tool axes, against reproduced ones' 1


def _color(rgba: tuple[float, float, float, float]) -> fg.Color:
    r, g, b, a = rgba
    return fg.Color(r=r, g=g, b=b, a=a)


def _stamp(ns: int) -> fg.Timestamp:
    return fg.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def identity_pose() -> fg.Pose:
    """Return the identity pose: a primitive's points are in its entity's frame.

    Foxglove's schema requires ``pose`` on line and triangle-list primitives.
    """
    return fg.Pose(
        position=fg.Vector3(x=0.0, y=0.0, z=0.0),
        orientation=fg.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
    )


def _points(array: npt.ArrayLike) -> list[fg.Point3]:
    return [fg.Point3(x=x, y=y, z=z) for x, y, z in np.asarray(array).tolist()]


def line_strip(
    points: npt.ArrayLike,
    rgba: tuple[float, float, float, float],
    thickness: float = 0.003,
) -> fg.LinePrimitive:
    """Return a line strip through ``points``, shape (n, 3) [m]; ``thickness`` [m]."""
    return fg.LinePrimitive(
        type=fg.LinePrimitiveLineType.LineStrip,
        pose=identity_pose(),
        thickness=thickness,
        scale_invariant=False,
        points=_points(_thin(np.asarray(points, dtype=np.float64))),
        color=_color(rgba),
    )


def pose_arrows(
    positions: npt.ArrayLike,
    orientations: npt.ArrayLike,
    *,
    length: float = AXIS_LENGTH,
    alpha: float = 1.0,
) -> list[fg.ArrowPrimitive]:
    """Return the tool's axes as arrows at some poses of a path.

    About :data:`~services.scene.geometry.MAX_POSES` poses, spread evenly, the
    ends included.

    Parameters
    ----------
    positions : array-like, shape (n, 3)
        [m].
    orientations : array-like, shape (n, 4)
        ``world_R_tool`` at each position, unit, ``(x, y, z, w)``.
    length : float
        Of each arrow, [m].
    alpha : float
        Opacity, in [0, 1].

    Returns
    -------
    list of foxglove.messages.ArrowPrimitive
        Three a pose, along its x, y and z axes; the x arrow's orientation is
        the tool's.
    """
    points = np.asarray(positions, dtype=np.float64)
    keep = pose_samples(points.shape[0])
    turns = axis_orientations(np.asarray(orientations, dtype=np.float64)[keep])
    head = 0.3 * length
    arrows = []
    for p, axes in zip(points[keep].tolist(), turns.tolist(), strict=True):
        for (x, y, z, w), (r, g, b) in zip(axes, AXIS_COLORS, strict=True):
            arrows.append(
                fg.ArrowPrimitive(
                    pose=fg.Pose(
                        position=fg.Vector3(x=p[0], y=p[1], z=p[2]),
                        orientation=fg.Quaternion(x=x, y=y, z=z, w=w),
                    ),
                    shaft_length=length - head,
                    shaft_diameter=0.06 * length,
                    head_length=head,
                    head_diameter=0.15 * length,
                    color=_color((r, g, b, alpha)),
                )
            )
    return arrows


def skill_entity(
    name: str,
    model: tlgc.GeneralizedCylinder,
    *,
    reproductions: Sequence[FloatArray] = (),
    arrows: Sequence[fg.ArrowPrimitive] = (),
    frame_id: str = "world",
    stamp_ns: int = 0,
) -> fg.SceneEntity:
    """Return the scene entity of a skill: tube, demos, directrix, reproductions.

    A skill with orientation also shows its mean tool axes along the directrix
    (:func:`pose_arrows`, faint).

    Parameters
    ----------
    name : str
        The skill; the entity id is ``skill/NAME``.
    model : GeneralizedCylinder
    reproductions : sequence of array (n, 3)
        Trajectories executed or planned, [m].
    arrows : sequence of foxglove.messages.ArrowPrimitive
        Their tool axes (:func:`pose_arrows`).
    frame_id : str
    stamp_ns : int
        [ns] since the Unix epoch.

    Returns
    -------
    foxglove.messages.SceneEntity
    """
    vertices, indices = tube_mesh(cylinder_rings(model))
    tube = fg.TriangleListPrimitive(
        pose=identity_pose(),
        points=_points(vertices),
        indices=indices.tolist(),
        color=_color(TUBE_COLOR),
    )
    lines = [line_strip(d, DEMO_COLOR, 0.002) for d in model.trimmed_demos]
    lines.append(line_strip(model.directrix, DIRECTRIX_COLOR, 0.004))
    lines += [line_strip(r, REPRODUCTION_COLOR, 0.004) for r in reproductions]
    mean = mean_orientations(model)
    mean_axes = (
        []
        if mean is None
        else pose_arrows(model.directrix, mean, alpha=MEAN_AXES_ALPHA)
    )
    return fg.SceneEntity(
        timestamp=_stamp(stamp_ns),
        frame_id=frame_id,
        id=f"skill/{name}",
        frame_locked=True,
        metadata=[fg.KeyValuePair(key="skill", value=name)],
        lines=lines,
        triangles=[tube],
        arrows=[*mean_axes, *arrows],
    )


def obstacles_update(msg: ObstacleSet) -> fg.SceneUpdate:
    """Return the scene of an obstacle set: one sphere per obstacle, old ones deleted.

    A point cloud is drawn as its bounding sphere about its mean (how paper §7
    bounds it), with the points as small spheres.
    """
    entities = []
    for obstacle in msg.obstacles:
        spheres = []
        geometry = obstacle.geometry
        if isinstance(geometry, Sphere):
            spheres.append(_sphere(np.asarray(geometry.center), geometry.radius))
        elif isinstance(geometry, PointCloud):
            pts = geometry.points.to_numpy()
            center = pts.mean(axis=0)
            radius = float(np.linalg.norm(pts - center, axis=1).max()) or 1e-3
            spheres.append(_sphere(center, radius))
            spheres += [_sphere(p, 0.002, (0.2, 0.2, 0.2, 1.0)) for p in pts]
        entities.append(
            fg.SceneEntity(
                timestamp=_stamp(msg.stamp_ns),
                frame_id=msg.frame_id,
                id=f"obstacle/{obstacle.id}",
                frame_locked=True,
                spheres=spheres,
            )
        )
    return fg.SceneUpdate(
        deletions=[
            fg.SceneEntityDeletion(
                timestamp=_stamp(msg.stamp_ns), type=fg.SceneEntityDeletionType.All
            )
        ],
        entities=entities,
    )


def _sphere(
    center: FloatArray,
    radius: float,
    rgba: tuple[float, float, float, float] = OBSTACLE_COLOR,
) -> fg.SpherePrimitive:
    x, y, z = (float(c) for c in center)
    d = 2.0 * radius
    return fg.SpherePrimitive(
        pose=fg.Pose(
            position=fg.Vector3(x=x, y=y, z=z),
            orientation=fg.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
        ),
        size=fg.Vector3(x=d, y=d, z=d),
        color=_color(rgba),
    )


def landmark_frames(msg: LandmarkSet) -> tuple[fg.FrameTransforms, fg.PosesInFrame]:
    """Return the landmarks as frames (``landmark/NAME``) and as poses.

    A landmark without an orientation gets the identity.
    """
    transforms, poses = [], []
    for lm in msg.landmarks:
        x, y, z, w = lm.orientation.xyzw if lm.orientation else (0.0, 0.0, 0.0, 1.0)
        quat = fg.Quaternion(x=x, y=y, z=z, w=w)
        px, py, pz = lm.position
        transforms.append(
            fg.FrameTransform(
                timestamp=_stamp(msg.stamp_ns),
                parent_frame_id=msg.frame_id,
                child_frame_id=f"landmark/{lm.name}",
                translation=fg.Vector3(x=px, y=py, z=pz),
                rotation=quat,
            )
        )
        poses.append(fg.Pose(position=fg.Vector3(x=px, y=py, z=pz), orientation=quat))
    return (
        fg.FrameTransforms(transforms=transforms),
        fg.PosesInFrame(
            timestamp=_stamp(msg.stamp_ns), frame_id=msg.frame_id, poses=poses
        ),
    )


def joint_states(
    names: Sequence[str],
    position: Sequence[float],
    *,
    velocity: Sequence[float] | None = None,
    effort: Sequence[float] | None = None,
    stamp_ns: int = 0,
) -> fg.JointStates:
    """Return ``foxglove.JointStates`` of names and vectors ([rad], [rad/s], [N m])."""
    joints = []
    for i, name in enumerate(names):
        joints.append(
            fg.JointState(
                name=name,
                position=float(position[i]),
                velocity=float(velocity[i]) if velocity is not None else None,
                effort=float(effort[i]) if effort is not None else None,
            )
        )
    return fg.JointStates(timestamp=_stamp(stamp_ns), joints=joints)


def joint_states_from_robot(msg: RobotState) -> fg.JointStates:
    """Return the joint states of a robot state (positions, velocities, efforts)."""
    return joint_states(
        msg.joint_names,
        msg.positions,
        velocity=msg.velocities if len(msg.velocities) == len(msg.positions) else None,
        effort=msg.effort,
        stamp_ns=msg.stamp_ns,
    )


def end_effector_frame(msg: RobotState, frame_id: str = "world") -> fg.FrameTransforms:
    """Return the end effector of a robot state as the frame ``ROBOT/ee``."""
    x, y, z, w = msg.ee_orientation.xyzw
    px, py, pz = msg.ee_position
    return fg.FrameTransforms(
        transforms=[
            fg.FrameTransform(
                timestamp=_stamp(msg.stamp_ns),
                parent_frame_id=frame_id,
                child_frame_id=f"{msg.robot}/ee",
                translation=fg.Vector3(x=px, y=py, z=pz),
                rotation=fg.Quaternion(x=x, y=y, z=z, w=w),
            )
        ]
    )


def robot_of_key(key: str) -> str | None:
    """Return ROBOT of a key ``tlgc/v1/robots/ROBOT/...``, or None."""
    prefix = f"{topics.ROBOTS}/"
    if not key.startswith(prefix):
        return None
    robot = key[len(prefix) :].split("/", 1)[0]
    return robot or None


def robot_topic(robot: str, what: str) -> str:
    """Return the Foxglove topic ``/viz/robots/ROBOT/WHAT``."""
    return f"{ROBOTS_TOPIC}/{robot}/{what}"
