"""Running trials: one trial (prepare a pose, complete, detect, execute, one row), the runner
(plan, resume, fingerprint, write trials.csv), the scheduling rule, the local worker processes and
the Ray backend, `bench detect` and `bench replay`.

May import every other subpackage except `benchmark.data` and `benchmark.cli`.
"""
