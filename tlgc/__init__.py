"""TLGC: Trajectory Learning using Generalized Cylinders.

Ahmadzadeh & Chernova, "Trajectory-Based Skill Learning Using Generalized
Cylinders", Frontiers in Robotics and AI 5:132, 2018. Demonstrations become a
generalized cylinder (a directrix with a cross-section at each of its points)
that bounds the demonstration space; new trajectories are reproduced from any
start inside it. Points are rows, ``(n_points, 3)``, in metres. A skill may also
carry the tool's orientation (unit quaternions, scalar-last ``(x, y, z, w)``):
then it reproduces full poses (:mod:`tlgc.poses`).
"""

from tlgc import approach, barycentric, correspondence, data, quaternions
from tlgc.corrections import Correction, apply_corrections
from tlgc.correspondence import CORRESPONDENCES
from tlgc.cross_sections import (
    CircleSections,
    CrossSections,
    EllipseSections,
    SplineSections,
)
from tlgc.cylinder import GeneralizedCylinder
from tlgc.encode import encode
from tlgc.exceptions import InvalidInput, NoFeasibleReproduction, TLGCError
from tlgc.frames import arc_length, rotation_minimizing_frames
from tlgc.generalize import generalize
from tlgc.io import load, model_from_bytes, model_to_bytes, save
from tlgc.orientation import OrientationTube
from tlgc.polar import STRATEGIES
from tlgc.poses import PoseInside, Poses
from tlgc.queries import contains, sample_starts, surface_points
from tlgc.refine import ModelHistory, add_demo, replace_demo
from tlgc.reproduce import reproduce
from tlgc.situation import (
    generalize_to_landmarks,
    landmark_error,
    min_clearance,
    moved_landmarks,
    reproduction_start,
    starts_at,
)
from tlgc.spheres import Sphere, bounding_sphere

__version__ = "0.1.0"

__all__ = [
    "CORRESPONDENCES",
    "STRATEGIES",
    "CircleSections",
    "Correction",
    "CrossSections",
    "EllipseSections",
    "GeneralizedCylinder",
    "InvalidInput",
    "ModelHistory",
    "NoFeasibleReproduction",
    "OrientationTube",
    "PoseInside",
    "Poses",
    "Sphere",
    "SplineSections",
    "TLGCError",
    "__version__",
    "add_demo",
    "apply_corrections",
    "approach",
    "arc_length",
    "barycentric",
    "bounding_sphere",
    "contains",
    "correspondence",
    "data",
    "encode",
    "generalize",
    "generalize_to_landmarks",
    "landmark_error",
    "load",
    "min_clearance",
    "model_from_bytes",
    "model_to_bytes",
    "moved_landmarks",
    "quaternions",
    "replace_demo",
    "reproduce",
    "reproduction_start",
    "rotation_minimizing_frames",
    "sample_starts",
    "save",
    "starts_at",
    "surface_points",
]
