"""Sweeps: design a protocol by simulation, on one machine or on a Ray cluster.

A sweep file (format ``trialrunner.sweep/1``, ``model.py``) names a protocol and
parameter axes; ``design.py`` expands them into points, each a validated protocol
(and simulation-constant overrides); the sweep's mode, ``modes/sweep.py``, runs
one point × simulated participant as an ordinary dry-run session and turns each
attempt into table rows with the analysis code ``summarize`` uses; ``executors.py``
runs tasks in local processes or as Ray tasks; ``store.py`` keeps each finished
point atomically (so a rerun resumes); ``table.py`` and ``report.py`` write the
table, figures and summary; ``runner.py`` ties them together. Only
``cli/cmd_sweep.py`` prints.
"""
