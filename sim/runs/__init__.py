"""Running a scenario and what it leaves on disk: the API, measuring, output folders, recovery.

Modules: ``api`` (:func:`run_scenario`, the one call), ``measure`` (measuring and recording a run),
``background_recording`` (the recording written beside the loop), ``output`` (run folders),
``files`` (output checks and atomic writes), ``manifest`` (``ikservo-run.json``), ``recovery``
(folders a killed run left behind).
"""
