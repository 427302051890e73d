"""The scenario: schema, files, edits, budget, TOML out, gain sources.

Modules: ``schema`` (each key declared once), ``values`` (typed values), ``schema_paths``,
``edits`` (``--set``/``--unset``), ``scenario`` (the :class:`Scenario` record, loading, the shipped
files), ``tables`` (the records of its sub-tables), ``typed_q`` (joint values as typed: deg for
hinges, m for slides), ``budget`` (what a run may cost), ``toml_writer``, ``gain_source`` (where a
run's gains come from).
"""
