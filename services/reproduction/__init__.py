"""The reproduction service: a skill, for one robot, as a timed joint trajectory.

Modules, each calling only the ones below it:

- :mod:`~services.reproduction.main`: settings, key bindings, run; binds the
  handler's two ports (the model fetch, a driver's execute) to
  :func:`services.common.transport.request`.
- :mod:`~services.reproduction.handler`: the perceived world, the skill cache and
  the request (message in, message out, no network).
- :mod:`~services.reproduction.planner`: model, scene and robot state to a plan
  and its reply message (pure).
- :mod:`~services.reproduction.joint_path`: the plan's inverse kinematics, of
  positions or of poses (pure).
- :mod:`~services.reproduction.errors`: the service's error and every error's
  reply code.

The journey of one ``ReproduceRequest``, in order:

1. ``transport.serve`` decodes it and calls ``handler.Reproduction.reproduce``.
2. ``planner.Planner.robot`` names the robot (``not_found`` if unknown); the
   handler takes the robot's latest ``RobotState`` from its own table.
3. The skill: one ``ModelRequest`` (the latest revision unless the request names
   one) through the fetch port to the learner; a revision already in the
   ``SkillCache`` (by name and revision) is not decoded again, and a cached
   revision asked for by number is not fetched at all. New ones are decoded by
   ``tlgc.model_from_bytes`` and ``services.common.convert.correction``.
4. ``planner.Planner.plan``:

   a. ``sim_robot.ee_position`` of the robot's joints;
   b. ``tlgc.generalize_to_landmarks`` (which landmarks moved more than
      ``min_shift``, and the generalization to them), when asked for;
   c. ``tlgc.reproduction_start`` (the requested start, or the arm's position
      clamped onto the first section) and ``tlgc.reproduce`` (obstacles,
      clearance, corrections; the requested start orientation): positions, or
      ``tlgc.Poses`` for a skill learnt with orientations;
   d. ``sim_robot.path_smoothing.smooth_path``, and the orientations
      interpolated onto it (``joint_path.orientations_at``);
   e. ``joint_path.joint_path``: inverse kinematics, the start solved once
      (``sim_robot.solve_ik``, or ``sim_robot.solve_pose_ik`` for poses): its
      solution seeds ``sim_robot.solve_ik_path`` (``solve_pose_ik_path``) over
      the rest and is the approach's goal, unless the arm is already there
      (``tlgc.starts_at``, and the orientation); the goal is solved once first
      to name it when it is out of reach;
   f. ``sim_robot.limits.limits_of`` the robot description and the simulator's
      period ``sim_robot.dynamics.DEFAULT_DT``: ``sim_robot.path_timing
      .time_joint_path`` and the approach ``sim_robot.moves.point_to_point``;
   g. ``tlgc.landmark_error`` and ``tlgc.min_clearance`` for the reply.

5. ``planner.reply_of`` builds the ``ReproduceReply``.
6. With ``execute``: the approach, then the skill, each through the execute port
   to the robot's driver (``ExecuteRequest`` -> ``ExecuteResult``), and
   ``sim_robot.path_smoothing.path_distances`` of the executed path.
7. ``transport.serve`` sends the reply (or the error reply of
   ``main.serve_errors``).
"""
