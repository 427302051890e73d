"""IK along a trajectory, tick by tick: planned or online.

Modules: ``trajectory`` (planned, for a whole run), ``online`` (N targets per control tick),
``options`` (the modes, options and setpoint records both share), compiled in ``_tick_ik`` (and
``_task_kernel`` for the 4-DOF task).
"""
