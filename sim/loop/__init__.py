"""The closed loop: online or planned setpoints -> PID servo -> MuJoCo substeps, in a compiled tick.

Modules: ``closed_loop`` (the steppable :class:`ClosedLoop`), ``planned`` (a whole planned run),
``records`` (what the loop returns), ``simulations`` (N MuJoCo simulations), the compiled tick
(``_tick``) and its call over N simulations, in one thread or over the cores (``_tick_call``).
"""
