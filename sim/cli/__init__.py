"""The console script ``ikservo``: argument parsing and the commands.

The top floor: no other module imports this package. Modules: ``main`` (the entry point),
``args`` (shared argument types), one module per command (``run``, ``ik``, ``gains``,
``inspect``, ``tune``), with the commands of ``ik`` and ``gains`` in ``ik_query`` and
``gains_commands`` (so that ``ikservo --help`` imports neither), on the library's work
(:mod:`ikservo.sim.gains`, :mod:`ikservo.sim.runs.files`, ...).
"""
