"""What a run measured: tracking error, servo metrics, seed statistics, warnings.

Modules: ``compute`` (the metrics over named windows), ``schema`` (metrics.json's keys),
``seed_stats`` (mean and spread over seeds), ``run_warnings``.
"""
