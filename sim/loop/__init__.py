"""The closed loop: online or planned setpoints -> PID servo -> MuJoCo substeps, in a compiled tick.

Modules: ``closed_loop`` (the steppable :class:`ClosedLoop`), ``planned`` (a whole planned run),
``records`` (what the loop returns), ``simulations`` (N MuJoCo simulations), and the compiled tick
with its machinery (``_tick`` and the ``_tick_*``/``threads`` modules).
"""
