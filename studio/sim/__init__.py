"""Physics: the robot in MuJoCo stepped through the onboard guards, and what is measured of it.

The bottom layer of the studio (it imports no other studio layer):

* :mod:`studio.sim.physics` — :class:`~studio.sim.physics.SnakePhysics` (one robot, command
  cycles through the onboard guards, the executor's tracking fault) and the model variants a
  real robot differs by;
* :mod:`studio.sim.replay` — a gait file run closed-loop the way the executor runs it (ramps,
  guards), and the heading line it is measured against.

The virtual chassis (paper eq. 3-4) and forward kinematics are in ``shared`` (``shared.chassis``,
``shared.kinematics``): the robot computes its heading with the same functions.
"""
