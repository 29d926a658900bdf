"""Simulated robot arms for TLGC: vendored models, 1 kHz dynamics, IK.

Uses only numpy, scipy and Pinocchio (``import pinocchio``, PyPI package ``pin``);
nothing is downloaded at run time. Joint vectors are ``q`` [rad], ``v`` [rad/s],
``a`` [rad/s^2], ``tau`` [N m]; points are rows ``(n_points, 3)`` in [m], world
frame; poses are ``world_T_ee`` ``(4, 4)``; orientations are unit quaternions
``(x, y, z, w)`` (scalar last) as rows ``(n_points, 4)``.

Modules: ``robots`` (models and their limits), ``dynamics`` (the plant and the
simulation step :data:`DEFAULT_DT`), ``control`` (tracking and compliant laws),
``simulator`` (the stateful :class:`Simulator`, with the fast path of
``fused_step``), ``kinematics`` (forward kinematics, position IK), ``pose_ik``
(6-D IK of positions and orientations), ``limits`` (a robot's
:class:`JointLimits` from :func:`limits_of`, and the one :func:`check_limits`),
``trajectory``, ``moves``, ``path_timing``, ``workspace``.

>>> import sim_robot
>>> robot = sim_robot.load_robot("sawyer")
>>> sim = sim_robot.Simulator(robot)
>>> state = sim.step(robot.q_home)
"""

from sim_robot.control import (
    ComplianceGains,
    TrackingGains,
    compliant_torque,
    computed_torque,
)
from sim_robot.dynamics import (
    DEFAULT_DT,
    SimState,
    clip_torque,
    external_torque,
    forward_dynamics,
    integrate,
    inverse_dynamics,
    step,
)
from sim_robot.exceptions import (
    InvalidRobotInput,
    SimRobotError,
    UnreachableError,
    UnreachablePoseError,
)
from sim_robot.kinematics import (
    IKOptions,
    ee_jacobian,
    ee_pose,
    ee_position,
    solve_ik,
    solve_ik_path,
)
from sim_robot.limits import JointLimits, check_limits, limits_of
from sim_robot.pose_ik import PoseIKOptions, solve_pose_ik, solve_pose_ik_path
from sim_robot.robots import ROBOTS, Robot, load_robot
from sim_robot.simulator import Rollout, Simulator

__all__ = [
    "DEFAULT_DT",
    "ROBOTS",
    "ComplianceGains",
    "IKOptions",
    "InvalidRobotInput",
    "JointLimits",
    "PoseIKOptions",
    "Robot",
    "Rollout",
    "SimRobotError",
    "SimState",
    "Simulator",
    "TrackingGains",
    "UnreachableError",
    "UnreachablePoseError",
    "check_limits",
    "clip_torque",
    "compliant_torque",
    "computed_torque",
    "ee_jacobian",
    "ee_pose",
    "ee_position",
    "external_torque",
    "forward_dynamics",
    "integrate",
    "inverse_dynamics",
    "limits_of",
    "load_robot",
    "solve_ik",
    "solve_ik_path",
    "solve_pose_ik",
    "solve_pose_ik_path",
    "step",
]
