"""The evaluation floor under ``posectl bench`` and ``posectl sweep``: what both need to
run cases and measure them, and nothing of either command's own.

:mod:`.suites`
    Cases and suites (``reference``, ``random:N:SEED``, a cases file).
:mod:`.metrics`
    The metrics of one run (:class:`~.metrics.CaseMetrics`, :data:`~.metrics.METRICS`).
:mod:`.stats`
    The statistics of a group of runs: success rate, median, percentiles.
:mod:`.bounds`
    The physical references of a case: T_LB, the wheel bound, rotate-translate-rotate.
:mod:`.runs`
    One case run and measured (:func:`~.runs.run_case`), the worker pool
    (:func:`~.runs.run_pooled`, :func:`~.runs.capped_jobs`) and safe file names.
:mod:`.hygiene`
    Worker processes that never outlive the command (forkserver, ``die_with_parent``).
:mod:`.timing`
    The controller's compute time per step, measured around a backend.
:mod:`.options`
    The options both commands share (command-line overrides, setting names).

The bench (:mod:`posectl.bench`) and the sweep (:mod:`posectl.sweep`) sit above it;
neither imports the other.
"""
