"""The paper's reproduction (``scripts/reproduce_paper.py``), one module per step:

1. ``runner``   — the runs through ROS 2, one ``scripts/run_pipeline.py`` process per task × variant
2. ``measure``  — every recording read, one row per run (final/J*, convergence, rises, success)
3. ``compare``  — the same runs in process, compared bit for bit with the recordings
4. ``claims``   — the paper's claims as data: quote, checks over the rows, the numbers of each case
5. ``figures``  — the paper's Figures 1-2, exploration, PI^BB-CMA's learned movements
6. ``sweep``    — the claims across λ_init (in process, numpy only, in worker processes)
7. ``report``   — ``report.md`` from all of the above

``common`` holds what they share (the paper's tasks and variants, paths, machine and code, formats).
"""
